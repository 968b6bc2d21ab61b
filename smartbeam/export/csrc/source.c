/* smartbeam standalone TipForce and BaseExcitation FMUs: signal sources (a tip force, a base acceleration).
 *
 * Inside the window t0 <= t < t0 + d (else 0), tau = t - t0, by the parameter signal:
 *     burst  A sin(2 pi f tau)  (A for f = 0)
 *     sweep  A sin(2 pi (f tau + (f_end - f) tau^2 / (2 d)))
 *     noise  A sqrt(2/N) sum_k sin(2 pi f k/N tau + phi_k), N = NOISE_LINES, phi_k from splitmix64(seed)
 * with the arithmetic of smartbeam.runtime.source, so that both kinds give the same bits. VR_OUTPUT
 * (model_data.h) is the output: tip_force or base_acceleration.
 * Co-Simulation: the value at the communication points, meant to be held over each step. Over steps
 * of one size h from a point ts the points are ts + n h (a product, not the master's running sum
 * t += h, whose last-bit drift a saturating loop turns into visible differences); a new step size
 * starts a new grid at the current point. As smartbeam.runtime.source.SourceSlave.
 * Model Exchange: the value at the current time; the window's edges t0 and t0 + d are time events.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#define PI 3.141592653589793 /* Python's math.pi */

/* the noise's phases for the seed (smartbeam.runtime.source.noise_phases) */
static void make_phases(ModelWork *w, double seed) {
    unsigned long long state = (unsigned long long)seed;
    int k;
    for (k = 0; k < NOISE_LINES; k++) {
        unsigned long long z;
        state += 0x9E3779B97F4A7C15ULL;
        z = state;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        z ^= z >> 31;
        w->phase[k] = 2.0 * PI * ((double)(z >> 11) * (1.0 / 9007199254740992.0));
    }
    w->seed = seed;
}

/* the signal inside the window (whatever t) */
static double inside(const State *st, const ModelWork *w, double t) {
    double a = st->v[VR_amplitude], f = st->v[VR_frequency], t0 = st->v[VR_start_time], tau = t - t0;
    int kind = (int)st->v[VR_signal];
    if (kind == 2) { /* sweep */
        double d = st->v[VR_duration], rate = d > 0.0 ? (st->v[VR_frequency_end] - f) / (2.0 * d) : 0.0;
        return a * sin(2.0 * PI * (f * tau + rate * tau * tau));
    }
    if (kind == 3) { /* noise */
        double total = 0.0, scale = a * sqrt(2.0 / NOISE_LINES);
        int k;
        for (k = 0; k < NOISE_LINES; k++) total += sin(2.0 * PI * f * (k + 1) / NOISE_LINES * tau + w->phase[k]);
        return scale * total;
    }
    if (f == 0.0) return a;
    return a * sin(2.0 * PI * f * tau);
}

static int phase_at(const State *st, double t) {
    double t0 = st->v[VR_start_time], d = st->v[VR_duration];
    return t < t0 ? 0 : t < t0 + d ? 1 : 2;
}

/* the signal at t (its phases made for the current seed first) */
static double burst(Instance *in, double t) {
    if (in->w.seed != in->st.v[VR_seed]) make_phases(&in->w, in->st.v[VR_seed]);
    return phase_at(&in->st, t) == 1 ? inside(&in->st, &in->w, t) : 0.0;
}

/* Model Exchange: the signal by the phase the last event set, so that an edge switches at its event (the
 * left limit holds until then) */
static double held_burst(Instance *in, double t) {
    if (in->w.seed != in->st.v[VR_seed]) make_phases(&in->w, in->st.v[VR_seed]);
    return in->st.m.phase == 1 ? inside(&in->st, &in->w, t) : 0.0;
}

void model_reset(Instance *in) {
    memset(&in->st.m, 0, sizeof in->st.m);
    in->w.seed = -1.0;
    in->st.v[VR_OUTPUT] = burst(in, in->st.time);
}

int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    (void)in; (void)vr; (void)value; (void)msg; (void)n;
    return 0; /* the source's parameters have their bounds only */
}

void model_parameters_changed(Instance *in, unsigned int vr) {
    (void)vr;
    if (in->st.mode <= SB_INITIALIZATION) in->st.v[VR_OUTPUT] = burst(in, in->st.time);
}

int model_initialize(Instance *in, char *msg, size_t n) {
    (void)msg; (void)n;
    in->st.m.ts = in->st.time;
    in->st.m.h = 0.0;
    in->st.m.n = 0.0;
    in->st.m.phase = phase_at(&in->st, in->st.time);
    in->st.v[VR_OUTPUT] = burst(in, in->st.time);
    return 0;
}

SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n) {
    ModelState *m = &in->st.m;
    (void)msg; (void)n;
    if (h != m->h) {
        m->ts = t;
        m->h = h;
        m->n = 0.0;
    }
    in->st.v[VR_OUTPUT] = burst(in, m->ts + (m->n + 1.0) * m->h);
    m->n += 1.0;
    return SB_OK;
}

int model_check_state(const Instance *in, const State *s, char *msg, size_t n) {
    const ModelState *m = &s->m;
    (void)in;
    if (!isfinite(m->ts) || fabs(m->ts) > STEP_MAX || !isfinite(m->h) || m->h < 0.0 || m->h > STEP_MAX
        || !isfinite(m->n) || m->n < 0.0 || m->n != floor(m->n) || m->n > 9e15 || (m->h == 0.0 && m->n != 0.0)
        || m->phase < 0 || m->phase > 2) {
        snprintf(msg, n, "the state's time grid is invalid");
        return 1;
    }
    return 0;
}

void model_state_changed(Instance *in) { in->w.seed = -1.0; /* the phases are remade for the state's seed */ }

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

void model_time_changed(Instance *in) {
    if (in->st.interface == SB_MODEL_EXCHANGE && in->st.mode == SB_RUNNING)
        in->st.v[VR_OUTPUT] = held_burst(in, in->st.time);
    else if (in->st.mode <= SB_INITIALIZATION)
        in->st.v[VR_OUTPUT] = burst(in, in->st.time);
}

SbStatus model_event(Instance *in, int *next_defined, double *next_time, char *msg, size_t n) {
    double t = in->st.time, t0 = in->st.v[VR_start_time], t1 = t0 + in->st.v[VR_duration];
    (void)msg; (void)n;
    in->st.m.phase = phase_at(&in->st, t); /* an edge at t switches now */
    in->st.v[VR_OUTPUT] = held_burst(in, t); /* the value after the event */
    *next_defined = t < t0 || t < t1;
    *next_time = t < t0 ? t0 : t1;
    return SB_OK;
}

void model_values(Instance *in) { (void)in; }

double model_partial(const Instance *in, unsigned int unknown, unsigned int known) {
    (void)in; (void)unknown; (void)known;
    return 0.0; /* not provided: PROVIDES_JACOBIAN 0 */
}
