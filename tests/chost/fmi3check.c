/* FMI 3.0 checks of the standalone FMUs in a plain C host (also run under AddressSanitizer/UBSan).
 *
 *   fmi3check BEAM_DIR CTRL_DIR
 *
 * Also cross-compiled for Windows (MinGW-w64) and run under Wine on the x86_64-windows DLLs
 * (tests/test_windows.py): the same checks but the allocation counts, and the same printed results.
 *
 * BEAM_DIR and CTRL_DIR are extracted FMI 3.0 standalone FMUs (standalone/fmi3/). Every check prints one
 * line "ok ..." or "FAIL ..."; the program exits 0 only if every check passed. What is checked:
 *   - the closed loop in Co-Simulation over 1 s, and in Model Exchange (RK4 on the beam's derivatives,
 *     100 steps per sample, the controller's samples as time events at exactly k T): the two within 1e-6
 *     of the 1 cm release;
 *   - no heap allocation in either loop (FMI 3.0 has no memory callbacks: the host's malloc family is
 *     interposed and counted; not under the sanitizers, which own malloc);
 *   - refusals with fmi3Error and the state kept: a structural parameter, an unknown value reference,
 *     nValues that does not match, setting `time`, a type the FMU has none of, calls of the other
 *     interface, a 4-byte foreign FMU state, eventModeUsed without event mode; fmi3Discard for a NaN
 *     state and for a controller step that passes a sample off its grid;
 *   - FMU states: get, serialise, deserialise, set: the same 200 steps again bit for bit; reset;
 *   - everything freed, the libraries closed. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32 /* cross-compiled with MinGW-w64 and run under Wine: the FMUs' x86_64-windows DLLs */
#include <windows.h>
#define FMU3_PLATFORM "x86_64-windows"
#define FMU3_SUFFIX ".dll"
#define RTLD_NOW 0
#define RTLD_LOCAL 0
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}
static void *dlsym(void *lib, const char *name) {
    FARPROC p = GetProcAddress((HMODULE)lib, name);
    void *q;
    memcpy(&q, &p, sizeof q);
    return q;
}
static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : 1; }
static const char *dlerror(void) { return "LoadLibrary failed"; }
#define SANITIZED 1 /* no malloc interposition on Windows: the allocation checks are the Linux run's */
#else
#include <dlfcn.h>
#define FMU3_PLATFORM "x86_64-linux"
#define FMU3_SUFFIX ".so"
#endif

#include "fmi3Functions.h"
#include "mdread.h"

static int failures = 0, checks = 0, quiet = 0;
static long allocations = 0;

#if !defined(__SANITIZE_ADDRESS__) && !defined(SANITIZED)
/* glibc's own allocator under the interposed names: every call from the FMU's library is counted */
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
void *malloc(size_t n) { allocations++; return __libc_malloc(n); }
void *calloc(size_t n, size_t size) { allocations++; return __libc_calloc(n, size); }
void *realloc(void *p, size_t n) { allocations++; return __libc_realloc(p, n); }
#define COUNTING 1
#else
#define COUNTING 0
#endif

static void check(int ok, const char *what) {
    checks++;
    if (!ok) failures++;
    printf("%s %s\n", ok ? "ok" : "FAIL", what);
}

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    if (!quiet && status >= fmi3Warning) fprintf(stderr, "%s: %s\n", category, message);
}

typedef struct {
    void *lib;
    fmi3Instance c;
    char dir[4096], id[256], token[128];
    fmi3InstantiateCoSimulationTYPE *instCS;
    fmi3InstantiateModelExchangeTYPE *instME;
    fmi3FreeInstanceTYPE *freeInstance;
    fmi3EnterInitializationModeTYPE *enterInit;
    fmi3ExitInitializationModeTYPE *exitInit;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3GetFloat64TYPE *getF;
    fmi3SetFloat64TYPE *setF;
    fmi3GetFloat32TYPE *getF32;
    fmi3DoStepTYPE *doStep;
    fmi3EnterEventModeTYPE *enterEvent;
    fmi3UpdateDiscreteStatesTYPE *update;
    fmi3EnterContinuousTimeModeTYPE *enterCont;
    fmi3SetTimeTYPE *setTime;
    fmi3SetContinuousStatesTYPE *setX;
    fmi3GetContinuousStatesTYPE *getX;
    fmi3GetContinuousStateDerivativesTYPE *getDx;
    fmi3GetNumberOfContinuousStatesTYPE *getNx;
    fmi3GetFMUStateTYPE *getState;
    fmi3SetFMUStateTYPE *setState;
    fmi3FreeFMUStateTYPE *freeState;
    fmi3SerializedFMUStateSizeTYPE *stateSize;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
} Fmu3;

static void *need(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) { fprintf(stderr, "missing %s\n", name); exit(1); }
    return p;
}

static void load3(Fmu3 *m, const char *dir, const char *name, int me) {
    char path[4600];
    memset(m, 0, sizeof *m);
    snprintf(m->dir, sizeof m->dir, "%s", dir);
    md_attribute(dir, "modelIdentifier=\"", m->id, sizeof m->id);
    md_attribute(dir, "instantiationToken=\"", m->token, sizeof m->token);
    snprintf(path, sizeof path, "%s/binaries/" FMU3_PLATFORM "/%s" FMU3_SUFFIX, dir, m->id);
    m->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!m->lib) { fprintf(stderr, "dlopen %s: %s\n", path, dlerror()); exit(1); }
#define SYM(field, fn) m->field = (fn##TYPE *)need(m->lib, #fn)
    SYM(instCS, fmi3InstantiateCoSimulation);
    SYM(instME, fmi3InstantiateModelExchange);
    SYM(freeInstance, fmi3FreeInstance);
    SYM(enterInit, fmi3EnterInitializationMode);
    SYM(exitInit, fmi3ExitInitializationMode);
    SYM(terminate, fmi3Terminate);
    SYM(reset, fmi3Reset);
    SYM(getF, fmi3GetFloat64);
    SYM(setF, fmi3SetFloat64);
    SYM(getF32, fmi3GetFloat32);
    SYM(doStep, fmi3DoStep);
    SYM(enterEvent, fmi3EnterEventMode);
    SYM(update, fmi3UpdateDiscreteStates);
    SYM(enterCont, fmi3EnterContinuousTimeMode);
    SYM(setTime, fmi3SetTime);
    SYM(setX, fmi3SetContinuousStates);
    SYM(getX, fmi3GetContinuousStates);
    SYM(getDx, fmi3GetContinuousStateDerivatives);
    SYM(getNx, fmi3GetNumberOfContinuousStates);
    SYM(getState, fmi3GetFMUState);
    SYM(setState, fmi3SetFMUState);
    SYM(freeState, fmi3FreeFMUState);
    SYM(stateSize, fmi3SerializedFMUStateSize);
    SYM(serialize, fmi3SerializeFMUState);
    SYM(deserialize, fmi3DeserializeFMUState);
#undef SYM
    m->c = me ? m->instME(name, m->token, "", fmi3False, fmi3True, NULL, logger)
              : m->instCS(name, m->token, "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    if (!m->c) { fprintf(stderr, "instantiating %s failed\n", m->id); exit(1); }
}

static double get1(Fmu3 *m, fmi3ValueReference vr) {
    double v = NAN;
    m->getF(m->c, &vr, 1, &v, 1);
    return v;
}

static void set1(Fmu3 *m, fmi3ValueReference vr, double v) { m->setF(m->c, &vr, 1, &v, 1); }

static void init(Fmu3 *m, int *ok) {
    *ok &= m->enterInit(m->c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK;
    *ok &= m->exitInit(m->c) == fmi3OK;
}

static int step_cs(Fmu3 *m, double t, double h) {
    fmi3Boolean event, term, early;
    fmi3Float64 last;
    return m->doStep(m->c, t, h, fmi3True, &event, &term, &early, &last);
}

#define MAXX 4096

static void rk4(Fmu3 *b, size_t n, double t, double h, int steps, int *ok) {
    static double x[MAXX], k1[MAXX], k2[MAXX], k3[MAXX], k4[MAXX], y[MAXX];
    double *ks[4];
    size_t i;
    int s, j;
    ks[0] = k1; ks[1] = k2; ks[2] = k3; ks[3] = k4;
    *ok &= b->getX(b->c, x, n) == fmi3OK;
    for (s = 0; s < steps; s++) {
        double ts = t + s * h;
        static const double c[4] = {0.0, 0.5, 0.5, 1.0};
        for (j = 0; j < 4; j++) {
            for (i = 0; i < n; i++) y[i] = j == 0 ? x[i] : x[i] + c[j] * h * ks[j - 1][i];
            *ok &= b->setTime(b->c, ts + c[j] * h) == fmi3OK;
            *ok &= b->setX(b->c, y, n) == fmi3OK;
            *ok &= b->getDx(b->c, ks[j], n) == fmi3OK;
        }
        for (i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    *ok &= b->setTime(b->c, t + steps * h) == fmi3OK;
    *ok &= b->setX(b->c, x, n) == fmi3OK;
}

/* the controller's event at t (the beam's sensor in, the command out); its next event in *next */
static void ctrl_event(Fmu3 *b, Fmu3 *c, fmi3ValueReference bs, fmi3ValueReference ba, fmi3ValueReference cs,
                       fmi3ValueReference ca, double t, double *next, int *ok) {
    fmi3Boolean more, term, nom, vals, defined;
    *ok &= c->setTime(c->c, t) == fmi3OK;
    set1(c, cs, get1(b, bs));
    *ok &= c->update(c->c, &more, &term, &nom, &vals, &defined, next) == fmi3OK && defined;
    set1(b, ba, get1(c, ca));
}

int main(int argc, char **argv) {
    Fmu3 b, c, bm, cm;
    fmi3ValueReference bs, ba, bt, cs, ca, vr;
    static double w_cs[1001], w_me[1001], x[MAXX], w1[200], w2[200];
    double T = 1e-3, worst = 0.0, v, next;
    size_t nx = 0, size = 0;
    long before;
    int ok, k;
    fmi3FMUState state = NULL, state2 = NULL;
    fmi3Byte *buf;
    fmi3Boolean more, term, nom, vals, defined;
    fmi3Float32 f32 = 0.0f;
    if (argc != 3) {
        fprintf(stderr, "usage: fmi3check BEAM_DIR CTRL_DIR\n");
        return 2;
    }
    before = allocations;
    load3(&b, argv[1], "beam", 0);
    load3(&c, argv[2], "controller", 0);
    /* the counter sees the FMU's own allocations (its instances), so "no allocation" below can fail */
    if (COUNTING) check(allocations > before, "the interposed allocator counts the FMU's allocations");
    bs = vref(argv[1], "sensor_voltage");
    ba = vref(argv[1], "actuator_voltage");
    bt = vref(argv[1], "tip_displacement");
    cs = vref(argv[2], "sensor_voltage");
    ca = vref(argv[2], "actuator_voltage");
    vr = vref(argv[2], "sample_period");
    c.getF(c.c, &vr, 1, &T, 1);

    /* refusals before initialisation: the state is kept */
    quiet = 1;
    vr = vref(argv[1], "beam_length");
    v = 0.5;
    check(b.setF(b.c, &vr, 1, &v, 1) == fmi3Error && get1(&b, vr) == 0.3, "a structural parameter refused, kept");
    vr = 9999;
    check(b.getF(b.c, &vr, 1, &v, 1) == fmi3Error, "an unknown value reference refused");
    check(b.getF(b.c, &bt, 1, &v, 2) == fmi3Error, "nValues that does not match refused");
    vr = vref(argv[1], "time");
    v = 1.0;
    check(b.setF(b.c, &vr, 1, &v, 1) == fmi3Error, "setting time refused");
    check(b.getF32(b.c, &bt, 1, &f32, 1) == fmi3Error, "a Float32 get refused (no such variable)");
    check(b.setX(b.c, x, 0) == fmi3Error, "a Model Exchange call on a Co-Simulation instance refused");
    {   /* another FMU's state, smaller than our tag: refused, read only up to its first byte that differs from
         * our tag (here the first; under ASan a read beyond its 4 bytes would be reported) */
        char *tiny = (char *)malloc(4);
        fmi3FMUState foreign = tiny;
        memcpy(tiny, "FMU", 4);
        check(tiny != NULL && b.getState(b.c, &foreign) == fmi3Error && foreign == tiny,
              "a 4-byte foreign state refused for reuse");
        free(tiny);
    }
    {   /* eventModeUsed = true: this FMU has no event mode, so instantiation is refused */
        fmi3Instance e = b.instCS("event", b.token, "", fmi3False, fmi3False, fmi3True, fmi3False, NULL, 0, NULL, logger,
                                  NULL);
        check(e == NULL, "eventModeUsed = true refused (hasEventMode = false)");
    }
    quiet = 0;

    /* Co-Simulation closed loop */
    ok = 1;
    init(&b, &ok);
    init(&c, &ok);
    quiet = 1;
    check(step_cs(&c, 0.0, 1.5 * T) == fmi3Discard, "a controller step off the sample grid discarded");
    quiet = 0;
    w_cs[0] = get1(&b, bt);
    before = allocations;
    for (k = 0; k < 1000; k++) {
        double t = k * T;
        set1(&c, cs, get1(&b, bs));
        set1(&b, ba, get1(&c, ca));
        ok &= step_cs(&b, t, T) == fmi3OK && step_cs(&c, t, T) == fmi3OK;
        w_cs[k + 1] = get1(&b, bt);
    }
    check(ok, "1000 closed-loop steps in Co-Simulation");
    printf("cs tip_displacement at 1 s: %.17g\n", w_cs[1000]);
    if (COUNTING) check(allocations == before, "no heap allocation in the Co-Simulation loop");

    /* FMU states: the same 200 steps twice */
    ok = b.getState(b.c, &state) == fmi3OK && b.stateSize(b.c, state, &size) == fmi3OK && size > 0;
    buf = (fmi3Byte *)malloc(size);
    ok &= buf != NULL && b.serialize(b.c, state, buf, size) == fmi3OK;
    for (k = 0; k < 200; k++) {
        ok &= step_cs(&b, (1000 + k) * T, T) == fmi3OK;
        w1[k] = get1(&b, bt);
    }
    ok &= b.deserialize(b.c, buf, size, &state2) == fmi3OK && b.setState(b.c, state2) == fmi3OK;
    for (k = 0; k < 200; k++) {
        ok &= step_cs(&b, (1000 + k) * T, T) == fmi3OK;
        w2[k] = get1(&b, bt);
    }
    check(ok && memcmp(w1, w2, sizeof w1) == 0, "a serialised FMU state restores 200 steps bit for bit");
    ok = b.freeState(b.c, &state) == fmi3OK && b.freeState(b.c, &state2) == fmi3OK && state == NULL;
    free(buf);
    check(ok, "FMU states freed");
    check(b.reset(b.c) == fmi3OK && get1(&b, bt) == w_cs[0], "fmi3Reset: back to the initial shape");

    /* Model Exchange closed loop */
    load3(&bm, argv[1], "beam-me", 1);
    load3(&cm, argv[2], "controller-me", 1);
    ok = 1;
    init(&bm, &ok);
    init(&cm, &ok);
    ok &= bm.getNx(bm.c, &nx) == fmi3OK && nx > 0 && nx <= MAXX;
    ok &= bm.update(bm.c, &more, &term, &nom, &vals, &defined, &next) == fmi3OK && !defined;
    ctrl_event(&bm, &cm, bs, ba, cs, ca, 0.0, &next, &ok);
    ok &= next == T && bm.enterCont(bm.c) == fmi3OK && cm.enterCont(cm.c) == fmi3OK;
    check(ok, "Model Exchange instances initialised, the first event at T");
    w_me[0] = get1(&bm, bt);
    before = allocations;
    for (k = 0; k < 1000; k++) {
        double t1 = (k + 1) * T;
        rk4(&bm, nx, k * T, T / 100.0, 100, &ok);
        ok &= bm.enterEvent(bm.c) == fmi3OK && cm.enterEvent(cm.c) == fmi3OK;
        ctrl_event(&bm, &cm, bs, ba, cs, ca, t1, &next, &ok);
        ok &= next == (k + 2) * T; /* exactly the next sample instant */
        ok &= bm.enterCont(bm.c) == fmi3OK && cm.enterCont(cm.c) == fmi3OK;
        w_me[k + 1] = get1(&bm, bt);
    }
    check(ok, "1000 samples in Model Exchange, the controller's events at exactly k T");
    if (COUNTING) check(allocations == before, "no heap allocation in the Model Exchange loop");
    for (k = 0; k <= 1000; k++)
        if (fabs(w_me[k] - w_cs[k]) > worst) worst = fabs(w_me[k] - w_cs[k]);
    printf("me tip_displacement at 1 s: %.17g\n", w_me[1000]);
    printf("worst difference ME (RK4) - CS: %.3g m\n", worst);
    check(worst <= 1e-6 * 0.01, "Model Exchange and Co-Simulation agree within 1e-6 of the release");
    quiet = 1;
    ok = bm.getX(bm.c, x, nx) == fmi3OK;
    v = x[0];
    x[0] = NAN;
    check(ok && bm.setX(bm.c, x, nx) == fmi3Discard, "a NaN state discarded (a smaller step)");
    check(bm.getX(bm.c, x, nx) == fmi3OK && x[0] == v, "the states are kept");
    check(step_cs(&bm, 1.0, T) == fmi3Error, "doStep on a Model Exchange instance refused");
    quiet = 0;

    check(bm.terminate(bm.c) == fmi3OK && cm.terminate(cm.c) == fmi3OK && c.terminate(c.c) == fmi3OK, "terminate");
    b.freeInstance(b.c);
    c.freeInstance(c.c);
    bm.freeInstance(bm.c);
    cm.freeInstance(cm.c);
    dlclose(b.lib);
    dlclose(c.lib);
    dlclose(bm.lib);
    dlclose(cm.lib);
    printf("fmi3check: %d of %d checks passed\n", checks - failures, checks);
    return failures == 0 ? 0 : 1;
}
