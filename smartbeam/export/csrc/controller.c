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
 *
 * Several sensor/actuator pairs (NP > 1, structural): pair k's sensor_voltage[k], actuator_voltage[k] and
 * direct_gain[k] are at VR_sensor_voltage + k - 1, ...; the compensator's z carries a command and a
 * measurement per pair, each command is saturated on its own, and a long held step jumps once one of the
 * 3^NP regimes (a sign per channel: free, +limit, -limit) is certain. Direct feedback is decentralised,
 * u_k[j+1] = sat(-g_k y_k[j]); a gain vector is checked against the full plant as a whole, by the argument
 * principle (direct_loop_stable). One pair's arithmetic is the same as ever.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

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

/* the commands u[NP] (enabled or not) to the outputs */
static void set_commands(State *st, const double *u) {
    int k;
    for (k = 0; k < NP; k++) st->v[VR_actuator_voltage + k] = command(st, u[k]);
}

#if NP == 1
/* 0 if direct feedback with gain g is stable with the full plant, else a message */
static int check_direct_gain(double g, char *msg, size_t n) {
    char a[32], b[32], c[32];
    if (g > DIRECT_GAIN_MIN && g < DIRECT_GAIN_MAX) return 0;
    snprintf(msg, n, "direct_gain = %s is refused for control_law = direct: its loop with the full plant is "
             "unstable; the stable gains are (%s, %s) V/V", sb_num(g, a), sb_num(DIRECT_GAIN_MIN, b), sb_num(DIRECT_GAIN_MAX, c));
    return 1;
}

static int check_direct_gains(const Instance *in, const double *g, char *msg, size_t n) {
    (void)in;
    return check_direct_gain(g[0], msg, n);
}
#else
/* --- several pairs: is the direct loop with the gains g stable with the full plant? ----------------------- */

typedef struct { double re, im; } Cplx;
static Cplx c_mul(Cplx a, Cplx b) { Cplx r = {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re}; return r; }
static Cplx c_sub(Cplx a, Cplx b) { Cplx r = {a.re - b.re, a.im - b.im}; return r; }
static Cplx c_div(Cplx a, Cplx b) {
    double s = fabs(b.re) >= fabs(b.im) ? b.im / b.re : b.re / b.im, d;
    Cplx r;
    if (fabs(b.re) >= fabs(b.im)) {
        d = b.re + b.im * s;
        r.re = (a.re + a.im * s) / d;
        r.im = (a.im - a.re * s) / d;
    } else {
        d = b.im + b.re * s;
        r.re = (a.re * s + a.im) / d;
        r.im = (a.im * s - a.re) / d;
    }
    return r;
}

/* det(I + G z^-1 Cs (zI - Phi)^-1 Gam) at z = e^{j theta}: the loop's return difference, mode by mode */
static Cplx return_difference(const double *g, double theta) {
    Cplx z = {cos(theta), sin(theta)}, zi = {cos(theta), -sin(theta)}, M[NP][NP], det = {1.0, 0.0};
    int i, j, k, piv;
    for (k = 0; k < NP; k++)
        for (j = 0; j < NP; j++) M[k][j].re = M[k][j].im = 0.0;
    for (i = 0; i < NM; i++) {
        Cplx a = {z.re - PHI11[i], z.im}, b = {z.re - PHI22[i], z.im}, q = c_mul(a, b), inv;
        Cplx one = {1.0, 0.0};
        q.re -= PHI12[i] * PHI21[i];
        inv = c_div(one, q); /* the velocity row of (zI - Phi_i)^-1 is [PHI21, z - PHI11] / det */
        for (j = 0; j < NP; j++) {
            Cplx v = {PHI21[i] * GAM_D[j * NM + i] + a.re * GAM_V[j * NM + i], a.im * GAM_V[j * NM + i]};
            v = c_mul(v, inv);
            for (k = 0; k < NP; k++) {
                M[k][j].re += CS[k * NM + i] * v.re;
                M[k][j].im += CS[k * NM + i] * v.im;
            }
        }
    }
    for (k = 0; k < NP; k++)
        for (j = 0; j < NP; j++) {
            M[k][j] = c_mul(M[k][j], zi);
            M[k][j].re *= g[k];
            M[k][j].im *= g[k];
            if (j == k) M[k][j].re += 1.0;
        }
    for (k = 0; k < NP; k++) { /* Gaussian elimination with partial pivoting */
        double best = -1.0;
        piv = k;
        for (i = k; i < NP; i++) {
            double mag = hypot(M[i][k].re, M[i][k].im);
            if (mag > best) { best = mag; piv = i; }
        }
        if (best == 0.0) { Cplx zero = {0.0, 0.0}; return zero; }
        if (piv != k) {
            for (j = 0; j < NP; j++) { Cplx t = M[k][j]; M[k][j] = M[piv][j]; M[piv][j] = t; }
            det.re = -det.re;
            det.im = -det.im;
        }
        det = c_mul(det, M[k][k]);
        for (i = k + 1; i < NP; i++) {
            Cplx f = c_div(M[i][k], M[k][k]);
            for (j = k; j < NP; j++) M[i][j] = c_sub(M[i][j], c_mul(f, M[k][j]));
        }
    }
    return det;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* the change of arg F over [ta, tb] (F = return_difference), bisected until each piece turns by < pi/8;
 * *touch: F came within 1e-12 of 0 (a pole on the circle) */
static double arg_change(const double *g, double ta, Cplx fa, double tb, Cplx fb, int depth, int *touch) {
    Cplx q = c_div(fb, fa);
    double d = atan2(q.im, q.re);
    if (hypot(fb.re, fb.im) < 1e-12) *touch = 1;
    if (fabs(d) < M_PI / 8 || depth >= 40) return d;
    {
        double tm = 0.5 * (ta + tb);
        Cplx fm = return_difference(g, tm);
        return arg_change(g, ta, fa, tm, fm, depth + 1, touch) + arg_change(g, tm, fm, tb, fb, depth + 1, touch);
    }
}

/* 1 if every closed-loop pole of u[j+1] = -G y[j] with the full plant lies inside the unit circle. The open
 * loop's poles (the plant's and the p held commands' at 0) all lie inside, so by the argument principle the
 * loop is stable exactly when the return difference F(e^{j theta}) does not vanish and does not wind around
 * 0 (over [0, pi] and, by symmetry, its mirror). The frequencies are seeded at every mode's damped
 * resonance theta_d +- k sigma T (over four decades of k, where a light mode's phase turns) and on a uniform
 * grid, and refined wherever the phase turns by pi/8 or more. */
static int direct_loop_stable(const Instance *in, const double *g) {
    double *t = ((Instance *)in)->w.theta, total = 0.0; /* (scratch: not the instance's state) */
    int n = 0, i, touch = 0;
    static const double ks[] = {0.0, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0};
    for (i = 0; i <= DIRECT_GRID; i++) t[n++] = M_PI * i / DIRECT_GRID;
    for (i = 0; i < NM; i++) {
        double tr = PHI11[i] + PHI22[i], dt = PHI11[i] * PHI22[i] - PHI12[i] * PHI21[i], disc = tr * tr - 4 * dt;
        double rad, th, sig;
        unsigned int k;
        if (disc >= 0.0 || dt <= 0.0) continue; /* a real pair: no sharp resonance */
        rad = sqrt(dt);
        th = atan2(sqrt(-disc) / 2, tr / 2);
        sig = -log(rad);
        for (k = 0; k < sizeof ks / sizeof ks[0]; k++) {
            double a = th - ks[k] * sig, b = th + ks[k] * sig;
            if (a > 0.0 && a < M_PI) t[n++] = a;
            if (k > 0 && b > 0.0 && b < M_PI) t[n++] = b;
        }
    }
    qsort(t, (size_t)n, sizeof(double), cmp_double);
    {
        Cplx fa = return_difference(g, t[0]);
        if (hypot(fa.re, fa.im) < 1e-12) return 0;
        for (i = 1; i < n; i++) {
            Cplx fb;
            if (t[i] == t[i - 1]) continue;
            fb = return_difference(g, t[i]);
            total += arg_change(g, t[i - 1], fa, t[i], fb, 0, &touch);
            fa = fb;
        }
    }
    return !touch && fabs(total) < M_PI / 2; /* a winding is a multiple of pi over the half circle */
}

static int check_direct_gains(const Instance *in, const double *g, char *msg, size_t n) {
    char a[32];
    int k;
    size_t used;
    if (direct_loop_stable(in, g)) return 0;
    msg[0] = '\0';
    for (k = 0; k < NP; k++) {
        used = strlen(msg);
        snprintf(msg + used, n - used, "%sdirect_gain[%d] = %s", k ? ", " : "", k + 1, sb_num(g[k], a));
    }
    used = strlen(msg);
    snprintf(msg + used, n - used, " refused for control_law = direct: their loop with the full plant is unstable "
             "(a closed-loop pole on or outside the unit circle); the pairs act together, so the gains are checked "
             "together");
    return 1;
}
#endif

static void gains_of(const State *st, double *g) {
    int k;
    for (k = 0; k < NP; k++) g[k] = st->v[VR_direct_gain + k];
}

int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    if (vr >= VR_direct_gain && vr < VR_direct_gain + NP && in->st.mode == SB_RUNNING
        && in->st.v[VR_control_law] == LAW_DIRECT) {
        double g[NP];
        size_t i;
        gains_of(&in->st, g);
        /* the gains of one call are checked together: the call's other (valid) gains with this one, the
         * remaining pairs' as they are; so each of the call's gains sees the same vector */
        for (i = 0; in->call_vr != NULL && i < in->call_n; i++) {
            unsigned int c = in->call_vr[i];
            double x = in->call_values[i];
            if (c >= VR_direct_gain && c < VR_direct_gain + NP && isfinite(x) && x >= VARS[c].min && x <= VARS[c].max)
                g[c - VR_direct_gain] = x;
        }
        g[vr - VR_direct_gain] = value;
        return check_direct_gains(in, g, msg, n);
    }
    return 0;
}

static void law_set_state(const Instance *in, ModelState *m, const double *x) {
    const Design *d = design_of(m);
    int i, k;
    for (i = 0; i < d->r; i++) m->z[m->cur][i] = x[i];
    for (k = 0; k < NP; k++) {
        double v = 0.0;
        for (i = 0; i < d->r; i++) v -= d->K[k * d->r + i] * x[i];
        m->u[k] = saturate(v, in->st.v[VR_voltage_limit]);
    }
}

void model_reset(Instance *in) {
    int k;
    memset(&in->st.m, 0, sizeof in->st.m);
    for (k = 0; k < NP; k++) in->st.v[VR_actuator_voltage + k] = 0.0;
}

void model_parameters_changed(Instance *in, unsigned int vr) {
    State *st = &in->st;
    ModelState *m = &st->m;
    int k;
    (void)vr;
    if (m->law != 0) { /* tunable parameters act at once: a lower limit clips the held commands too */
        double lim = st->v[VR_voltage_limit];
        for (k = 0; k < NP; k++) {
            m->u[k] = saturate(m->u[k], lim);
            m->last_u[k] = saturate(m->last_u[k], lim);
        }
        if (st->mode == SB_RUNNING) set_commands(st, m->on_grid ? m->u : m->last_u);
    }
    if (st->mode == SB_INITIALIZATION)
        for (k = 0; k < NP; k++) st->v[VR_actuator_voltage + k] = 0.0;
}

int model_initialize(Instance *in, char *msg, size_t n) {
    State *st = &in->st;
    ModelState *m = &st->m;
    double T = st->v[VR_sample_period], e = st->time / T;
    double x0[RMAX];
    const char *const *methods = REDUCTION_METHOD_NAMES, *const *kinds = CONTROL_LAW_NAMES;
    int method = st->v[VR_reduction_method] == 2.0 ? 1 : 0, kind = design_kind(st->v[VR_control_law]);
    const char *law_name = kinds[(int)st->v[VR_control_law] - 1];
    double g[NP];
    gains_of(st, g);
    if (is_direct(st) && check_direct_gains(in, g, msg, n)) return 1;
    if (!is_direct(st) && DESIGNS[method][kind].max_pole < 0.0) {
        snprintf(msg, n, "control_law = %s with reduction_method = %s is refused: it could not be designed for this "
                 "beam at build time (the reason is in the FMU's resources/build.json); choose another law or "
                 "reduction_method", law_name, methods[method]);
        return 1;
    }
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
    memcpy(m->last_u, m->u, sizeof m->u);
    set_commands(st, m->last_u);
    m->on_grid = fabs(e - round(e)) <= sample_tol(e);
    m->next_sample = ceil(e - sample_tol(e)); /* the first instant at or after t */
    return 0;
}

/* one sample of the observer with measurements y[NP]: the commands applied over it into applied[NP] (1 if
 * the state would become non-finite: nothing is changed) */
static int observer_sample(Instance *in, const double *y, double *applied) {
    ModelState *m = &in->st.m;
    const Design *d = design_of(m);
    const int r = d->r, cols = d->r + 2 * NP;
    const double *z = m->z[m->cur];
    double *w = m->z[1 - m->cur];
    double lim = in->st.v[VR_voltage_limit];
    int i, j, k;
    for (k = 0; k < NP; k++) {
        m->z[m->cur][r + k] = m->u[k];
        m->z[m->cur][r + NP + k] = y[k];
    }
    for (i = 0; i < r + NP; i++) { /* rows 0..r-1: x+, rows r..r+NP-1: v+ = -K x+ */
        double acc = 0.0;
        for (j = 0; j < cols; j++) acc += d->W[i * cols + j] * z[j];
        w[i] = acc;
    }
    for (k = 0; k < NP; k++)
        if (w[r + k] - w[r + k] != 0.0) return 1;
    for (k = 0; k < NP; k++) applied[k] = m->u[k];
    m->cur = 1 - m->cur;
    for (k = 0; k < NP; k++) {
        double v = w[r + k];
        m->u[k] = v > lim ? lim : (v < -lim ? -lim : v);
    }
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

#if NP == 1
/* m samples with y held, m > SEQUENTIAL_MAX: one sample at a time until a regime provably holds for
 * good (tried every 64 samples), then a closed-form jump x = A^j (x - x*) + x* */
static int observer_run_long(Instance *in, const double *yv, long long m_samples, double *applied, char *msg,
                             size_t n) {
    ModelState *m = &in->st.m;
    const Design *d = design_of(m);
    const int r = d->r;
    double lim = in->st.v[VR_voltage_limit], u_last = m->u[0], y = yv[0];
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
                    u_last = rest > 1 ? saturate(v, lim) : m->u[0];
                    law_set_state(in, m, xe);
                    applied[0] = u_last;
                    return 0;
                }
            }
            if (done >= TRANSIENT_MAX) {
                snprintf(msg, n, "no regime of the saturated loop is certain after %lld samples of the step (split "
                         "the step)", done);
                return 1;
            }
        }
        if (observer_sample(in, yv, &u_last)) {
            snprintf(msg, n, "the observer state would become non-finite");
            return 1;
        }
        done++;
    }
    applied[0] = u_last;
    return 0;
}

#else
/* m samples with y[NP] held, m > SEQUENTIAL_MAX, for several pairs: as for one, with a regime a sign per channel
 * (0: free, +1, -1: saturated there; 3^NP of them, in the order of smartbeam.runtime.laws' itertools.product),
 * the affine map of its mask of free channels, and the certificate channel by channel */
static int observer_run_long(Instance *in, const double *y, long long m_samples, double *applied, char *msg,
                             size_t n) {
    ModelState *m = &in->st.m;
    const Design *d = design_of(m);
    const int r = d->r;
    double lim = in->st.v[VR_voltage_limit], u_last[NP];
    long long done = 0;
    int i, k, pat, npat = 1;
    for (k = 0; k < NP; k++) npat *= 3;
    memcpy(u_last, m->u, sizeof u_last);
    while (done < m_samples) {
        if (done % 64 == 0) {
            const double *x = m->z[m->cur];
            for (pat = 0; pat < npat; pat++) {
                int sg[NP], mask = 0, rest_p = pat, certain = 1;
                double xs[RMAX], dist = 0.0, sup;
                const double *A, *XL, *XG;
                for (k = NP - 1; k >= 0; k--) { /* the last channel's sign varies fastest: 0, +1, -1 */
                    int digit = rest_p % 3;
                    rest_p /= 3;
                    sg[k] = digit == 0 ? 0 : (digit == 1 ? 1 : -1);
                    if (digit == 0) mask |= 1 << k;
                }
                sup = d->sup_m[mask];
                if (sup < 0.0) continue; /* this regime cannot be certified */
                A = d->A_m + (size_t)mask * r * r;
                XL = d->XL_m + (size_t)mask * r * NP;
                XG = d->XG_m + (size_t)mask * r * NP;
                for (i = 0; i < r; i++) {
                    double acc = 0.0;
                    for (k = 0; k < NP; k++) acc += XG[i * NP + k] * (sg[k] * lim) + XL[i * NP + k] * y[k];
                    xs[i] = acc;
                    dist += (x[i] - xs[i]) * (x[i] - xs[i]);
                }
                for (k = 0; k < NP && certain; k++) {
                    double v = 0.0, spread = d->kn_m[k] * sup * sqrt(dist);
                    for (i = 0; i < r; i++) v -= d->K[k * r + i] * xs[i];
                    certain = sg[k] == 0 ? fabs(v) + spread < lim * (1 - 1e-9) : sg[k] * v - spread > lim * (1 + 1e-9);
                }
                if (certain) {
                    long long rest = m_samples - done;
                    double *xp = in->w.x, xe[RMAX];
                    for (i = 0; i < r; i++) xp[i] = x[i] - xs[i];
                    power_apply(in, r, A, rest - 1, xp); /* the last sample's state - x* */
                    matvec(r, A, xp, xe);
                    for (i = 0; i < r; i++) {
                        xe[i] += xs[i];
                        xp[i] += xs[i];
                        if (!isfinite(xe[i]) || !isfinite(xp[i])) {
                            snprintf(msg, n, "the observer state would become non-finite");
                            return 1;
                        }
                    }
                    for (k = 0; k < NP; k++) {
                        double v = 0.0;
                        for (i = 0; i < r; i++) v -= d->K[k * r + i] * xp[i];
                        u_last[k] = rest > 1 ? saturate(v, lim) : m->u[k];
                    }
                    law_set_state(in, m, xe);
                    memcpy(applied, u_last, sizeof u_last);
                    return 0;
                }
            }
            if (done >= TRANSIENT_MAX) {
                snprintf(msg, n, "no regime of the saturated loop is certain after %lld samples of the step (split "
                         "the step)", done);
                return 1;
            }
        }
        if (observer_sample(in, y, u_last)) {
            snprintf(msg, n, "the observer state would become non-finite");
            return 1;
        }
        done++;
    }
    memcpy(applied, u_last, sizeof u_last);
    return 0;
}

#endif

/* m samples with y[NP] held; all or nothing */
static int law_run(Instance *in, const double *y, long long m_samples, double *applied, char *msg, size_t n) {
    ModelState *m = &in->st.m, saved;
    long long k;
    int c;
    if (m->law == 2) { /* direct feedback: every command after the first is sat(-g y) */
        double lim = in->st.v[VR_voltage_limit];
        for (c = 0; c < NP; c++) {
            double next = saturate(-in->st.v[VR_direct_gain + c] * y[c], lim);
            applied[c] = m_samples == 1 ? m->u[c] : next;
            m->u[c] = next;
        }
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
    memcpy(applied, m->u, sizeof m->u);
    for (k = 0; k < m_samples; k++) {
        if (observer_sample(in, y, applied)) {
            *m = saved;
            char a[32];
            if (NP == 1) snprintf(msg, n, "the observer state would become non-finite (from sensor_voltage = %s V)",
                                  sb_num(y[0], a));
            else snprintf(msg, n, "the observer state would become non-finite (from the sensor voltages held)");
            return 1;
        }
    }
    return 0;
}

static void measurements(const State *st, double *y) {
    int k;
    for (k = 0; k < NP; k++) y[k] = st->v[VR_sensor_voltage + k];
}

SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n) {
    State *st = &in->st;
    ModelState *m = &st->m;
    double T = st->v[VR_sample_period], e0 = t / T, e1 = (t + h) / T, applied[NP], y[NP];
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
        measurements(st, y);
        if (law_run(in, y, stop - first, applied, msg, n)) return SB_DISCARD;
        memcpy(m->last_u, applied, sizeof applied);
    }
    set_commands(st, at_sample ? m->u : m->last_u);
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
    if (m->law == 2) {
        double g[NP];
        gains_of(s, g);
        if (check_direct_gains(in, g, msg, n)) return 1;
    }
    if ((s->mode >= SB_RUNNING) != (m->law != 0)) {
        snprintf(msg, n, "the state's control law does not fit its mode (a law exactly when stepping)");
        return 1;
    }
    for (i = 0; i < NP; i++) {
        double lim = s->v[VR_voltage_limit];
        if (!isfinite(m->u[i]) || !isfinite(m->last_u[i]) || fabs(m->u[i]) > lim || fabs(m->last_u[i]) > lim
            || fabs(s->v[VR_actuator_voltage + i]) > lim) {
            snprintf(msg, n, "the state's commands are not finite or exceed its voltage_limit");
            return 1;
        }
    }
    if (!isfinite(m->next_sample) || m->next_sample != floor(m->next_sample) || fabs(m->next_sample) > 9e15) {
        snprintf(msg, n, "the state's next sample index is invalid");
        return 1;
    }
    for (i = 0; i < RMAX + 2 * NP; i++) {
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
    double T = st->v[VR_sample_period], e = st->time / T, applied[NP], y[NP];
    double tol = sample_tol(e);
    if (m->law != 0 && e >= m->next_sample - tol) { /* a sample instant (or one missed): one sample */
        double pending[NP];
        memcpy(pending, m->u, sizeof pending);
        measurements(st, y);
        if (law_run(in, y, 1, applied, msg, n)) return SB_DISCARD;
        memcpy(m->last_u, pending, sizeof pending); /* the command computed at the previous sample applies now */
        m->on_grid = 0;
        set_commands(st, m->last_u);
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
