/* smartbeam standalone FMUs: the core every FMI layer shares (instance, values, states, serialisation,
 * logging, the step and event checks). See model.h for the contract. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

/* --- logging ----------------------------------------------------------------------------------- */

void sb_log(Instance *in, SbStatus status, const char *category, const char *fmt, ...) {
    char buf[1024], out[2048];
    va_list ap;
    size_t i, k = 0;
    if (in == NULL || in->logger == NULL) return;
    if (status == SB_OK && !in->logging_on) return; /* errors and warnings are always reported */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* FMI 2.0's logger takes a printf format: '%' is escaped so that a host that formats shows the text as
     * written (one that does not would show "%%" for a "%"; our messages have none); FMI 3.0's does not */
    for (i = 0; buf[i] != '\0' && k + 2 < sizeof out; i++) {
        if (buf[i] == '%' && in->escape_percent) out[k++] = '%';
        out[k++] = buf[i];
    }
    out[k] = '\0';
    in->logger(in->env, in->name, status, category, out);
}

SbStatus sb_refuse(Instance *in, SbStatus status, const char *msg) {
    sb_log(in, status, status == SB_DISCARD ? "logStatusDiscard" : "logStatusError", "%s", msg);
    return status;
}

static const char *const MODE_NAMES[] = {"instantiated", "initialization mode", "step mode", "terminated"};

static const char *mode_name(const Instance *in) {
    if (in->st.mode == SB_RUNNING && in->st.interface == SB_MODEL_EXCHANGE)
        return in->st.event_mode ? "event mode" : "continuous-time mode";
    return MODE_NAMES[in->st.mode];
}

SbStatus sb_require(Instance *in, int mask, int interface, const char *call) {
    if (in == NULL) return SB_ERROR;
    if (interface >= 0 && in->st.interface != interface) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: this instance was made for %s", call,
               in->st.interface == SB_COSIMULATION ? "Co-Simulation" : "Model Exchange");
        return SB_ERROR;
    }
    if (!(mask & (1 << in->st.mode))) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: not allowed when %s", call, mode_name(in));
        return SB_ERROR;
    }
    return SB_OK;
}

/* --- numbers ------------------------------------------------------------------------------------- */

const char *sb_num(double v, char *out) {
    int p;
    for (p = 1; p <= 17; p++) {
        snprintf(out, 32, "%.*g", p, v);
        if (strtod(out, NULL) == v) break;
    }
    return out;
}

double sb_time_tolerance(double t, double h) {
    double tol = TIME_RTOL * (fabs(t) > 1.0 ? fabs(t) : 1.0);
    return tol > STEP_FRACTION * h ? STEP_FRACTION * h : tol;
}

/* --- values ------------------------------------------------------------------------------------ */

static void state_tag(char *tag) {
    memset(tag, 0, TAG_SIZE);
    memcpy(tag, STATE_MAGIC, strlen(STATE_MAGIC));
    memcpy(tag + 16, BUILD_STAMP, strlen(BUILD_STAMP) < TAG_SIZE - 17 ? strlen(BUILD_STAMP) : TAG_SIZE - 17);
}

/* 0 if a Real parameter's `value` lies within its bounds (VARS: min, max, unit, reason), else a message */
static int check_bounds(const VarInfo *var, double value, char *msg, size_t n) {
    char a[32];
    if (var->type != 'R' || (isfinite(value) && value >= var->min && value <= var->max)) return 0;
    snprintf(msg, n, "parameter %s = %s is invalid: must lie in [%g, %g] %s (%s)", var->name, sb_num(value, a),
             var->min, var->max, var->unit, var->bound_reason);
    return 1;
}

/* 0 if `value` may be given to variable `vr` now, else a message (nothing is changed) */
static int check_value(const Instance *in, unsigned int vr, double value, char *msg, size_t n) {
    const VarInfo *var = &VARS[vr];
    char a[32], b[32], c[32];
    if (var->causality == 'o' || var->causality == 'l' || var->causality == 'c') {
        snprintf(msg, n, "%s %s cannot be set", var->causality == 'o' ? "output" : var->causality == 'c'
                 ? "calculated parameter" : "variable", var->name);
        return 1;
    }
    if (var->type == 'I' && !(value >= var->min && value <= var->max)) {
        snprintf(msg, n, "parameter %s = %s is invalid: must be an integer in [%s, %s]%s%s%s", var->name,
                 sb_num(value, a), sb_num(var->min, b), sb_num(var->max, c), var->items[0] ? " (" : "", var->items,
                 var->items[0] ? ")" : "");
        return 1;
    }
    if (var->causality == 'i') {
        if (!isfinite(value)) {
            snprintf(msg, n, "input %s = %s is invalid: must be a finite number", var->name, sb_num(value, a));
            return 1;
        }
        return 0;
    }
    if (value == in->st.v[vr]) return 0; /* a parameter set to its own value: nothing to refuse */
    if (var->variability == 'f' && in->st.mode >= SB_RUNNING) {
        snprintf(msg, n, "parameter %s = %s refused: %s is a fixed parameter and can only be set before "
                 "leaving initialization mode (it stays %s)", var->name, sb_num(value, a), var->name,
                 sb_num(in->st.v[vr], b));
        return 1;
    }
    if (var->structural) {
        snprintf(msg, n, "parameter %s = %s refused: this standalone FMU was generated for %s = %s and "
                 "exports the model for that value only (generate another with `smartbeam build --standalone "
                 "--config FILE`, or use the Python FMU, which takes any value)", var->name, sb_num(value, a),
                 var->name, sb_num(var->start, b));
        return 1;
    }
    return check_bounds(var, value, msg, n) || model_check_parameter(in, vr, value, msg, n);
}

static const char *type_name(char type) {
    switch (type) {
    case 'R': return "a Real (Float64)";
    case 'I': return "an Integer";
    case 'J': return "an Int32";
    case 'E': return "an Enumeration (Int64)";
    default: return "a Boolean";
    }
}

/* 1 if variable `vr` exists and is of `type` (see model.h) */
static int of_type(unsigned int vr, char type) {
    const VarInfo *var;
    if (vr >= NV) return 0;
    var = &VARS[vr];
    if (type == 'J') return var->type == 'I' && var->items[0] == '\0';
    if (type == 'E') return var->type == 'I' && var->items[0] != '\0';
    return var->type == type;
}

SbStatus sb_begin_get(Instance *in, const unsigned int vr[], size_t nvr, const void *values, char type,
                       const char *call) {
    size_t i;
    int derived = 0;
    if (in == NULL) return SB_ERROR;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: a NULL array was passed", call);
        return SB_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (!of_type(vr[i], type)) {
            sb_log(in, SB_ERROR, "logStatusError", "%s: value reference %u is not %s variable", call, vr[i],
                   type_name(type));
            return SB_ERROR;
        }
        derived |= VARS[vr[i]].causality == 'l';
#ifdef DERIVED_OUTPUT
        derived |= DERIVED_OUTPUT(vr[i]);
#endif
    }
    if (derived) model_values(in); /* only when asked for: a host reading outputs pays nothing for them */
    return SB_OK;
}

SbStatus sb_set_values(Instance *in, const unsigned int vr[], size_t nvr, const double *values, char type,
                       const char *call) {
    char msg[1024];
    size_t i;
    SbStatus status = SB_OK;
    if (sb_require(in, 1 << SB_INSTANTIATED | 1 << SB_INITIALIZATION | 1 << SB_RUNNING, -1, call)) return SB_ERROR;
    if (nvr > 0 && (vr == NULL || values == NULL)) return sb_refuse(in, SB_ERROR, "a NULL array was passed");
    in->call_vr = vr;
    in->call_values = values;
    in->call_n = nvr;
    for (i = 0; i < nvr; i++) {
        if (!of_type(vr[i], type)) {
            sb_log(in, SB_ERROR, "logStatusError", "%s: value reference %u is not %s variable", call, vr[i],
                   type_name(type));
            status = SB_ERROR;
            continue;
        }
        if (check_value(in, vr[i], values[i], msg, sizeof msg)) {
            status = sb_refuse(in, SB_ERROR, msg); /* the others are still applied: each is independent */
            continue;
        }
        if (values[i] != in->st.v[vr[i]]) {
            in->st.v[vr[i]] = values[i];
            if (VARS[vr[i]].causality == 'p') model_parameters_changed(in, vr[i]);
        }
    }
    in->call_vr = NULL;
    in->call_values = NULL;
    in->call_n = 0;
    return status;
}

/* 0 if the values of a state to restore are in order (type, bounds, structural values), else a message */
static int check_state_values(const Instance *in, const State *s, char *msg, size_t n) {
    int i;
    char tag[TAG_SIZE];
    state_tag(tag);
    if (memcmp(s->tag, tag, TAG_SIZE) != 0) {
        snprintf(msg, n, "not a state of this FMU and build (%s)", BUILD_STAMP);
        return 1;
    }
    if (s->mode < SB_INSTANTIATED || s->mode > SB_TERMINATED) {
        snprintf(msg, n, "the state's mode %d is invalid", s->mode);
        return 1;
    }
    if (s->interface != in->st.interface) {
        snprintf(msg, n, "the state is of a %s instance, this one is for %s",
                 s->interface == SB_COSIMULATION ? "Co-Simulation" : s->interface == SB_MODEL_EXCHANGE
                 ? "Model Exchange" : "(invalid)", in->st.interface == SB_COSIMULATION ? "Co-Simulation"
                 : "Model Exchange");
        return 1;
    }
    if (s->event_mode != 0 && s->event_mode != 1) {
        snprintf(msg, n, "the state's event mode flag %d is invalid", s->event_mode);
        return 1;
    }
    if (!isfinite(s->time) || fabs(s->time) > STEP_MAX) {
        snprintf(msg, n, "the state's time %.17g is invalid", s->time);
        return 1;
    }
    for (i = 0; i < NV; i++) {
        const VarInfo *var = &VARS[i];
        double v = s->v[i];
        if (var->causality == 'l') continue; /* derived on demand from the rest (model_values), never read */
        if (!isfinite(v) || (var->type != 'R' && v != floor(v)) || (var->type == 'B' && v != 0.0 && v != 1.0)) {
            snprintf(msg, n, "the state's value of %s (%.17g) is invalid", var->name, v);
            return 1;
        }
        if (var->causality != 'p') continue;
        if (var->structural && v != var->start) {
            snprintf(msg, n, "the state's %s = %.17g is not this FMU's (%.17g)", var->name, v, var->start);
            return 1;
        }
        if (var->type == 'I' && !(v >= var->min && v <= var->max)) {
            snprintf(msg, n, "the state's %s = %.17g is out of range", var->name, v);
            return 1;
        }
        if (!var->structural && check_bounds(var, v, msg, n)) return 1; /* the rest: model_check_state */
    }
    return model_check_state(in, s, msg, n);
}

/* --- life cycle ---------------------------------------------------------------------------------- */

void sb_reset(Instance *in) {
    int i, interface = in->st.interface;
    memset(&in->st, 0, sizeof in->st);
    state_tag(in->st.tag);
    in->st.mode = SB_INSTANTIATED;
    in->st.interface = interface;
    in->st.time = 0.0;
    in->last_successful_time = 0.0;
    for (i = 0; i < NV; i++) in->st.v[i] = VARS[i].start;
    model_reset(in);
    model_state_changed(in);
}

static void *default_allocate(size_t n, size_t size) { return calloc(n, size); }
static void default_free(void *p) { free(p); }

Instance *sb_instantiate(const char *name, int interface, const char *guid, SbLogger logger, void *env,
                         SbAllocate allocate, SbFree release, int logging_on, int escape_percent,
                         const char *call) {
    Instance tmp, *in;
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = logger;
    tmp.env = env;
    tmp.name = (char *)(name ? name : "");
    tmp.logging_on = logging_on;
    tmp.escape_percent = escape_percent;
    if (allocate == NULL || release == NULL) {
        allocate = default_allocate;
        release = default_free;
    }
    if (name == NULL || name[0] == '\0') {
        sb_log(&tmp, SB_ERROR, "logStatusError", "%s: instanceName must be a non-empty string", call);
        return NULL;
    }
    if (interface != SB_COSIMULATION && interface != SB_MODEL_EXCHANGE) {
        sb_log(&tmp, SB_ERROR, "logStatusError", "%s: the interface type is neither Co-Simulation nor Model "
               "Exchange", call);
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        sb_log(&tmp, SB_ERROR, "logStatusError", "%s: GUID %s is not this FMU's %s", call, guid ? guid : "(null)",
               MODEL_GUID);
        return NULL;
    }
    in = (Instance *)allocate(1, sizeof(Instance));
    if (in == NULL) {
        sb_log(&tmp, SB_ERROR, "logStatusError", "%s: out of memory", call);
        return NULL;
    }
    memset(in, 0, sizeof *in);
    in->logger = logger;
    in->env = env;
    in->allocate = allocate;
    in->release = release;
    in->name = (char *)allocate(strlen(name) + 1, 1);
    if (in->name == NULL) {
        release(in);
        sb_log(&tmp, SB_ERROR, "logStatusError", "%s: out of memory", call);
        return NULL;
    }
    memcpy(in->name, name, strlen(name) + 1);
    in->logging_on = logging_on ? 1 : 0;
    in->escape_percent = escape_percent;
    in->st.interface = interface;
    sb_reset(in);
    return in;
}

void sb_free_instance(Instance *in) {
    SbFree release;
    if (in == NULL) return;
    release = in->release;
    release(in->name);
    release(in);
}

void sb_set_debug_logging(Instance *in, int on) {
    if (in != NULL) in->logging_on = on ? 1 : 0;
}

SbStatus sb_setup(Instance *in, double start_time, const char *call) {
    char a[32];
    if (sb_require(in, 1 << SB_INSTANTIATED, -1, call)) return SB_ERROR;
    if (!isfinite(start_time) || fabs(start_time) > STEP_MAX) {
        sb_log(in, SB_ERROR, "logStatusError", "startTime = %s s is invalid: must be finite, |t| <= %g",
               sb_num(start_time, a), STEP_MAX);
        return SB_ERROR;
    }
    in->st.time = start_time;
    in->last_successful_time = start_time;
    model_time_changed(in);
    return SB_OK;
}

SbStatus sb_enter_initialization(Instance *in, const char *call) {
    if (sb_require(in, 1 << SB_INSTANTIATED, -1, call)) return SB_ERROR;
    in->st.mode = SB_INITIALIZATION;
    return SB_OK;
}

SbStatus sb_exit_initialization(Instance *in, const char *call) {
    char msg[1024];
    if (sb_require(in, 1 << SB_INITIALIZATION, -1, call)) return SB_ERROR;
    if (model_initialize(in, msg, sizeof msg)) return sb_refuse(in, SB_ERROR, msg);
    in->st.mode = SB_RUNNING;
    in->st.event_mode = in->st.interface == SB_MODEL_EXCHANGE; /* Model Exchange: the initial event */
    return SB_OK;
}

SbStatus sb_terminate(Instance *in, const char *call) {
    if (sb_require(in, 1 << SB_INITIALIZATION | 1 << SB_RUNNING, -1, call)) return SB_ERROR;
    in->st.mode = SB_TERMINATED;
    return SB_OK;
}

/* --- Co-Simulation ------------------------------------------------------------------------------ */

SbStatus sb_do_step(Instance *in, double current, double h, const char *call) {
    char msg[1024], a[32], b[32], d[32];
    double t;
    SbStatus status;
    if (sb_require(in, 1 << SB_RUNNING, SB_COSIMULATION, call)) return SB_ERROR;
    t = in->st.time;
    if (!(isfinite(h) && h > 0.0 && h <= STEP_MAX)) {
        sb_log(in, SB_ERROR, "logStatusError", "step refused, state kept at t = %s s: communicationStepSize = %s s "
               "is invalid: must be a finite number in (0, %g]", sb_num(t, a), sb_num(h, b), STEP_MAX);
        return SB_ERROR;
    }
    if (fabs(t + h) > STEP_MAX) {
        sb_log(in, SB_ERROR, "logStatusError", "step refused, state kept at t = %s s: the step would end at "
               "t = %s s, beyond the largest time %g s", sb_num(t, a), sb_num(t + h, b), STEP_MAX);
        return SB_ERROR;
    }
    if (!isfinite(current) || fabs(current - t) > sb_time_tolerance(t, h)) {
        sb_log(in, SB_ERROR, "logStatusError", "step refused, state kept at t = %s s: currentCommunicationPoint = "
               "%s s is invalid: must equal the FMU's current time %s s (steps must be contiguous; use "
               "the FMU state functions to go back)", sb_num(t, a), sb_num(current, b), sb_num(t, d));
        return SB_ERROR;
    }
    status = model_step(in, current, h, msg, sizeof msg);
    if (status != SB_OK) {
        sb_log(in, status, status == SB_DISCARD ? "logStatusDiscard" : "logStatusError",
               "step refused, state kept at t = %s s: %s", sb_num(t, a), msg);
        return status;
    }
    in->st.time = current + h;
    in->last_successful_time = in->st.time;
    return SB_OK;
}

/* --- FMU states -------------------------------------------------------------------------------- */

typedef struct {
    char magic[16];
    unsigned int format;
    char stamp[32];
    unsigned long long size; /* sizeof(State) */
} StateHeader;

/* 1 if the in-memory state `s` carries this FMU's and build's tag. The tag is the first member of
 * every smartbeam FMU state (of any FMU, of any build) and every such state is larger than it, so
 * reading it stays within the state's memory; nothing else of a state is read or written before this
 * check (a state of another FMU or build has another size). */
static int own_state(const void *s) {
    char tag[TAG_SIZE];
    const unsigned char *p = (const unsigned char *)s;
    int i;
    state_tag(tag);
    /* byte by byte, stopping at the first mismatch: a foreign state smaller than the tag (of another
     * vendor's FMU) is read only up to its first byte that differs from ours (memcmp may read it all) */
    for (i = 0; i < TAG_SIZE; i++)
        if (p[i] != (unsigned char)tag[i]) return 0;
    return 1;
}

static SbStatus refuse_foreign(Instance *in, const char *call, const char *what) {
    sb_log(in, SB_ERROR, "logStatusError", "%s refused: %s is not a state of this FMU and build (%s); "
           "nothing of it was read or written", call, what, BUILD_STAMP);
    return SB_ERROR;
}

SbStatus sb_get_state(Instance *in, void **state, const char *call) {
    State *s;
    if (in == NULL) return SB_ERROR;
    if (state == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: FMUstate is NULL", call);
        return SB_ERROR;
    }
    s = (State *)*state;
    if (s != NULL && !own_state(s)) return refuse_foreign(in, call, "the state passed for reuse");
    if (s == NULL) {
        s = (State *)in->allocate(1, sizeof(State));
        if (s == NULL) {
            sb_log(in, SB_ERROR, "logStatusError", "%s: out of memory", call);
            return SB_ERROR;
        }
    }
    memcpy(s, &in->st, sizeof(State));
    *state = s;
    return SB_OK;
}

SbStatus sb_set_state(Instance *in, const void *state, const char *call) {
    char msg[1024];
    const State *s = (const State *)state;
    if (in == NULL) return SB_ERROR;
    if (state == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: FMUstate is NULL", call);
        return SB_ERROR;
    }
    if (!own_state(state)) return refuse_foreign(in, call, "FMUstate");
    if (check_state_values(in, s, msg, sizeof msg)) {
        sb_log(in, SB_ERROR, "logStatusError", "FMU state refused, nothing changed: %s", msg);
        return SB_ERROR;
    }
    if (s != &in->st) memcpy(&in->st, s, sizeof(State));
    in->last_successful_time = in->st.time;
    model_state_changed(in);
    return SB_OK;
}

SbStatus sb_free_state(Instance *in, void **state, const char *call) {
    if (in == NULL) return SB_ERROR;
    if (state == NULL || *state == NULL) return SB_OK;
    if (!own_state(*state)) return refuse_foreign(in, call, "FMUstate");
    in->release(*state);
    *state = NULL;
    return SB_OK;
}

SbStatus sb_serialized_size(Instance *in, const void *state, size_t *size, const char *call) {
    if (in == NULL) return SB_ERROR;
    if (size == NULL || state == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: NULL argument", call);
        return SB_ERROR;
    }
    if (!own_state(state)) return refuse_foreign(in, call, "FMUstate");
    *size = sizeof(StateHeader) + sizeof(State);
    return SB_OK;
}

static void state_header(StateHeader *h) {
    memset(h, 0, sizeof *h);
    memcpy(h->magic, STATE_MAGIC, strlen(STATE_MAGIC) < sizeof h->magic ? strlen(STATE_MAGIC) : sizeof h->magic - 1);
    h->format = STATE_FORMAT;
    memcpy(h->stamp, BUILD_STAMP, strlen(BUILD_STAMP) < sizeof h->stamp ? strlen(BUILD_STAMP) : sizeof h->stamp - 1);
    h->size = sizeof(State);
}

SbStatus sb_serialize(Instance *in, const void *state, unsigned char *out, size_t size, const char *call) {
    StateHeader h;
    if (in == NULL) return SB_ERROR;
    if (state == NULL || out == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: NULL argument", call);
        return SB_ERROR;
    }
    if (!own_state(state)) return refuse_foreign(in, call, "FMUstate");
    if (size < sizeof h + sizeof(State)) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: the buffer of %lu bytes is too small (%lu needed)", call,
               (unsigned long)size, (unsigned long)(sizeof h + sizeof(State)));
        return SB_ERROR;
    }
    state_header(&h);
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, state, sizeof(State));
    return SB_OK;
}

SbStatus sb_deserialize(Instance *in, const unsigned char *data, size_t size, void **state, const char *call) {
    StateHeader h, expected;
    State *s;
    char msg[1024];
    if (in == NULL) return SB_ERROR;
    if (data == NULL || state == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: NULL argument", call);
        return SB_ERROR;
    }
    if (*state != NULL && !own_state(*state)) return refuse_foreign(in, call, "the state to fill");
    state_header(&expected);
    if (size != sizeof h + sizeof(State)) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: %lu bytes, a state of this FMU has %lu", call,
               (unsigned long)size, (unsigned long)(sizeof h + sizeof(State)));
        return SB_ERROR;
    }
    memcpy(&h, data, sizeof h);
    if (memcmp(h.magic, expected.magic, sizeof h.magic) != 0) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: not a smartbeam FMU state", call);
        return SB_ERROR;
    }
    if (h.format != STATE_FORMAT) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: state format %u, this FMU reads format %u", call,
               h.format, STATE_FORMAT);
        return SB_ERROR;
    }
    h.stamp[sizeof h.stamp - 1] = '\0';
    if (strcmp(h.stamp, expected.stamp) != 0 || h.size != expected.size) {
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: the state of build %s, this FMU is build %s", call,
               h.stamp, expected.stamp);
        return SB_ERROR;
    }
    s = (State *)in->allocate(1, sizeof(State)); /* validated apart: a refusal leaves *state as it was */
    if (s == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: out of memory", call);
        return SB_ERROR;
    }
    memcpy(s, data + sizeof h, sizeof(State));
    if (check_state_values(in, s, msg, sizeof msg)) {
        in->release(s);
        sb_log(in, SB_ERROR, "logStatusError", "%s refused: %s", call, msg);
        return SB_ERROR;
    }
    if (*state != NULL) {
        memcpy(*state, s, sizeof(State));
        in->release(s);
    } else {
        *state = s;
    }
    return SB_OK;
}

/* --- Model Exchange ------------------------------------------------------------------------------- */

#define ME_RUNNING (1 << SB_RUNNING)
#define ME_ANY (1 << SB_INSTANTIATED | 1 << SB_INITIALIZATION | 1 << SB_RUNNING | 1 << SB_TERMINATED)

static SbStatus check_nx(Instance *in, const void *x, size_t nx, const char *call) {
    if (nx != (size_t)NX) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: nx = %lu, this FMU has %d continuous states", call,
               (unsigned long)nx, NX);
        return SB_ERROR;
    }
    if (nx > 0 && x == NULL) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: a NULL array was passed", call);
        return SB_ERROR;
    }
    return SB_OK;
}

SbStatus sb_set_time(Instance *in, double t, const char *call) {
    char a[32];
    if (sb_require(in, 1 << SB_INSTANTIATED | 1 << SB_INITIALIZATION | ME_RUNNING, SB_MODEL_EXCHANGE, call))
        return SB_ERROR;
    if (!isfinite(t) || fabs(t) > STEP_MAX) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: time = %s s is invalid: must be finite, |t| <= %g", call,
               sb_num(t, a), STEP_MAX);
        return SB_ERROR;
    }
    in->st.time = t;
    model_time_changed(in);
    return SB_OK;
}

SbStatus sb_set_x(Instance *in, const double x[], size_t nx, const char *call) {
    char msg[1024];
    size_t i;
    if (sb_require(in, ME_RUNNING, SB_MODEL_EXCHANGE, call) || check_nx(in, x, nx, call)) return SB_ERROR;
    /* states outside the model's domain are what a diverging solver step gives: fmi2Discard/fmi3Discard (FMI:
     * "perform a smaller step"), the states kept */
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            sb_log(in, SB_DISCARD, "logStatusDiscard", "%s refused, states kept: x[%lu] = %g is not a finite number",
                   call, (unsigned long)i, x[i]);
            return SB_DISCARD;
        }
    }
    if (nx > 0 && model_set_x(in, x, msg, sizeof msg)) {
        sb_log(in, SB_DISCARD, "logStatusDiscard", "%s refused, states kept: %s", call, msg);
        return SB_DISCARD;
    }
    return SB_OK;
}

SbStatus sb_get_x(Instance *in, double x[], size_t nx, const char *call) {
    if (sb_require(in, ME_ANY, SB_MODEL_EXCHANGE, call) || check_nx(in, x, nx, call)) return SB_ERROR;
    if (nx > 0) model_get_x(in, x);
    return SB_OK;
}

SbStatus sb_get_derivatives(Instance *in, double dx[], size_t nx, const char *call) {
    char msg[1024];
    if (sb_require(in, 1 << SB_INITIALIZATION | ME_RUNNING | 1 << SB_TERMINATED, SB_MODEL_EXCHANGE, call)
        || check_nx(in, dx, nx, call))
        return SB_ERROR;
    if (nx > 0 && model_derivatives(in, dx, msg, sizeof msg)) {
        sb_log(in, SB_DISCARD, "logStatusDiscard", "%s: %s", call, msg);
        return SB_DISCARD;
    }
    return SB_OK;
}

SbStatus sb_get_nominals(Instance *in, double x[], size_t nx, const char *call) {
    if (sb_require(in, ME_ANY, SB_MODEL_EXCHANGE, call) || check_nx(in, x, nx, call)) return SB_ERROR;
    if (nx > 0) model_nominals(x);
    return SB_OK;
}

SbStatus sb_enter_event_mode(Instance *in, const char *call) {
    if (sb_require(in, ME_RUNNING, SB_MODEL_EXCHANGE, call)) return SB_ERROR;
    in->st.event_mode = 1;
    return SB_OK;
}

SbStatus sb_enter_continuous_mode(Instance *in, const char *call) {
    if (sb_require(in, ME_RUNNING, SB_MODEL_EXCHANGE, call)) return SB_ERROR;
    if (!in->st.event_mode) return sb_refuse(in, SB_ERROR, "continuous-time mode entered twice: call it after an "
                                             "event iteration only");
    in->st.event_mode = 0;
    return SB_OK;
}

SbStatus sb_update_discrete_states(Instance *in, int *need_more, int *terminate, int *next_defined,
                                   double *next_time, const char *call) {
    char msg[1024], a[32];
    SbStatus status;
    if (sb_require(in, ME_RUNNING, SB_MODEL_EXCHANGE, call)) return SB_ERROR;
    if (!in->st.event_mode) return sb_refuse(in, SB_ERROR, "the discrete states are updated in event mode only");
    *need_more = 0;
    *terminate = 0;
    *next_defined = 0;
    *next_time = 0.0;
    status = model_event(in, next_defined, next_time, msg, sizeof msg);
    if (status != SB_OK) {
        sb_log(in, status, status == SB_DISCARD ? "logStatusDiscard" : "logStatusError",
               "event at t = %s s refused, state kept: %s", sb_num(in->st.time, a), msg);
        return status;
    }
    in->last_successful_time = in->st.time;
    return SB_OK;
}

SbStatus sb_completed_integrator_step(Instance *in, int *enter_event_mode, int *terminate, const char *call) {
    if (sb_require(in, ME_RUNNING, SB_MODEL_EXCHANGE, call)) return SB_ERROR;
    *enter_event_mode = 0;
    *terminate = 0;
    in->last_successful_time = in->st.time;
    return SB_OK;
}

/* --- the Jacobian ------------------------------------------------------------------------------------- */

SbStatus sb_directional_derivative(Instance *in, const unsigned int unknowns[], size_t n_unknowns,
                                   const unsigned int knowns[], size_t n_knowns, const double seed[],
                                   double sensitivity[], const char *call) {
    size_t i, j;
    if (sb_require(in, 1 << SB_INITIALIZATION | 1 << SB_RUNNING | 1 << SB_TERMINATED, -1, call)) return SB_ERROR;
    if (in->st.mode == SB_INITIALIZATION) { /* the initial unknowns' partials (by the parameters) are not provided */
        sb_log(in, SB_ERROR, "logStatusError", "%s: not provided in initialization mode (only the partials of "
               "the derivatives and outputs by the states and inputs, after it)", call);
        return SB_ERROR;
    }
    if (!PROVIDES_JACOBIAN) {
        sb_log(in, SB_ERROR, "logStatusError", "%s is not provided by this FMU (providesDirectionalDerivative = "
               "false)", call);
        return SB_ERROR;
    }
    if ((n_unknowns > 0 && (unknowns == NULL || sensitivity == NULL)) || (n_knowns > 0 && (knowns == NULL
                                                                                          || seed == NULL))) {
        sb_log(in, SB_ERROR, "logStatusError", "%s: a NULL array was passed", call);
        return SB_ERROR;
    }
    for (i = 0; i < n_unknowns + n_knowns; i++) {
        unsigned int vr = i < n_unknowns ? unknowns[i] : knowns[i - n_unknowns];
        if (!of_type(vr, 'R')) {
            sb_log(in, SB_ERROR, "logStatusError", "%s: value reference %u is not a Real variable", call, vr);
            return SB_ERROR;
        }
    }
    for (i = 0; i < n_unknowns; i++) {
        double acc = 0.0;
        for (j = 0; j < n_knowns; j++) acc += model_partial(in, unknowns[i], knowns[j]) * seed[j];
        sensitivity[i] = acc;
    }
    return SB_OK;
}
