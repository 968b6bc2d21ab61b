/* The null model: a standalone FMU's own FMI plumbing and interface (its model_data.h) with hooks
 * that do nothing -- the floor of an FMI 2.0 C FMU of this interface in a host. Compiled by
 * benchmarks/bench_standalone.py against an extracted standalone FMU's sources. */
#include "model_data.h"

typedef struct {
    int unused;
} ModelState;

typedef struct {
    int unused;
} ModelWork;

#include "smartbeam_fmu.h"

static void model_reset(Instance *in) { (void)in; }

static int model_check_parameter(const Instance *in, fmi2ValueReference vr, double value, char *msg, size_t n) {
    (void)in; (void)vr; (void)value; (void)msg; (void)n;
    return 0;
}

static void model_parameters_changed(Instance *in, fmi2ValueReference vr) { (void)in; (void)vr; }

static int model_initialize(Instance *in, char *msg, size_t n) {
    (void)in; (void)msg; (void)n;
    return 0;
}

static fmi2Status model_step(Instance *in, double t, double h, char *msg, size_t n) {
    (void)in; (void)t; (void)h; (void)msg; (void)n;
    return fmi2OK;
}

static int model_check_state(const Instance *in, const State *s, char *msg, size_t n) {
    (void)in; (void)s; (void)msg; (void)n;
    return 0;
}

static void model_state_changed(Instance *in) { (void)in; }
