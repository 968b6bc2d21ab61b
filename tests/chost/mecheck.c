/* Model Exchange checks of the standalone FMUs in a plain C host (also run under AddressSanitizer/UBSan).
 *
 *   mecheck BEAM_DIR CTRL_DIR SOURCE_DIR
 *
 * Every check prints one line "ok ..." or "FAIL ..."; the program exits 0 only if every check passed.
 * What is checked:
 *   - the closed loop through Model Exchange (the beam's derivatives integrated by classical RK4 with
 *     100 steps per sample, the controller's samples as its time events) gives the Co-Simulation closed
 *     loop of the same FMUs to 1e-6 of the release over 1 s (RK4's error; the exact comparison with
 *     CVode is the Python tests');
 *   - the controller's next event times are exactly k T (a product, bit for bit), the source's are its
 *     window edges, its force keeps its left limit at an edge until the edge's event and is the burst's
 *     value after it;
 *   - no allocateMemory call in the loop (derivatives, states, events, time);
 *   - refusals keep the state: non-finite or overflowing continuous states and a load that is not finite
 *     (fmi2Discard: a smaller step), calls of the other interface or out of order (fmi2Error), a wrong nx;
 *     the next good call works;
 *   - FMU states in Model Exchange restore a run bit for bit; a Co-Simulation instance's state is refused;
 *   - everything is freed and the libraries closed. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmuload.h"

#define MAXX 4096

static int failures = 0, checks = 0;
static int quiet_logger = 0;
static long allocations = 0;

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

static size_t count(const char *text, const char *pattern) {
    size_t n = 0;
    const char *p = text;
    while ((p = strstr(p, pattern)) != NULL) {
        n++;
        p += strlen(pattern);
    }
    return n;
}

typedef struct {
    Fmu *b, *c, *s;
    size_t nx;
    fmi2ValueReference b_act, b_tip_force, b_sensor, b_tip, c_sensor, c_act, s_force;
} Loop;

static double get1(Fmu *m, fmi2ValueReference vr) {
    double v = NAN;
    m->getReal(m->c, &vr, 1, &v);
    return v;
}

static void set1(Fmu *m, fmi2ValueReference vr, double v) { m->setReal(m->c, &vr, 1, &v); }

/* the event iteration of all three at t, in the loop's order; returns the next time event (the
 * controller's own in *ctrl_next) */
static double events(Loop *L, double t, int *ok, double *ctrl_next) {
    fmi2EventInfo e;
    double next = HUGE_VAL;
    Fmu *all[3];
    int i;
    all[0] = L->b;
    all[1] = L->s;
    all[2] = L->c;
    for (i = 0; i < 3; i++) *ok &= all[i]->setTime(all[i]->c, t) == fmi2OK;
    *ok &= L->b->newDiscreteStates(L->b->c, &e) == fmi2OK;
    if (e.nextEventTimeDefined) next = e.nextEventTime;
    *ok &= L->s->newDiscreteStates(L->s->c, &e) == fmi2OK;
    if (e.nextEventTimeDefined && e.nextEventTime < next) next = e.nextEventTime;
    set1(L->b, L->b_tip_force, get1(L->s, L->s_force));
    set1(L->c, L->c_sensor, get1(L->b, L->b_sensor));
    *ok &= L->c->newDiscreteStates(L->c->c, &e) == fmi2OK && e.nextEventTimeDefined;
    *ctrl_next = e.nextEventTime;
    if (e.nextEventTime < next) next = e.nextEventTime;
    set1(L->b, L->b_act, get1(L->c, L->c_act));
    return next;
}

static void mode(Loop *L, int event, int *ok) {
    Fmu *all[3];
    int i;
    all[0] = L->b;
    all[1] = L->s;
    all[2] = L->c;
    for (i = 0; i < 3; i++)
        *ok &= (event ? all[i]->enterEventMode(all[i]->c) : all[i]->enterContinuousTimeMode(all[i]->c)) == fmi2OK;
}

static void deriv(Loop *L, double t, const double *x, double *dx, int *ok) {
    *ok &= L->b->setTime(L->b->c, t) == fmi2OK;
    *ok &= L->b->setContinuousStates(L->b->c, x, L->nx) == fmi2OK;
    *ok &= L->b->getDerivatives(L->b->c, dx, L->nx) == fmi2OK;
}

/* RK4 from t over `steps` steps of h (the beam's inputs held); the states end in the beam */
static void rk4(Loop *L, double t, double h, int steps, int *ok) {
    static double x[MAXX], k1[MAXX], k2[MAXX], k3[MAXX], k4[MAXX], y[MAXX];
    size_t i, n = L->nx;
    int s;
    *ok &= L->b->getContinuousStates(L->b->c, x, n) == fmi2OK;
    for (s = 0; s < steps; s++) {
        double ts = t + s * h;
        deriv(L, ts, x, k1, ok);
        for (i = 0; i < n; i++) y[i] = x[i] + 0.5 * h * k1[i];
        deriv(L, ts + 0.5 * h, y, k2, ok);
        for (i = 0; i < n; i++) y[i] = x[i] + 0.5 * h * k2[i];
        deriv(L, ts + 0.5 * h, y, k3, ok);
        for (i = 0; i < n; i++) y[i] = x[i] + h * k3[i];
        deriv(L, ts + h, y, k4, ok);
        for (i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    *ok &= L->b->setTime(L->b->c, t + steps * h) == fmi2OK;
    *ok &= L->b->setContinuousStates(L->b->c, x, n) == fmi2OK;
}

/* samples k0 .. k1-1 of the ME loop (period T, the source's events on the way); returns 1 if all calls
 * were fmi2OK and every controller event came at exactly k T; the tip displacement at each sample
 * instant in w[k] (if w) */
static int run_me(Loop *L, double T, long k0, long k1, double *next_event, double *w) {
    int ok = 1, exact = 1;
    long k;
    double ctrl_next;
    for (k = k0; k < k1; k++) {
        double t = (double)k * T, t1 = (double)(k + 1) * T;
        if (*next_event < t1 && *next_event > t) { /* a source edge inside the sample: to it, event, on */
            double te = *next_event;
            rk4(L, t, (te - t) / 100.0, 100, &ok);
            mode(L, 1, &ok);
            *next_event = events(L, te, &ok, &ctrl_next);
            mode(L, 0, &ok);
            exact &= ctrl_next == t1; /* an event off the sample grid changes nothing of the controller */
            rk4(L, te, (t1 - te) / 100.0, 100, &ok);
        } else {
            rk4(L, t, T / 100.0, 100, &ok);
        }
        mode(L, 1, &ok);
        *next_event = events(L, t1, &ok, &ctrl_next);
        mode(L, 0, &ok);
        exact &= ctrl_next == (double)(k + 2) * T;
        if (w) w[k + 1 - k0] = get1(L->b, L->b_tip);
    }
    return ok && exact;
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, counting_calloc, free, NULL, NULL};
    Fmu b, c, s, bcs, ccs;
    Loop L;
    const char *bdir, *cdir, *sdir;
    static double w_me[1001], w_cs[1001], w_first[201], w_again[201], x0[MAXX], xs[MAXX], dx[MAXX];
    double T = 1e-3, next, worst = 0.0, ctrl_next;
    long before;
    int ok, i;
    fmi2EventInfo e;
    fmi2FMUstate state = NULL, cs_state = NULL;
    fmi2ValueReference vr;
    double v;
    if (argc != 4) {
        fprintf(stderr, "usage: mecheck BEAM_DIR CTRL_DIR SOURCE_DIR\n");
        return 2;
    }
    bdir = argv[1];
    cdir = argv[2];
    sdir = argv[3];
    load_as(&b, bdir, "beam", &cb, fmi2ModelExchange);
    load_as(&c, cdir, "controller", &cb, fmi2ModelExchange);
    load_as(&s, sdir, "source", &cb, fmi2ModelExchange);
    check(b.enterEventMode && b.setContinuousStates && b.getDerivatives && b.getNominals,
          "the beam exports the Model Exchange functions");
    memset(&L, 0, sizeof L);
    L.b = &b;
    L.c = &c;
    L.s = &s;
    L.nx = count(model_description(bdir), "derivative=\"");
    check(L.nx > 0 && L.nx <= MAXX && L.nx % 2 == 0, "the beam declares its states' derivatives");
    L.b_act = vref(bdir, "actuator_voltage");
    L.b_tip_force = vref(bdir, "tip_force");
    L.b_sensor = vref(bdir, "sensor_voltage");
    L.b_tip = vref(bdir, "tip_displacement");
    L.c_sensor = vref(cdir, "sensor_voltage");
    L.c_act = vref(cdir, "actuator_voltage");
    L.s_force = vref(sdir, "tip_force");
    T = 1e-3; /* the controller's default sample_period */
    vr = vref(cdir, "sample_period");
    c.getReal(c.c, &vr, 1, &T);

    /* the source: a constant 0.5 N from 0.1045 s for 0.2 s (edges between samples) */
    vr = vref(sdir, "amplitude"); v = 0.5; s.setReal(s.c, &vr, 1, &v);
    vr = vref(sdir, "start_time"); v = 0.1045; s.setReal(s.c, &vr, 1, &v);
    vr = vref(sdir, "duration"); v = 0.2; s.setReal(s.c, &vr, 1, &v);
    ok = 1;
    for (i = 0; i < 3; i++) {
        Fmu *m = i == 0 ? &b : i == 1 ? &c : &s;
        ok &= m->setupExperiment(m->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK;
        ok &= m->enterInit(m->c) == fmi2OK;
        ok &= m->exitInit(m->c) == fmi2OK;
    }
    check(ok, "three instances initialised for Model Exchange");
    check(b.getNominals(b.c, xs, L.nx) == fmi2OK, "getNominalsOfContinuousStates");
    ok = 1;
    for (i = 0; i < (int)L.nx; i++) ok &= isfinite(xs[i]) && xs[i] > 0.0;
    check(ok, "every nominal is positive and finite");
    ok = 1;
    next = events(&L, 0.0, &ok, &ctrl_next);
    check(ok && next == T && ctrl_next == T, "the initial event iteration: the next event is the first sample");
    mode(&L, 0, &ok);

    /* the closed loop over 1 s; no allocation in it */
    before = allocations;
    w_me[0] = get1(&b, L.b_tip);
    check(run_me(&L, T, 0, 1000, &next, w_me), "1000 samples through Model Exchange, every call fmi2OK, "
          "the controller's events at exactly k T");
    check(allocations == before, "no allocateMemory call in the Model Exchange loop");

    /* the same closed loop in Co-Simulation (the source's force given by the host at the same instants) */
    load(&bcs, bdir, "beam-cs", &cb);
    load(&ccs, cdir, "controller-cs", &cb);
    ok = 1;
    for (i = 0; i < 2; i++) {
        Fmu *m = i == 0 ? &bcs : &ccs;
        ok &= m->setupExperiment(m->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK;
        ok &= m->enterInit(m->c) == fmi2OK;
        ok &= m->exitInit(m->c) == fmi2OK;
    }
    w_cs[0] = get1(&bcs, L.b_tip);
    for (i = 0; i < 1000; i++) {
        double t = i * T, y, u, f0, f1;
        /* the force of the ME run: 0.5 N over [0.1045, 0.3045); on a sample it is the sample's average */
        f0 = t > 0.1045 ? t : 0.1045;
        f1 = t + T < 0.3045 ? t + T : 0.3045;
        y = get1(&bcs, L.b_sensor);
        set1(&ccs, L.c_sensor, y);
        ok &= ccs.doStep(ccs.c, t, T, fmi2True) == fmi2OK;
        u = get1(&ccs, L.c_act);
        if (f1 > f0) { /* split the beam's step at the edges, as the ME run does */
            double ta = f0, tb = f1;
            if (ta > t) {
                set1(&bcs, L.b_tip_force, 0.0);
                ok &= bcs.doStep(bcs.c, t, ta - t, fmi2True) == fmi2OK;
            }
            set1(&bcs, L.b_tip_force, 0.5);
            ok &= bcs.doStep(bcs.c, ta, tb - ta, fmi2True) == fmi2OK;
            if (tb < t + T) {
                set1(&bcs, L.b_tip_force, 0.0);
                ok &= bcs.doStep(bcs.c, tb, t + T - tb, fmi2True) == fmi2OK;
            }
        } else {
            set1(&bcs, L.b_tip_force, 0.0);
            ok &= bcs.doStep(bcs.c, t, T, fmi2True) == fmi2OK;
        }
        set1(&bcs, L.b_act, u);
        w_cs[i + 1] = get1(&bcs, L.b_tip);
    }
    for (i = 0; i <= 1000; i++) {
        double d = fabs(w_me[i] - w_cs[i]);
        if (d > worst) worst = d;
    }
    printf("worst difference ME (RK4) - CS: %.3g m of a 0.01 m release\n", worst);
    check(ok && worst <= 1e-6 * 0.01, "the Model Exchange closed loop is the Co-Simulation one within 1e-6 of the "
          "release over 1 s");

    /* FMU states in Model Exchange: from 1 s on, twice */
    check(b.getState(b.c, &state) == fmi2OK, "beam getFMUstate in Model Exchange");
    {
        fmi2FMUstate cstate = NULL, sstate = NULL;
        double next_saved = next;
        check(c.getState(c.c, &cstate) == fmi2OK && s.getState(s.c, &sstate) == fmi2OK, "controller and source "
              "getFMUstate");
        ok = run_me(&L, T, 1000, 1200, &next, w_first);
        check(b.setState(b.c, state) == fmi2OK && c.setState(c.c, cstate) == fmi2OK && s.setState(s.c, sstate)
              == fmi2OK, "setFMUstate of all three");
        next = next_saved;
        ok &= run_me(&L, T, 1000, 1200, &next, w_again);
        check(ok && memcmp(w_first + 1, w_again + 1, 200 * sizeof(double)) == 0,
              "the restored states run the same 200 samples again, bit for bit");
        c.freeState(c.c, &cstate);
        s.freeState(s.c, &sstate);
    }
    /* a Co-Simulation instance's state is refused by a Model Exchange one, and the instance runs on */
    quiet_logger = 1;
    check(bcs.getState(bcs.c, &cs_state) == fmi2OK, "beam getFMUstate in Co-Simulation");
    check(b.setState(b.c, cs_state) == fmi2Error, "a Co-Simulation state refused by a Model Exchange instance");
    bcs.freeState(bcs.c, &cs_state);

    /* refusals keep the state */
    check(b.getContinuousStates(b.c, x0, L.nx) == fmi2OK, "getContinuousStates");
    memcpy(xs, x0, sizeof(double) * L.nx);
    xs[0] = NAN;
    check(b.setContinuousStates(b.c, xs, L.nx) == fmi2Discard, "a NaN state discarded (a smaller step, FMI says)");
    xs[0] = 1e308;
    for (i = 1; i < (int)L.nx; i++) xs[i] = 1e308;
    check(b.setContinuousStates(b.c, xs, L.nx) == fmi2Discard, "states whose outputs overflow discarded");
    check(b.setContinuousStates(b.c, x0, L.nx + 1) == fmi2Error, "a wrong nx refused");
    check(b.getContinuousStates(b.c, xs, L.nx) == fmi2OK && memcmp(xs, x0, sizeof(double) * L.nx) == 0,
          "the states are kept");
    set1(&b, L.b_tip_force, 1e308);
    check(b.getDerivatives(b.c, dx, L.nx) == fmi2Discard, "a tip force whose modal load is not finite: "
          "getDerivatives discards");
    set1(&b, L.b_tip_force, 0.0);
    check(b.getDerivatives(b.c, dx, L.nx) == fmi2OK, "and the next good call works");
    check(b.doStep(b.c, 1.0, T, fmi2True) == fmi2Error, "doStep on a Model Exchange instance refused");
    check(bcs.setTime(bcs.c, 1.0) == fmi2Error, "setTime on a Co-Simulation instance refused");
    check(b.newDiscreteStates(b.c, &e) == fmi2Error, "newDiscreteStates in continuous-time mode refused");
    check(b.enterContinuousTimeMode(b.c) == fmi2Error, "continuous-time mode entered twice refused");
    check(c.setTime(c.c, NAN) == fmi2Error, "a NaN time refused");
    quiet_logger = 0;

    /* the source's events: its edges, and its value after each */
    {
        Fmu s2;
        double f;
        int edges_ok = 1;
        load_as(&s2, sdir, "source2", &cb, fmi2ModelExchange);
        vr = vref(sdir, "amplitude"); v = 2.0; s2.setReal(s2.c, &vr, 1, &v);
        vr = vref(sdir, "frequency"); v = 5.0; s2.setReal(s2.c, &vr, 1, &v);
        vr = vref(sdir, "start_time"); v = 0.25; s2.setReal(s2.c, &vr, 1, &v);
        vr = vref(sdir, "duration"); v = 0.5; s2.setReal(s2.c, &vr, 1, &v);
        edges_ok &= s2.setupExperiment(s2.c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK;
        edges_ok &= s2.enterInit(s2.c) == fmi2OK && s2.exitInit(s2.c) == fmi2OK;
        edges_ok &= s2.newDiscreteStates(s2.c, &e) == fmi2OK && e.nextEventTimeDefined && e.nextEventTime == 0.25;
        edges_ok &= s2.enterContinuousTimeMode(s2.c) == fmi2OK && s2.setTime(s2.c, 0.25) == fmi2OK;
        edges_ok &= get1(&s2, L.s_force) == 0.0; /* at the edge, before its event: still the left limit */
        edges_ok &= s2.enterEventMode(s2.c) == fmi2OK;
        edges_ok &= s2.newDiscreteStates(s2.c, &e) == fmi2OK && e.nextEventTimeDefined && e.nextEventTime == 0.75;
        edges_ok &= s2.enterContinuousTimeMode(s2.c) == fmi2OK && s2.setTime(s2.c, 0.3) == fmi2OK;
        f = get1(&s2, L.s_force);
        edges_ok &= f == 2.0 * sin(2.0 * 3.141592653589793 * 5.0 * (0.3 - 0.25)); /* the burst's arithmetic */
        edges_ok &= s2.setTime(s2.c, 0.75) == fmi2OK;
        edges_ok &= get1(&s2, L.s_force) == 2.0 * sin(2.0 * 3.141592653589793 * 5.0 * (0.75 - 0.25)); /* left limit */
        edges_ok &= s2.enterEventMode(s2.c) == fmi2OK && s2.newDiscreteStates(s2.c, &e) == fmi2OK
                    && !e.nextEventTimeDefined && get1(&s2, L.s_force) == 0.0;
        check(edges_ok, "the source's events are its window edges; its force is the burst's");
        s2.terminate(s2.c);
        s2.freeInstance(s2.c);
        dlclose(s2.lib);
    }

    check(b.freeState(b.c, &state) == fmi2OK && state == NULL, "freeFMUstate");
    check(b.terminate(b.c) == fmi2OK && c.terminate(c.c) == fmi2OK && s.terminate(s.c) == fmi2OK, "terminate");
    b.freeInstance(b.c);
    c.freeInstance(c.c);
    s.freeInstance(s.c);
    bcs.freeInstance(bcs.c);
    ccs.freeInstance(ccs.c);
    dlclose(b.lib);
    dlclose(c.lib);
    dlclose(s.lib);
    dlclose(bcs.lib);
    dlclose(ccs.lib);
    printf("mecheck: %d of %d checks passed\n", checks - failures, checks);
    return failures == 0 ? 0 : 1;
}
