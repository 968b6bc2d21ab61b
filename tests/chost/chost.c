/* A minimal non-Python FMI 2.0 Co-Simulation host: the closed loop of a plant FMU and a
 * controller FMU, as OMSimulator, fmusim or a C++ framework would run it.
 *
 *   chost BEAM_DIR CTRL_DIR STOP_TIME STEP [refuse]
 *
 * BEAM_DIR and CTRL_DIR are extracted FMUs (pythonfmu or standalone: the library is the model
 * description's modelIdentifier). At every communication point the host reads the
 * plant's sensor_voltage and the controller's actuator_voltage, sets each into the other and
 * steps both (a Jacobi master, like FMPy's). It prints the final tip displacement and the
 * largest |actuator_voltage| with 17 digits, frees both instances, closes both libraries and
 * exits 0; on any FMI error it prints the call and exits 1. With "refuse", it first sets the
 * beam a bad beam_length three times (each must return fmi2OK: the value is refused and logged),
 * expects the first doStep to return fmi2Discard, prints its status, frees everything and exits
 * 0. Built against the FMI 2.0 headers that FMPy ships (fmpy/c-code). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmuload.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    if (status >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", name, category, message);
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
    load(&beam, bdir, "beam", &cb);
    load(&ctrl, cdir, "controller", &cb);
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
