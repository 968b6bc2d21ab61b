/* A minimal non-Python FMI 2.0 Co-Simulation host: the closed loop of a plant FMU and a
 * controller FMU, as OMSimulator, fmusim or a C++ framework would run it.
 *
 *   chost BEAM_DIR CTRL_DIR STOP_TIME STEP [refuse]
 *
 * BEAM_DIR and CTRL_DIR are extracted FMUs. At every communication point the host reads the
 * plant's sensor_voltage and the controller's actuator_voltage, sets each into the other and
 * steps both (a Jacobi master, like FMPy's). It prints the final tip displacement and the
 * largest |actuator_voltage| with 17 digits, frees both instances, closes both libraries and
 * exits 0; on any FMI error it prints the call and exits 1. With "refuse", it first sets the
 * beam a bad beam_length three times (each must return fmi2OK: the value is refused and logged),
 * expects the first doStep to return fmi2Discard, prints its status, frees everything and exits
 * 0. Built against the FMI 2.0 headers that FMPy ships (fmpy/c-code). */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2DoStepTYPE *doStep;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    if (status >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", name, category, message);
}

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) { fprintf(stderr, "missing symbol %s\n", name); exit(1); }
    return p;
}

/* Value reference of a variable, read from modelDescription.xml (a plain text search: our FMUs
 * write name="..." valueReference="..." in this order). */
static fmi2ValueReference vref(const char *dir, const char *name) {
    char path[4096], pat[256];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "rb");
    if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(1); }
    static char buf[1 << 20];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    snprintf(pat, sizeof pat, "name=\"%s\"", name);
    char *p = strstr(buf, pat);
    if (!p) { fprintf(stderr, "%s has no variable %s\n", path, name); exit(1); }
    p = strstr(p, "valueReference=\"");
    return (fmi2ValueReference)strtoul(p + 16, NULL, 10);
}

static void guid(const char *dir, char *out, size_t size) {
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "rb");
    static char buf[1 << 20];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char *p = strstr(buf, "guid=\"") + 6;
    size_t k = strcspn(p, "\"");
    snprintf(out, size, "%.*s", (int)(k < size ? k : size - 1), p);
}

static void load(Fmu *m, const char *dir, const char *id, const char *instance, fmi2CallbackFunctions *cb) {
    char path[4096], uri[4200], g[128];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    m->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!m->lib) { fprintf(stderr, "dlopen %s: %s\n", path, dlerror()); exit(1); }
    m->instantiate = (fmi2InstantiateTYPE *)sym(m->lib, "fmi2Instantiate");
    m->freeInstance = (fmi2FreeInstanceTYPE *)sym(m->lib, "fmi2FreeInstance");
    m->setupExperiment = (fmi2SetupExperimentTYPE *)sym(m->lib, "fmi2SetupExperiment");
    m->enterInit = (fmi2EnterInitializationModeTYPE *)sym(m->lib, "fmi2EnterInitializationMode");
    m->exitInit = (fmi2ExitInitializationModeTYPE *)sym(m->lib, "fmi2ExitInitializationMode");
    m->terminate = (fmi2TerminateTYPE *)sym(m->lib, "fmi2Terminate");
    m->getReal = (fmi2GetRealTYPE *)sym(m->lib, "fmi2GetReal");
    m->setReal = (fmi2SetRealTYPE *)sym(m->lib, "fmi2SetReal");
    m->doStep = (fmi2DoStepTYPE *)sym(m->lib, "fmi2DoStep");
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    guid(dir, g, sizeof g);
    m->c = m->instantiate(instance, fmi2CoSimulation, g, uri, cb, fmi2False, fmi2True);
    if (!m->c) { fprintf(stderr, "fmi2Instantiate %s failed\n", id); exit(1); }
}

#define CHECK(call) do { fmi2Status s_ = (call); if (s_ != fmi2OK) { \
    fprintf(stderr, "%s returned %d\n", #call, (int)s_); return 1; } } while (0)

int main(int argc, char **argv) {
    if (argc != 5 && !(argc == 6 && strcmp(argv[5], "refuse") == 0)) {
        fprintf(stderr, "usage: chost BEAM_DIR CTRL_DIR STOP_TIME STEP [refuse]\n");
        return 2;
    }
    int refuse = argc == 6;
    const char *bdir = argv[1], *cdir = argv[2];
    double stop = atof(argv[3]), h = atof(argv[4]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    Fmu beam, ctrl;
    load(&beam, bdir, "SmartBeam", "beam", &cb);
    load(&ctrl, cdir, "AvcController", "controller", &cb);
    fmi2ValueReference b_sensor = vref(bdir, "sensor_voltage"), b_act = vref(bdir, "actuator_voltage");
    fmi2ValueReference b_tip = vref(bdir, "tip_displacement");
    fmi2ValueReference c_sensor = vref(cdir, "sensor_voltage"), c_act = vref(cdir, "actuator_voltage");
    Fmu *both[2] = {&beam, &ctrl};
    if (refuse) {
        fmi2ValueReference b_len = vref(bdir, "beam_length");
        double bad = -1.0;
        for (int i = 0; i < 3; i++) CHECK(beam.setReal(beam.c, &b_len, 1, &bad));
    }
    for (int i = 0; i < 2; i++) {
        CHECK(both[i]->setupExperiment(both[i]->c, fmi2False, 0.0, 0.0, fmi2True, stop));
        CHECK(both[i]->enterInit(both[i]->c));
        CHECK(both[i]->exitInit(both[i]->c));
    }
    if (refuse) {
        fmi2Status s = beam.doStep(beam.c, 0.0, h, fmi2True);
        printf("refused: doStep returned %d\n", (int)s);
        for (int i = 0; i < 2; i++) {
            both[i]->terminate(both[i]->c);
            both[i]->freeInstance(both[i]->c);
        }
        dlclose(ctrl.lib);
        dlclose(beam.lib);
        return s == fmi2Discard ? 0 : 1;
    }
    long n = lround(stop / h);
    double y, u, w = 0.0, umax = 0.0;
    for (long k = 0; k < n; k++) {
        double t = k * h;
        CHECK(beam.getReal(beam.c, &b_sensor, 1, &y));
        CHECK(ctrl.getReal(ctrl.c, &c_act, 1, &u));
        if (fabs(u) > umax) umax = fabs(u);
        CHECK(ctrl.setReal(ctrl.c, &c_sensor, 1, &y));
        CHECK(beam.setReal(beam.c, &b_act, 1, &u));
        CHECK(beam.doStep(beam.c, t, h, fmi2True));
        CHECK(ctrl.doStep(ctrl.c, t, h, fmi2True));
    }
    CHECK(beam.getReal(beam.c, &b_tip, 1, &w));
    printf("tip_displacement %.17g\nmax_abs_actuator_voltage %.17g\n", w, umax);
    for (int i = 0; i < 2; i++) {
        CHECK(both[i]->terminate(both[i]->c));
        both[i]->freeInstance(both[i]->c);
    }
    dlclose(ctrl.lib);
    dlclose(beam.lib);
    return 0;
}
