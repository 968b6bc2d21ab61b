/* The null model: a standalone FMU's own FMI layer, core and interface (its model_data.*) with hooks
 * that do nothing -- the floor of an FMI 2.0 C FMU of this interface in a host. Compiled by
 * benchmarks/bench_standalone.py against an extracted standalone FMU's sources, with
 * -DMODEL_HEADER='"null_model.h"' (fmi2.c or fmi3.c, core.c, model_data.c and this file) and -DNULL_NX=n for
 * as many continuous states as that FMU's. */
#include "model.h"

void model_reset(Instance *in) { (void)in; }

int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    (void)in; (void)vr; (void)value; (void)msg; (void)n;
    return 0;
}

void model_parameters_changed(Instance *in, unsigned int vr) { (void)in; (void)vr; }

int model_initialize(Instance *in, char *msg, size_t n) {
    (void)in; (void)msg; (void)n;
    return 0;
}

SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n) {
    (void)in; (void)t; (void)h; (void)msg; (void)n;
    return SB_OK;
}

int model_check_state(const Instance *in, const State *s, char *msg, size_t n) {
    (void)in; (void)s; (void)msg; (void)n;
    return 0;
}

void model_state_changed(Instance *in) { (void)in; }

void model_get_x(const Instance *in, double *x) {
    int i;
    for (i = 0; i < NX; i++) x[i] = in->st.m.x[i];
}

int model_set_x(Instance *in, const double *x, char *msg, size_t n) {
    int i;
    (void)msg; (void)n;
    for (i = 0; i < NX; i++) in->st.m.x[i] = x[i];
    return 0;
}

int model_derivatives(const Instance *in, double *dx, char *msg, size_t n) {
    int i;
    (void)in; (void)msg; (void)n;
    for (i = 0; i < NX; i++) dx[i] = 0.0;
    return 0;
}

void model_nominals(double *x) { (void)x; }

void model_time_changed(Instance *in) { (void)in; }

SbStatus model_event(Instance *in, int *next_defined, double *next_time, char *msg, size_t n) {
    (void)in; (void)msg; (void)n;
    *next_defined = 0;
    *next_time = 0.0;
    return SB_OK;
}

void model_values(Instance *in) { (void)in; }

double model_partial(const Instance *in, unsigned int unknown, unsigned int known) {
    (void)in; (void)unknown; (void)known;
    return 0.0; /* not provided: PROVIDES_JACOBIAN 0 */
}
