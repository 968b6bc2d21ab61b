/* smartbeam standalone Support FMU: the support a mounted beam is clamped to (SmartBeamOnSupport.ssp).
 *
 * A mass m on a spring k and a damper c to the ground (which may move: ground_acceleration a_g); z is
 * the support's displacement from the ground, a = z'' + a_g its absolute acceleration; the attached
 * bodies push on it with beam_force - attached_mass a. With M = m + attached_mass,
 *
 *     M a = drive_force + beam_force - c z' - k z,    z'' = a - a_g,
 *
 * stepped by its exact zero-order hold over held inputs (oscillator.c), with the arithmetic of
 * smartbeam.runtime.support, so that both kinds give the same bits. The acceleration depends on the
 * inputs directly and is made when read. Model Exchange: [z; z'] are the continuous states; no events.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "oscillator.h"

static double total_mass(const State *st) { return st->v[VR_support_mass] + st->v[VR_attached_mass]; }

static double acceleration(const State *st, const double *z) {
    return (st->v[VR_drive_force] + st->v[VR_beam_force] - st->v[VR_support_damping] * z[1]
            - st->v[VR_support_stiffness] * z[0]) / total_mass(st);
}

static void outputs(State *st) {
    st->v[VR_displacement] = st->m.z[0];
    st->v[VR_velocity] = st->m.z[1];
}

void model_reset(Instance *in) {
    in->st.m.z[0] = in->st.m.z[1] = 0.0; /* at rest on the ground */
    in->w.h = 0.0;
    outputs(&in->st);
}

int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    (void)in; (void)vr; (void)value; (void)msg; (void)n;
    return 0; /* the support's parameters have their bounds only */
}

void model_parameters_changed(Instance *in, unsigned int vr) {
    (void)vr;
    in->w.h = 0.0; /* the coefficients follow the parameters */
}

int model_initialize(Instance *in, char *msg, size_t n) {
    (void)msg; (void)n;
    model_reset(in);
    return 0;
}

static void step_coefficients(Instance *in, double h) {
    ModelWork *w = &in->w;
    const State *st = &in->st;
    double M = total_mass(st), w2 = st->v[VR_support_stiffness] / M, c = st->v[VR_support_damping] / M;
    double g, dg, G, p11, b[3];
    int j;
    sb_osc_zoh(w2, c, h, &g, &dg, &G, &p11);
    b[0] = 1.0 / M;
    b[1] = 1.0 / M;
    b[2] = -1.0;
    w->e00 = p11;
    w->e10 = -w2 * g;
    w->v00 = g;
    w->v10 = dg;
    for (j = 0; j < 3; j++) {
        w->g0[j] = G * b[j];
        w->g1[j] = g * b[j];
    }
    w->h = h;
}

SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n) {
    ModelWork *w = &in->w;
    State *st = &in->st;
    double u[3], f0, f1, z0, z1;
    (void)t;
    if (h != w->h) step_coefficients(in, h);
    u[0] = st->v[VR_drive_force];
    u[1] = st->v[VR_beam_force];
    u[2] = st->v[VR_ground_acceleration];
    f0 = w->g0[0] * u[0] + w->g0[1] * u[1] + w->g0[2] * u[2];
    f1 = w->g1[0] * u[0] + w->g1[1] * u[1] + w->g1[2] * u[2];
    z0 = w->e00 * st->m.z[0] + w->v00 * st->m.z[1] + f0;
    z1 = w->e10 * st->m.z[0] + w->v10 * st->m.z[1] + f1;
    if (!isfinite(z0) || !isfinite(z1)) {
        char a[32], b[32], c[32], d[32];
        snprintf(msg, n, "the step of %s s with drive_force = %s, beam_force = %s and ground_acceleration = %s "
                 "would make the support's state non-finite", sb_num(h, a), sb_num(u[0], b), sb_num(u[1], c),
                 sb_num(u[2], d));
        return SB_DISCARD;
    }
    st->m.z[0] = z0;
    st->m.z[1] = z1;
    outputs(st);
    return SB_OK;
}

int model_check_state(const Instance *in, const State *s, char *msg, size_t n) {
    (void)in;
    if (!isfinite(s->m.z[0]) || !isfinite(s->m.z[1])) {
        snprintf(msg, n, "the state's support state z is not finite");
        return 1;
    }
    return 0;
}

void model_state_changed(Instance *in) {
    in->w.h = 0.0; /* coefficients are remade at the next step */
    outputs(&in->st);
}

/* --- Model Exchange ---------------------------------------------------------------------------------- */

void model_get_x(const Instance *in, double *x) { memcpy(x, in->st.m.z, sizeof in->st.m.z); }

int model_set_x(Instance *in, const double *x, char *msg, size_t n) {
    (void)msg; (void)n;
    memcpy(in->st.m.z, x, sizeof in->st.m.z);
    outputs(&in->st);
    return 0;
}

int model_derivatives(const Instance *in, double *dx, char *msg, size_t n) {
    (void)msg; (void)n;
    dx[0] = in->st.m.z[1];
    dx[1] = acceleration(&in->st, in->st.m.z) - in->st.v[VR_ground_acceleration];
    return 0;
}

void model_nominals(double *x) {
    x[0] = 1e-3; /* 1 mm */
    x[1] = 1e-2; /* 10 mm/s */
}

void model_time_changed(Instance *in) { (void)in; }

SbStatus model_event(Instance *in, int *next_defined, double *next_time, char *msg, size_t n) {
    (void)in; (void)msg; (void)n;
    *next_defined = 0; /* the support has no events of its own */
    *next_time = 0.0;
    return SB_OK;
}

void model_values(Instance *in) {
    State *st = &in->st;
    st->v[VR_acceleration] = acceleration(st, st->m.z);
    st->v[VR_STATES] = st->m.z[0];
    st->v[VR_STATES + 1] = st->m.z[1];
    model_derivatives(in, st->v + VR_DERIVATIVES, NULL, 0);
}

double model_partial(const Instance *in, unsigned int unknown, unsigned int known) {
    (void)in; (void)unknown; (void)known;
    return 0.0; /* not provided: PROVIDES_JACOBIAN 0 */
}
