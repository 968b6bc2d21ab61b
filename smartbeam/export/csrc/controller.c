/* smartbeam standalone AvcController FMU: the digital vibration controller.
 *
 * model_data.h (generated at build time by smartbeam from the designs python-control made) holds
 * every designed compensator (reduction_method 1 = balanced, 2 = modal truncation; control_law
 * 1 = pole_placement, 2 = lqg, 3 = ppf, 5 = pid: all of the observer form) as the fused update W of
 * smartbeam.runtime.laws.ObserverCompensator, with whether its closed loop with the full plant is
 * stable (an unstable one is refused on leaving initialization mode): with z = [x; u; y],
 *
 *     [x+; v+] = W z,    W = [[F, G, L], [-K F, -K G, -K L]],  F = Phi - L C,
 *     u+ = sat(v+, +-voltage_limit)           (the observer sees the saturated command)
 *
 * and, for steps of many samples with the measurement held, each saturation regime's affine map
 * x+ = A x + c with a bound on sup_j ||A^j|| (the certificate of smartbeam.runtime.laws). Direct
 * feedback (control_law 4 = LAW_DIRECT) is u[k+1] = sat(-g y[k]). Samples fall at multiples of sample_period T
 * (within the relative TIME_RTOL, in units of T); a communication step runs the samples in [t, t + h)
 * with the input held at its value at t. It is accepted if it ends before the next sample instant
 * after t (it holds the command: any length, e.g. the 1e-13 s last step of a master that sums t += h
 * and clips at the stop time) or on a sample instant (a multiple of T runs that many samples with the
 * input held); a step that passes a sample instant and ends off the grid is discarded (its step size
 * does not fit T: every later sample would take an input up to h old). As smartbeam.runtime.controller.
 *
 * Model Exchange: the same samples as time events at k T (nextEventTime, a product k T, never a running
 * sum). At each, the command computed at the previous sample becomes the output and the observer takes
 * the sensor voltage the importer feeds then: the output holds the command over the sample exactly as
 * a Co-Simulation step of T does (an event at a time that is no sample instant changes nothing; one that
 * comes late, after a missed instant, runs one sample).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

/* Up to this many samples a held-input run is stepped sample by sample; beyond, once a regime is
 * certain, it jumps in closed form. */
#define SEQUENTIAL_MAX 1000
/* Most samples stepped one by one before a regime is certain (then the step is discarded). */
#define TRANSIENT_MAX 1000000L

/* the tolerance of a time e (in sample periods) being a sample instant: TIME_RTOL relative, at most
 * STEP_FRACTION of a sample (as smartbeam.runtime.controller._sample_tol) */
static double sample_tol(double e) {
    double tol = TIME_RTOL * (fabs(e) > 1.0 ? fabs(e) : 1.0);
    return tol < STEP_FRACTION ? tol : STEP_FRACTION;
}

static double saturate(double v, double limit) {
    if (v > limit) return limit;
    if (v < -limit) return -limit;
    return v == v ? v : 0.0;
}

static const Design *design_of(const ModelState *m) { return &DESIGNS[m->method][m->kind]; }

/* control_law LAW_DIRECT is direct feedback; the others are the designed compensators, DESIGNS[.][kind]
 * in the order of their choices */
static int is_direct(const State *st) { return st->v[VR_control_law] == LAW_DIRECT; }
static int design_kind(double choice) { int c = (int)choice; return c < LAW_DIRECT ? c - 1 : c - 2; }

static double command(const State *st, double u) { return st->v[VR_enabled] != 0.0 ? u : 0.0; }

/* 0 if direct feedback with gain g is stable with the full plant, else a message */
static int check_direct_gain(double g, char *msg, size_t n) {
    char a[32], b[32], c[32];
    if (g > DIRECT_GAIN_MIN && g < DIRECT_GAIN_MAX) return 0;
    snprintf(msg, n, "direct_gain = %s is refused for control_law = direct: its loop with the full plant is "
             "unstable; the stable gains are (%s, %s) V/V", sb_num(g, a), sb_num(DIRECT_GAIN_MIN, b), sb_num(DIRECT_GAIN_MAX, c));
    return 1;
}

int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    if (vr == VR_direct_gain && in->st.mode == SB_RUNNING && in->st.v[VR_control_law] == LAW_DIRECT)
        return check_direct_gain(value, msg, n);
    return 0;
}

static void law_set_state(const Instance *in, ModelState *m, const double *x) {
    const Design *d = design_of(m);
    double v = 0.0;
    int i;
    for (i = 0; i < d->r; i++) {
        m->z[m->cur][i] = x[i];
        v -= d->K[i] * x[i];
    }
    m->u = saturate(v, in->st.v[VR_voltage_limit]);
}

void model_reset(Instance *in) {
    memset(&in->st.m, 0, sizeof in->st.m);
    in->st.v[VR_actuator_voltage] = 0.0;
}

void model_parameters_changed(Instance *in, unsigned int vr) {
    State *st = &in->st;
    ModelState *m = &st->m;
    (void)vr;
    if (m->law != 0) { /* tunable parameters act at once: a lower limit clips the held commands too */
        double lim = st->v[VR_voltage_limit];
        m->u = saturate(m->u, lim);
        m->last_u = saturate(m->last_u, lim);
        if (st->mode == SB_RUNNING) st->v[VR_actuator_voltage] = command(st, m->on_grid ? m->u : m->last_u);
    }
    if (st->mode == SB_INITIALIZATION) st->v[VR_actuator_voltage] = 0.0;
}

int model_initialize(Instance *in, char *msg, size_t n) {
    State *st = &in->st;
    ModelState *m = &st->m;
    double T = st->v[VR_sample_period], e = st->time / T;
    double x0[RMAX];
    const char *const *methods = REDUCTION_METHOD_NAMES, *const *kinds = CONTROL_LAW_NAMES;
    int method = st->v[VR_reduction_method] == 2.0 ? 1 : 0, kind = design_kind(st->v[VR_control_law]);
    const char *law_name = kinds[(int)st->v[VR_control_law] - 1];
    if (is_direct(st) && check_direct_gain(st->v[VR_direct_gain], msg, n)) return 1;
    if (!is_direct(st) && !DESIGNS[method][kind].stable) {
        snprintf(msg, n, "control_law = %s with reduction_method = %s is refused: its closed loop with the full "
                 "plant is unstable (largest pole modulus %.6f >= 1, spillover into modes the design does not "
                 "model); choose another law or reduction_method", law_name, methods[method],
                 DESIGNS[method][kind].max_pole);
        return 1;
    }
    if (!is_direct(st) && DROPPED_LOW_MODES[method][0] != '\0')
        sb_log(in, SB_WARNING, "logStatusWarning", "control_law = %s with reduction_method = %s: the design "
                    "model drops mode(s) %s below the highest it keeps, so the law cannot damp them (it is stable, "
                    "but may not beat open loop); reduction_method = modal keeps the lowest modes", law_name,
                    methods[method], DROPPED_LOW_MODES[method]);
    memset(m, 0, sizeof *m);
    m->law = is_direct(st) ? 2 : 1;
    m->method = method;
    m->kind = is_direct(st) ? 0 : kind;
    memset(x0, 0, sizeof x0);
    if (m->law == 1) law_set_state(in, m, x0);
    m->last_u = m->u;
    st->v[VR_actuator_voltage] = command(st, m->last_u);
    m->on_grid = fabs(e - round(e)) <= sample_tol(e);
    m->next_sample = ceil(e - sample_tol(e)); /* the first instant at or after t */
    return 0;
}

/* one sample of the observer with measurement y: returns the command applied over it (1 if the
 * state would become non-finite: nothing is changed) */
static int observer_sample(Instance *in, double y, double *applied) {
    ModelState *m = &in->st.m;
    const Design *d = design_of(m);
    const int r = d->r, cols = d->r + 2;
    const double *z = m->z[m->cur];
    double *w = m->z[1 - m->cur];
    double v, lim = in->st.v[VR_voltage_limit];
    int i, j;
    m->z[m->cur][r] = m->u;
    m->z[m->cur][r + 1] = y;
    for (i = 0; i <= r; i++) { /* rows 0..r-1: x+, row r: v+ = -K x+ */
        double acc = 0.0;
        for (j = 0; j < cols; j++) acc += d->W[i * cols + j] * z[j];
        w[i] = acc;
    }
    v = w[r];
    if (v - v != 0.0) return 1;
    *applied = m->u;
    m->cur = 1 - m->cur;
    m->u = v > lim ? lim : (v < -lim ? -lim : v);
    return 0;
}

static void matvec(int r, const double *A, const double *x, double *out) {
    int i, j;
    for (i = 0; i < r; i++) {
        double acc = 0.0;
        for (j = 0; j < r; j++) acc += A[i * r + j] * x[j];
        out[i] = acc;
    }
}

static void matmul(int r, const double *A, const double *B, double *out) {
    int i, j, k;
    for (i = 0; i < r; i++)
        for (j = 0; j < r; j++) {
            double acc = 0.0;
            for (k = 0; k < r; k++) acc += A[i * r + k] * B[k * r + j];
            out[i * r + j] = acc;
        }
}

/* x <- A^p x (p >= 0), by squaring (in->w's buffers) */
static void power_apply(Instance *in, int r, const double *A, long long p, double *x) {
    ModelWork *w = &in->w;
    double *P = w->P, *Q = w->Q, *t;
    memcpy(P, A, sizeof(double) * (size_t)(r * r));
    while (p > 0) {
        if (p & 1) {
            matvec(r, P, x, w->y);
            memcpy(x, w->y, sizeof(double) * (size_t)r);
        }
        p >>= 1;
        if (p > 0) {
            matmul(r, P, P, Q);
            t = P;
            P = Q;
            Q = t;
        }
    }
}

/* m samples with y held, m > SEQUENTIAL_MAX: one sample at a time until a regime provably holds for
 * good (tried every 64 samples), then a closed-form jump x = A^j (x - x*) + x* */
static int observer_run_long(Instance *in, double y, long long m_samples, double *applied, char *msg, size_t n) {
    ModelState *m = &in->st.m;
    const Design *d = design_of(m);
    const int r = d->r;
    double lim = in->st.v[VR_voltage_limit], u_last = m->u;
    double xs[3][RMAX], vstar[3];
    long long done = 0;
    int p, i;
    static const int sign[3] = {0, 1, -1};
    for (p = 0; p < 3; p++) { /* fixed points: unsaturated, saturated at +lim, at -lim */
        double v = 0.0;
        for (i = 0; i < r; i++) {
            xs[p][i] = p == 0 ? d->XL_u[i] * y : d->XL_s[i] * y + sign[p] * d->XG_s[i] * lim;
            v -= d->K[i] * xs[p][i];
        }
        vstar[p] = v;
    }
    while (done < m_samples) {
        if (done % 64 == 0) {
            const double *x = m->z[m->cur];
            for (p = 0; p < 3; p++) {
                double sup = p == 0 ? d->sup_u : d->sup_s, dist = 0.0, spread;
                int certain;
                if (sup < 0.0) continue; /* this regime cannot be certified */
                for (i = 0; i < r; i++) dist += (x[i] - xs[p][i]) * (x[i] - xs[p][i]);
                spread = d->kn * sup * sqrt(dist);
                certain = p == 0 ? fabs(vstar[p]) + spread < lim * (1 - 1e-9)
                                 : sign[p] * vstar[p] - spread > lim * (1 + 1e-9);
                if (certain) {
                    const double *A = p == 0 ? d->A_u : d->F;
                    long long rest = m_samples - done;
                    double *xp = in->w.x, xe[RMAX], v = 0.0;
                    for (i = 0; i < r; i++) xp[i] = x[i] - xs[p][i];
                    power_apply(in, r, A, rest - 1, xp); /* the last sample's state - x* */
                    matvec(r, A, xp, xe);
                    for (i = 0; i < r; i++) {
                        xe[i] += xs[p][i];
                        xp[i] += xs[p][i];
                        if (!isfinite(xe[i]) || !isfinite(xp[i])) {
                            snprintf(msg, n, "the observer state would become non-finite");
                            return 1;
                        }
                        v -= d->K[i] * xp[i];
                    }
                    u_last = rest > 1 ? saturate(v, lim) : m->u;
                    law_set_state(in, m, xe);
                    *applied = u_last;
                    return 0;
                }
            }
            if (done >= TRANSIENT_MAX) {
                snprintf(msg, n, "no regime of the saturated loop is certain after %lld samples of the step (split "
                         "the step)", done);
                return 1;
            }
        }
        if (observer_sample(in, y, &u_last)) {
            snprintf(msg, n, "the observer state would become non-finite");
            return 1;
        }
        done++;
    }
    *applied = u_last;
    return 0;
}

/* m samples with y held; all or nothing */
static int law_run(Instance *in, double y, long long m_samples, double *applied, char *msg, size_t n) {
    ModelState *m = &in->st.m, saved;
    long long k;
    if (m->law == 2) { /* direct feedback: every command after the first is sat(-g y) */
        double lim = in->st.v[VR_voltage_limit], next = saturate(-in->st.v[VR_direct_gain] * y, lim);
        *applied = m_samples == 1 ? m->u : next;
        m->u = next;
        return 0;
    }
    saved = *m;
    if (m_samples > SEQUENTIAL_MAX) {
        if (observer_run_long(in, y, m_samples, applied, msg, n)) {
            *m = saved;
            return 1;
        }
        return 0;
    }
    *applied = m->u;
    for (k = 0; k < m_samples; k++) {
        if (observer_sample(in, y, applied)) {
            *m = saved;
            char a[32];
            snprintf(msg, n, "the observer state would become non-finite (from sensor_voltage = %s V)", sb_num(y, a));
            return 1;
        }
    }
    return 0;
}

SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n) {
    State *st = &in->st;
    ModelState *m = &st->m;
    double T = st->v[VR_sample_period], e0 = t / T, e1 = (t + h) / T, applied, u;
    double tol0 = sample_tol(e0), tol1 = sample_tol(e1);
    /* samples first..stop-1 lie in [t, t + h), compared with the time check's relative tolerance */
    long long first = (long long)ceil(e0 - tol0), stop = (long long)ceil(e1 - tol1);
    long long after = first + (fabs(e0 - round(e0)) <= tol0); /* the first sample instant after t */
    int at_sample = fabs(e1 - round(e1)) <= tol1;
    char a[32], b[32], c[32], d[32];
    if (stop > after && !at_sample) {
        snprintf(msg, n, "communicationStepSize = %s s is invalid: from t = %s s it passes the sample instant %s s "
                 "and ends off the grid of sample_period = %s s; a step must end before the next sample instant "
                 "or on one", sb_num(h, a), sb_num(t, b), sb_num((double)after * T, c), sb_num(T, d));
        return SB_DISCARD;
    }
    if (stop > first) {
        if (law_run(in, st->v[VR_sensor_voltage], stop - first, &applied, msg, n)) return SB_DISCARD;
        m->last_u = applied;
    }
    u = at_sample ? m->u : m->last_u;
    st->v[VR_actuator_voltage] = command(st, u);
    m->on_grid = at_sample;
    return SB_OK;
}

int model_check_state(const Instance *in, const State *s, char *msg, size_t n) {
    const ModelState *m = &s->m;
    int i;
    (void)in;
    if (m->law < 0 || m->law > 2 || m->method < 0 || m->method > 1 || m->kind < 0 || m->kind >= NLAWS
        || (m->cur != 0 && m->cur != 1) || (m->on_grid != 0 && m->on_grid != 1)) {
        snprintf(msg, n, "the state's control law fields are invalid");
        return 1;
    }
    if (m->law != 0 && (m->law != (s->v[VR_control_law] == LAW_DIRECT ? 2 : 1)
                        || m->method != (s->v[VR_reduction_method] == 2.0 ? 1 : 0)
                        || (m->law == 1 && (m->kind != design_kind(s->v[VR_control_law]) || !DESIGNS[m->method][m->kind].stable)))) {
        snprintf(msg, n, "the state's control law is not the one its parameters choose");
        return 1;
    }
    if (m->law == 2 && check_direct_gain(s->v[VR_direct_gain], msg, n)) return 1;
    if ((s->mode >= SB_RUNNING) != (m->law != 0)) {
        snprintf(msg, n, "the state's control law does not fit its mode (a law exactly when stepping)");
        return 1;
    }
    if (!isfinite(m->u) || !isfinite(m->last_u) || fabs(m->u) > s->v[VR_voltage_limit]
        || fabs(m->last_u) > s->v[VR_voltage_limit] || fabs(s->v[VR_actuator_voltage]) > s->v[VR_voltage_limit]) {
        snprintf(msg, n, "the state's commands are not finite or exceed its voltage_limit");
        return 1;
    }
    if (!isfinite(m->next_sample) || m->next_sample != floor(m->next_sample) || fabs(m->next_sample) > 9e15) {
        snprintf(msg, n, "the state's next sample index is invalid");
        return 1;
    }
    for (i = 0; i < RMAX + 2; i++) {
        if (!isfinite(m->z[m->cur][i])) {
            snprintf(msg, n, "the state's observer state is not finite");
            return 1;
        }
    }
    return 0;
}

void model_state_changed(Instance *in) { (void)in; }

/* --- Model Exchange ---------------------------------------------------------------------------------- */

void model_get_x(const Instance *in, double *x) { (void)in; (void)x; }

int model_set_x(Instance *in, const double *x, char *msg, size_t n) {
    (void)in; (void)x; (void)msg; (void)n;
    return 0;
}

int model_derivatives(const Instance *in, double *dx, char *msg, size_t n) {
    (void)in; (void)dx; (void)msg; (void)n;
    return 0;
}

void model_nominals(double *x) { (void)x; }

void model_time_changed(Instance *in) { (void)in; }

SbStatus model_event(Instance *in, int *next_defined, double *next_time, char *msg, size_t n) {
    State *st = &in->st;
    ModelState *m = &st->m;
    double T = st->v[VR_sample_period], e = st->time / T, applied;
    double tol = sample_tol(e);
    if (m->law != 0 && e >= m->next_sample - tol) { /* a sample instant (or one missed): one sample */
        double pending = m->u;
        if (law_run(in, st->v[VR_sensor_voltage], 1, &applied, msg, n)) return SB_DISCARD;
        m->last_u = pending; /* the command computed at the previous sample is applied from now on */
        m->on_grid = 0;
        st->v[VR_actuator_voltage] = command(st, m->last_u);
        m->next_sample = floor(e + tol) + 1.0;
    }
    *next_defined = 1;
    *next_time = m->next_sample * T;
    return SB_OK;
}

void model_values(Instance *in) { (void)in; }

double model_partial(const Instance *in, unsigned int unknown, unsigned int known) {
    (void)in; (void)unknown; (void)known;
    return 0.0; /* not provided: PROVIDES_JACOBIAN 0 */
}
