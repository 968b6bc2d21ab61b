/* FMI checks of the standalone FMUs in a plain C host (also run under AddressSanitizer/UBSan).
 *
 *   fmucheck BEAM_DIR CTRL_DIR [OTHER_BEAM_DIR]
 *
 * BEAM_DIR and CTRL_DIR are extracted standalone FMUs, OTHER_BEAM_DIR another build of the beam.
 * Every check prints one line "ok ..." or
 * "FAIL ..."; the program exits 0 only if every check passed. What is checked:
 *   - refused values return fmi2Error and change nothing: a structural parameter, an out-of-bounds
 *     tunable one, a wrong type or value reference, a non-finite input, a fixed parameter after
 *     initialisation; a good value is still taken afterwards;
 *   - refused steps keep the state: a wrong communication point or step size (fmi2Error), a
 *     controller step that neither divides nor is a multiple of the sample period (fmi2Discard),
 *     and the next good step gives what it would have given;
 *   - FMU states: get/set and serialise/deserialise restore a run bit for bit; a serialised state
 *     of the wrong size, format or content is refused (fmi2Error) and the instance runs on;
 *   - fmi2Reset and a second instance give the first run again, bit for bit;
 *   - no allocateMemory call during closed-loop steps;
 *   - calls out of order are refused; everything is freed and the libraries closed;
 *   - foreign in-memory states (beam <-> controller, and between two builds of the beam) given to every
 *     state function are refused (fmi2Error) and left intact, read and written by none;
 *   - fuzzed serialised states (every truncation, every single bit flip, seeded random buffers, every
 *     8-byte slot overwritten with extreme finite values): each is refused or, if accepted, steps to
 *     finite outputs; then the good state restores the run bit for bit. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmuload.h"

static int failures = 0, checks = 0;
static int quiet_logger = 0;
static long allocations = 0; /* calls of the allocateMemory callback */

static void *counting_calloc(size_t n, size_t size) {
    allocations++;
    return calloc(n, size);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    if (!quiet_logger && status >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", name, category, message);
}

static void check(int ok, const char *what) {
    checks++;
    if (!ok) failures++;
    printf("%s %s\n", ok ? "ok" : "FAIL", what);
}

static void init(Fmu *m) {
    check(m->setupExperiment(m->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "setupExperiment");
    check(m->enterInit(m->c) == fmi2OK, "enterInitializationMode");
    check(m->exitInit(m->c) == fmi2OK, "exitInitializationMode");
}

/* n closed-loop steps of h from time t; returns the final tip displacement (sum of |u| in *usum) */
static double loop(Fmu *b, Fmu *c, const char *bdir, const char *cdir, double t, double h, int n, double *usum) {
    fmi2ValueReference bs = vref(bdir, "sensor_voltage"), ba = vref(bdir, "actuator_voltage");
    fmi2ValueReference bt = vref(bdir, "tip_displacement");
    fmi2ValueReference cs = vref(cdir, "sensor_voltage"), ca = vref(cdir, "actuator_voltage");
    double y, u, w = 0.0, s = 0.0;
    int k, ok = 1;
    for (k = 0; k < n && ok; k++) {
        ok &= b->getReal(b->c, &bs, 1, &y) == fmi2OK;
        ok &= c->getReal(c->c, &ca, 1, &u) == fmi2OK;
        s += fabs(u);
        ok &= c->setReal(c->c, &cs, 1, &y) == fmi2OK;
        ok &= b->setReal(b->c, &ba, 1, &u) == fmi2OK;
        ok &= b->doStep(b->c, t + k * h, h, fmi2True) == fmi2OK;
        ok &= c->doStep(c->c, t + k * h, h, fmi2True) == fmi2OK;
    }
    if (!ok) check(0, "closed-loop step");
    ok = b->getReal(b->c, &bt, 1, &w) == fmi2OK;
    if (!ok) check(0, "getReal tip_displacement");
    if (usum) *usum = s;
    return w;
}

/* --- foreign states ------------------------------------------------------------------------------- */

/* every state function of x given an in-memory state of y: refused, and y's state left as it was */
static void foreign_states(Fmu *x, Fmu *y, const char *what) {
    fmi2FMUstate ys = NULL, xs = NULL, p;
    size_t ysize = 0, xsize = 0, n = 0;
    char *ybuf, *ybuf2, *xbuf, *big, line[256];
    check(y->getState(y->c, &ys) == fmi2OK && y->stateSize(y->c, ys, &ysize) == fmi2OK,
          "foreign: a state to hand over");
    check(x->getState(x->c, &xs) == fmi2OK && x->stateSize(x->c, xs, &xsize) == fmi2OK, "foreign: an own state");
    ybuf = (char *)malloc(ysize);
    ybuf2 = (char *)malloc(ysize);
    xbuf = (char *)malloc(xsize);
    big = (char *)calloc(1, 1 << 16);
    check(y->serialize(y->c, ys, ybuf, ysize) == fmi2OK && x->serialize(x->c, xs, xbuf, xsize) == fmi2OK,
          "foreign: both serialised by their own FMU");
    quiet_logger = 1;
    p = ys;
    snprintf(line, sizeof line, "%s: fmi2GetFMUstate reusing it refused, the pointer kept", what);
    check(x->getState(x->c, &p) == fmi2Error && p == ys, line);
    snprintf(line, sizeof line, "%s: fmi2SetFMUstate refused", what);
    check(x->setState(x->c, ys) == fmi2Error, line);
    snprintf(line, sizeof line, "%s: fmi2SerializedFMUstateSize refused", what);
    check(x->stateSize(x->c, ys, &n) == fmi2Error, line);
    snprintf(line, sizeof line, "%s: fmi2SerializeFMUstate refused (a buffer large enough for any state)", what);
    check(x->serialize(x->c, ys, big, 1 << 16) == fmi2Error, line);
    p = ys;
    snprintf(line, sizeof line, "%s: fmi2DeSerializeFMUstate into it refused, the pointer kept", what);
    check(x->deserialize(x->c, xbuf, xsize, &p) == fmi2Error && p == ys, line);
    p = ys;
    snprintf(line, sizeof line, "%s: fmi2FreeFMUstate refused, the pointer kept", what);
    check(x->freeState(x->c, &p) == fmi2Error && p == ys, line);
    quiet_logger = 0;
    snprintf(line, sizeof line, "%s: the state is intact (serialises as before, restores in its own FMU)", what);
    check(y->serialize(y->c, ys, ybuf2, ysize) == fmi2OK && memcmp(ybuf, ybuf2, ysize) == 0
          && y->setState(y->c, ys) == fmi2OK, line);
    snprintf(line, sizeof line, "%s: the other FMU still takes its own state", what);
    check(x->setState(x->c, xs) == fmi2OK, line);
    check(y->freeState(y->c, &ys) == fmi2OK && ys == NULL && x->freeState(x->c, &xs) == fmi2OK && xs == NULL,
          "foreign: both freed by their own FMU (and set to NULL)");
    free(ybuf);
    free(ybuf2);
    free(xbuf);
    free(big);
}

/* --- fuzzed serialised states ------------------------------------------------------------------ */

static unsigned long long rng = 0x9e3779b97f4a7c15ULL; /* xorshift64*, seeded: the same run every time */
static unsigned long long rnd(void) {
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return rng * 2685821657736338717ULL;
}

typedef struct {
    Fmu *m;
    fmi2ValueReference out[4];
    int nout;
    long accepted, refused, bad;
} Fuzz;

/* a (fuzzed) serialised state: refused, or accepted and then a step gives finite outputs */
static void try_state(Fuzz *f, const char *buf, size_t n) {
    Fmu *m = f->m;
    fmi2FMUstate s = NULL;
    double t = 0.0, y[4];
    fmi2Status st;
    int i, ok = 1;
    if (m->deserialize(m->c, buf, n, &s) != fmi2OK) {
        if (s != NULL) f->bad++; /* a refusal leaves the pointer as it was */
        f->refused++;
        return;
    }
    if (m->setState(m->c, s) != fmi2OK) {
        f->bad++; /* deserialisation validates in full: a state it gives is restorable */
        m->freeState(m->c, &s);
        return;
    }
    m->freeState(m->c, &s);
    f->accepted++;
    ok &= m->getRealStatus(m->c, fmi2LastSuccessfulTime, &t) == fmi2OK;
    st = m->doStep(m->c, t, 1e-3, fmi2True);
    ok &= st == fmi2OK || st == fmi2Discard || st == fmi2Error;
    ok &= m->getReal(m->c, f->out, (size_t)f->nout, y) == fmi2OK;
    for (i = 0; i < f->nout; i++) ok &= isfinite(y[i]) != 0;
    if (!ok) {
        f->bad++;
        if (f->bad <= 5) fprintf(stderr, "fuzz: accepted state gave status %d, outputs not finite\n", (int)st);
    }
}

/* every truncation, every bit flip, random buffers, extreme values in every 8-byte slot */
static void fuzz_states(Fmu *m, const char *dir, const char *const *outs, int nout, const char *what) {
    static const double extremes[] = {1.7976931348623157e308, -1.7976931348623157e308, 1e308, -1e308,
                                      2.2250738585072014e-308, -2.2250738585072014e-308, 4.9e-324, 0.0};
    Fuzz f;
    fmi2FMUstate good = NULL;
    size_t n = 0, i, k;
    char *buf, *work, line[256];
    double t = 0.0, y_ref[4], y[4];
    int j;
    memset(&f, 0, sizeof f);
    f.m = m;
    f.nout = nout;
    for (j = 0; j < nout; j++) f.out[j] = vref(dir, outs[j]);
    check(m->getState(m->c, &good) == fmi2OK && m->stateSize(m->c, good, &n) == fmi2OK, "fuzz: a good state");
    buf = (char *)malloc(n);
    work = (char *)malloc(2 * n + 16);
    check(m->serialize(m->c, good, buf, n) == fmi2OK, "fuzz: serialised");
    /* the reference: one step from the good state */
    check(m->getRealStatus(m->c, fmi2LastSuccessfulTime, &t) == fmi2OK && m->doStep(m->c, t, 1e-3, fmi2True) == fmi2OK
          && m->getReal(m->c, f.out, (size_t)nout, y_ref) == fmi2OK, "fuzz: a reference step");
    quiet_logger = 1;
    for (i = 0; i < n; i++) try_state(&f, buf, i); /* every truncation */
    memcpy(work, buf, n);
    for (i = 1; i <= 16; i++) try_state(&f, work, n + i); /* and longer (zeros appended) */
    for (i = 0; i < 8 * n; i++) { /* every single bit flip */
        memcpy(work, buf, n);
        work[i / 8] ^= (char)(1 << (i % 8));
        try_state(&f, work, n);
    }
    for (i = 0; i < 3000; i++) { /* random buffers: any length, the exact length, a good header */
        size_t len = i < 1000 ? (size_t)(rnd() % (2 * n)) : n, keep = i < 2000 ? 0 : 112;
        memcpy(work, buf, n);
        for (k = keep; k < len; k++) work[k] = (char)(rnd() & 0xff);
        try_state(&f, work, len);
    }
    for (i = 0; i + 8 <= n; i += 8) { /* every 8-byte slot: extreme finite values */
        for (k = 0; k < sizeof extremes / sizeof extremes[0]; k++) {
            memcpy(work, buf, n);
            memcpy(work + i, &extremes[k], 8);
            try_state(&f, work, n);
        }
    }
    quiet_logger = 0;
    printf("fuzz %s: %lu bytes, %ld accepted, %ld refused\n", what, (unsigned long)n, f.accepted, f.refused);
    snprintf(line, sizeof line, "fuzz %s: every accepted state steps to finite outputs, no refusal changed anything",
             what);
    check(f.bad == 0, line);
    snprintf(line, sizeof line, "fuzz %s: some states accepted, some refused", what);
    check(f.accepted > 0 && f.refused > 0, line);
    snprintf(line, sizeof line, "fuzz %s: the good state then restores the step bit for bit", what);
    check(m->setState(m->c, good) == fmi2OK && m->doStep(m->c, t, 1e-3, fmi2True) == fmi2OK
          && m->getReal(m->c, f.out, (size_t)nout, y) == fmi2OK && memcmp(y, y_ref, sizeof(double) * nout) == 0, line);
    check(m->setState(m->c, good) == fmi2OK && m->freeState(m->c, &good) == fmi2OK, "fuzz: restored and freed");
    free(buf);
    free(work);
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, counting_calloc, free, NULL, NULL};
    Fmu beam, beam2, ctrl, ctrl2;
    long allocated;
    const char *bdir, *cdir;
    fmi2ValueReference vr_len, vr_beta, vr_w0, vr_act, vr_n, vr_vlim, vr_T, vr_mode, vr_ctrl_y;
    double h = 1e-3, value, w_ref, w, u_ref, u, t_last;
    fmi2FMUstate bstate = NULL, cstate = NULL, bstate2 = NULL;
    size_t size = 0;
    char *buf;
    int i, n_elem;

    if (argc != 3 && argc != 4) {
        fprintf(stderr, "usage: fmucheck BEAM_DIR CTRL_DIR [OTHER_BEAM_DIR]\n");
        return 2;
    }
    bdir = argv[1];
    cdir = argv[2];
    load(&beam, bdir, "beam", &cb);
    load(&ctrl, cdir, "controller", &cb);
    vr_len = vref(bdir, "beam_length");
    vr_beta = vref(bdir, "rayleigh_beta");
    vr_w0 = vref(bdir, "initial_tip_displacement");
    vr_act = vref(bdir, "actuator_voltage");
    vr_n = vref(bdir, "n_elements");
    vr_vlim = vref(cdir, "voltage_limit");
    vr_T = vref(cdir, "sample_period");
    vr_mode = vref(cdir, "control_law");
    vr_ctrl_y = vref(cdir, "sensor_voltage");

    /* --- refused values ---------------------------------------------------------------------- */
    quiet_logger = 1;
    value = 0.31;
    check(beam.setReal(beam.c, &vr_len, 1, &value) == fmi2Error, "structural beam_length refused (fmi2Error)");
    check(beam.getReal(beam.c, &vr_len, 1, &value) == fmi2OK && value == 0.3, "beam_length kept");
    value = -1.0;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2Error, "rayleigh_beta = -1 refused");
    value = NAN;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2Error, "rayleigh_beta = NaN refused");
    check(beam.setReal(beam.c, &vr_act, 1, &value) == fmi2Error, "input actuator_voltage = NaN refused");
    n_elem = 8;
    check(beam.setInteger(beam.c, &vr_n, 1, &n_elem) == fmi2Error, "structural n_elements refused");
    check(beam.setInteger(beam.c, &vr_beta, 1, &n_elem) == fmi2Error, "setInteger on a Real refused");
    {
        fmi2ValueReference bad = 100000;
        check(beam.setReal(beam.c, &bad, 1, &value) == fmi2Error, "unknown value reference refused");
        check(beam.getReal(beam.c, &bad, 1, &value) == fmi2Error, "getReal of unknown value reference refused");
    }
    value = 2e-3;
    check(ctrl.setReal(ctrl.c, &vr_T, 1, &value) == fmi2Error, "structural sample_period refused");
    i = 6; /* one past the last law (5 = pid) */
    check(ctrl.setInteger(ctrl.c, &vr_mode, 1, &i) == fmi2Error, "control_law = 6 refused");
    check(beam.doStep(beam.c, 0.0, h, fmi2True) == fmi2Error, "doStep before initialisation refused");
    quiet_logger = 0;
    value = 1e-4;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2OK, "rayleigh_beta = 1e-4 taken after refusals");

    /* --- a reference run: 300 steps, then 200 more ----------------------------------------- */
    init(&beam);
    init(&ctrl);
    quiet_logger = 1;
    value = 2e-4;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2Error, "fixed rayleigh_beta refused after init");
    value = 1e-4;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2OK, "fixed rayleigh_beta: its own value accepted");
    check(beam.enterInit(beam.c) == fmi2Error, "enterInitializationMode in step mode refused");
    quiet_logger = 0;
    loop(&beam, &ctrl, bdir, cdir, 0.0, h, 300, NULL);
    check(beam.getState(beam.c, &bstate) == fmi2OK && ctrl.getState(ctrl.c, &cstate) == fmi2OK, "getFMUstate");
    allocated = allocations;
    w_ref = loop(&beam, &ctrl, bdir, cdir, 300 * h, h, 200, &u_ref);
    check(allocations == allocated, "no allocation in 200 closed-loop steps (set, doStep, get)");

    /* --- restore and refused steps ----------------------------------------------------------- */
    check(beam.setState(beam.c, bstate) == fmi2OK && ctrl.setState(ctrl.c, cstate) == fmi2OK, "setFMUstate");
    quiet_logger = 1;
    check(beam.doStep(beam.c, 0.25, h, fmi2True) == fmi2Error, "doStep at a wrong communication point refused");
    check(beam.doStep(beam.c, 300 * h, -h, fmi2True) == fmi2Error, "doStep with a negative step refused");
    check(beam.doStep(beam.c, 300 * h, NAN, fmi2True) == fmi2Error, "doStep with a NaN step refused");
    check(ctrl.doStep(ctrl.c, 300 * h, 1.7 * h, fmi2True) == fmi2Discard,
          "controller step of 1.7 sample periods (past a sample, off the grid) discarded");
    quiet_logger = 0;
    check(beam.getRealStatus != NULL && beam.getRealStatus(beam.c, fmi2LastSuccessfulTime, &t_last) == fmi2OK
          && t_last == 300 * h, "lastSuccessfulTime is the restored time");
    w = loop(&beam, &ctrl, bdir, cdir, 300 * h, h, 200, &u);
    check(w == w_ref && u == u_ref, "after restore and refused steps: the same run, bit for bit");

    /* --- serialisation ----------------------------------------------------------------------- */
    check(beam.stateSize(beam.c, bstate, &size) == fmi2OK && size > 0, "serializedFMUstateSize");
    buf = (char *)malloc(size);
    check(beam.serialize(beam.c, bstate, buf, size) == fmi2OK, "serializeFMUstate");
    quiet_logger = 1;
    check(beam.deserialize(beam.c, buf, size - 1, &bstate2) == fmi2Error && bstate2 == NULL,
          "a state one byte short refused");
    buf[16] ^= 0x7f; /* the format field */
    check(beam.deserialize(beam.c, buf, size, &bstate2) == fmi2Error && bstate2 == NULL,
          "a state of another format refused");
    buf[16] ^= 0x7f;
    {
        /* the state's time (the header is 64 bytes, then the 48-byte tag, int mode, int interface, int
         * event_mode, padding, double time: the layout of model.h on this ABI) set to NaN: refused by the
         * content check */
        double nan = NAN, saved;
        memcpy(&saved, buf + 128, sizeof saved);
        check(saved == 300 * h, "the serialised state holds its time where expected");
        memcpy(buf + 128, &nan, sizeof nan);
        check(beam.deserialize(beam.c, buf, size, &bstate2) == fmi2Error && bstate2 == NULL,
              "a state with a NaN time refused");
        memcpy(buf + 128, &saved, sizeof saved);
    }
    quiet_logger = 0;
    check(beam.deserialize(beam.c, buf, size, &bstate2) == fmi2OK && bstate2 != NULL, "deserializeFMUstate");
    check(beam.setState(beam.c, bstate2) == fmi2OK && ctrl.setState(ctrl.c, cstate) == fmi2OK,
          "set the deserialised state");
    w = loop(&beam, &ctrl, bdir, cdir, 300 * h, h, 200, &u);
    check(w == w_ref && u == u_ref, "from the deserialised state: the same run, bit for bit");
    free(buf);

    /* --- foreign in-memory states, and fuzzed serialised ones --------------------------------------- */
    foreign_states(&beam, &ctrl, "beam given the controller's state");
    foreign_states(&ctrl, &beam, "controller given the beam's state");
    if (argc == 4) {
        Fmu other;
        load(&other, argv[3], "other-build", &cb);
        init(&other);
        foreign_states(&beam, &other, "beam given another build's beam state");
        foreign_states(&other, &beam, "another build given this beam's state");
        other.freeInstance(other.c);
        dlclose(other.lib);
    }
    {
        static const char *const beam_outs[] = {"sensor_voltage", "tip_displacement", "tip_velocity"};
        static const char *const ctrl_outs[] = {"actuator_voltage"};
        check(beam.setState(beam.c, bstate2) == fmi2OK && ctrl.setState(ctrl.c, cstate) == fmi2OK,
              "back to the saved states");
        fuzz_states(&beam, bdir, beam_outs, 3, "beam");
        fuzz_states(&ctrl, cdir, ctrl_outs, 1, "controller");
        check(beam.setState(beam.c, bstate2) == fmi2OK && ctrl.setState(ctrl.c, cstate) == fmi2OK,
              "back to the saved states after fuzzing");
        w = loop(&beam, &ctrl, bdir, cdir, 300 * h, h, 200, &u);
        check(w == w_ref && u == u_ref, "after the foreign states and the fuzzing: the same run, bit for bit");
    }

    /* --- a tunable parameter mid-run ---------------------------------------------------------- */
    value = 50.0;
    check(ctrl.setReal(ctrl.c, &vr_vlim, 1, &value) == fmi2OK, "tunable voltage_limit = 50 V in step mode");
    loop(&beam, &ctrl, bdir, cdir, 500 * h, h, 10, NULL);
    check(ctrl.getReal(ctrl.c, &(fmi2ValueReference){vref(cdir, "actuator_voltage")}, 1, &u) == fmi2OK
          && fabs(u) <= 50.0, "the command stays within the new limit");

    /* --- reset, and a second instance ------------------------------------------------------- */
    check(beam.reset(beam.c) == fmi2OK && ctrl.reset(ctrl.c) == fmi2OK, "fmi2Reset");
    value = 1e-4;
    check(beam.setReal(beam.c, &vr_beta, 1, &value) == fmi2OK, "rayleigh_beta after reset");
    init(&beam);
    init(&ctrl);
    loop(&beam, &ctrl, bdir, cdir, 0.0, h, 300, NULL);
    w = loop(&beam, &ctrl, bdir, cdir, 300 * h, h, 200, &u);
    check(w == w_ref && u == u_ref, "after reset: the same run, bit for bit");
    load(&beam2, bdir, "beam2", &cb);
    load(&ctrl2, cdir, "controller2", &cb);
    check(beam2.setReal(beam2.c, &vr_beta, 1, &value) == fmi2OK, "second instance: rayleigh_beta");
    init(&beam2);
    init(&ctrl2);
    loop(&beam2, &ctrl2, bdir, cdir, 0.0, h, 300, NULL);
    w = loop(&beam2, &ctrl2, bdir, cdir, 300 * h, h, 200, &u);
    check(w == w_ref && u == u_ref, "a second instance alongside: the same run, bit for bit");
    value = 0.02;
    check(beam2.setReal(beam2.c, &vr_w0, 1, &value) == fmi2Error, "fixed initial_tip_displacement after init");

    /* --- a step of 5000 samples (the certified closed-form jump), and the other laws --------- */
    {
        Fmu c3, c4;
        fmi2ValueReference act = vref(cdir, "actuator_voltage"), rm = vref(cdir, "reduction_method");
        int two = 2, four = 4;
        double y = 0.05;
        load(&c3, cdir, "controller3", &cb);
        check(c3.setInteger(c3.c, &rm, 1, &two) == fmi2OK, "reduction_method = 2 (modal)");
        init(&c3);
        check(c3.setReal(c3.c, &vr_ctrl_y, 1, &y) == fmi2OK, "held sensor_voltage");
        check(c3.doStep(c3.c, 0.0, 5000 * h, fmi2True) == fmi2OK, "one step of 5000 sample periods");
        check(c3.getReal(c3.c, &act, 1, &u) == fmi2OK && isfinite(u) && fabs(u) <= 100.0, "its command is bounded");
        load(&c4, cdir, "controller4", &cb);
        check(c4.setInteger(c4.c, &vr_mode, 1, &four) == fmi2OK, "control_law = 4 (direct)");
        init(&c4);
        check(c4.setReal(c4.c, &vr_ctrl_y, 1, &y) == fmi2OK && c4.doStep(c4.c, 0.0, h, fmi2True) == fmi2OK
              && c4.getReal(c4.c, &act, 1, &u) == fmi2OK && u == -100.0, "direct feedback saturates at -100 V");
        c3.freeInstance(c3.c);
        c4.freeInstance(c4.c);
        dlclose(c3.lib);
        dlclose(c4.lib);
    }

    /* --- terminate and free -------------------------------------------------------------------- */
    check(beam.terminate(beam.c) == fmi2OK, "terminate");
    quiet_logger = 1;
    check(beam.doStep(beam.c, 0.5, h, fmi2True) == fmi2Error, "doStep after terminate refused");
    check(beam.setReal(beam.c, &vr_act, 1, &value) == fmi2Error, "setReal after terminate refused");
    quiet_logger = 0;
    (void)vr_ctrl_y;
    beam.freeState(beam.c, &bstate);
    beam.freeState(beam.c, &bstate2);
    ctrl.freeState(ctrl.c, &cstate);
    beam.freeInstance(beam.c);
    ctrl.freeInstance(ctrl.c);
    beam2.freeInstance(beam2.c);
    ctrl2.freeInstance(ctrl2.c);
    dlclose(beam.lib);
    dlclose(ctrl.lib);
    dlclose(beam2.lib);
    dlclose(ctrl2.lib);
    printf("fmucheck: %d of %d checks passed\n", checks - failures, checks);
    return failures == 0 ? 0 : 1;
}
