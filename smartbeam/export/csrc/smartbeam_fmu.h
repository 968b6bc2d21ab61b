/* smartbeam standalone FMUs: the FMI 2.0 Co-Simulation plumbing both models share.
 *
 * Included once by each model's translation unit (beam.c, controller.c), after the generated
 * model_data.h (variables, constants) and the model's ModelState / ModelWork types; the model
 * then defines the hooks declared below. Everything but the fmi2 functions is static, so two
 * FMUs (or two builds of one) share no symbol in a process.
 *
 * Semantics (the same contract as the Python FMUs, without pythonfmu's limits):
 *   - a bad value (out of bounds, non-finite, a fixed or structural parameter changed, a wrong
 *     type or value reference) returns fmi2Error with a logged message and changes nothing;
 *   - a bad doStep (wrong communication point, step size not in (0, 1e9] s) returns fmi2Error,
 *     a step the model cannot take (non-finite result, a step size the controller cannot honour)
 *     fmi2Discard; either way the state is kept and the instance stays usable;
 *   - FMU states: get/set/free and serialisation, checked for format, build stamp and size, and
 *     validated in full before anything changes; every state function checks an in-memory state's
 *     tag (FMU and build) before it reads or writes anything else of it, and refuses another's;
 *   - no global state (any number of instances), no allocation in fmi2DoStep.
 */
#ifndef SMARTBEAM_FMU_H
#define SMARTBEAM_FMU_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* Communication points are compared with tolerance min(TIME_RTOL max(1, |t|), STEP_FRACTION h)
 * (as the Python FMUs do). */
#define TIME_RTOL 1e-9
#define STEP_FRACTION 1e-3
/* Longest communication step and largest |time| [s]. */
#define STEP_MAX 1e9
/* Layout version of a serialised FMU state. */
#define STATE_FORMAT 1u
#define STATE_MAGIC "smartbeam-state"

enum { MODE_INSTANTIATED = 0, MODE_INITIALIZATION = 1, MODE_STEP = 2, MODE_TERMINATED = 3 };

/* The run-time state: what an FMU state saves, restores and serialises (plain data only). It starts
 * with a tag (STATE_MAGIC and the build stamp), so that a state of another FMU or build is refused
 * before anything else of it is read. */
#define TAG_SIZE 48
typedef struct {
    char tag[TAG_SIZE];
    int mode;
    double time;
    double v[NV]; /* every variable's value by value reference (Integer and Boolean too) */
    ModelState m;
} State;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    double last_successful_time;
    State st;
    ModelWork w; /* derived from st (caches): rebuilt by model_state_changed */
} Instance;

/* --- the model's hooks (defined by the model after this header) ------------------------------ */

/* st.m from st.v (the start values and any parameter set so far); called at instantiation and reset */
static void model_reset(Instance *in);
/* 0 if `value` is allowed for parameter `vr` beyond its bounds (checked here, from VARS), else a message */
static int model_check_parameter(const Instance *in, fmi2ValueReference vr, double value, char *msg, size_t n);
/* parameter `vr` got a new value (already in st.v) */
static void model_parameters_changed(Instance *in, fmi2ValueReference vr);
/* fmi2ExitInitializationMode: 0 on success, else a message */
static int model_initialize(Instance *in, char *msg, size_t n);
/* one communication step (arguments already checked): fmi2OK, or fmi2Discard with a message and
 * the state unchanged */
static fmi2Status model_step(Instance *in, double t, double h, char *msg, size_t n);
/* 0 if a state to restore is consistent, else a message */
static int model_check_state(const Instance *in, const State *s, char *msg, size_t n);
/* st was replaced (restore): rebuild ModelWork */
static void model_state_changed(Instance *in);

/* --- logging ----------------------------------------------------------------------------------- */

#if defined(__GNUC__)
static void log_message(Instance *in, fmi2Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
#endif
static void log_message(Instance *in, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024], out[2048];
    va_list ap;
    size_t i, k = 0;
    if (in == NULL || in->cb.logger == NULL) return;
    if (status == fmi2OK && !in->logging_on) return; /* errors and warnings are always reported */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the logger takes a printf format: '%' is escaped so that a host that formats shows the text as
     * written (one that does not would show "%%" for a "%"; our messages have none) */
    for (i = 0; buf[i] != '\0' && k + 2 < sizeof out; i++) {
        if (buf[i] == '%') out[k++] = '%';
        out[k++] = buf[i];
    }
    out[k] = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, out);
}

static fmi2Status refuse(Instance *in, fmi2Status status, const char *msg) {
    log_message(in, status, status == fmi2Discard ? "logStatusDiscard" : "logStatusError", "%s", msg);
    return status;
}

static const char *const MODE_NAMES[] = {"instantiated", "initialization mode", "step mode", "terminated"};

/* fmi2Error unless the instance is in one of the modes of `mask` (bit i: mode i) */
#define REQUIRE_MODE(in, mask, call)                                                                    \
    do {                                                                                                \
        if ((in) == NULL) return fmi2Error;                                                             \
        if (!((mask) & (1 << (in)->st.mode))) {                                                         \
            log_message((in), fmi2Error, "logStatusError", "%s refused: not allowed when %s", (call),   \
                        MODE_NAMES[(in)->st.mode]);                                                     \
            return fmi2Error;                                                                           \
        }                                                                                               \
    } while (0)

/* --- numbers in messages --------------------------------------------------------------------- */

/* the shortest decimal form of v that reads back as v (what Python's repr prints); out: 32 chars */
static const char *num(double v, char *out) {
    int p;
    for (p = 1; p <= 17; p++) {
        snprintf(out, 32, "%.*g", p, v);
        if (strtod(out, NULL) == v) break;
    }
    return out;
}

/* --- values ------------------------------------------------------------------------------------ */

static void state_tag(char *tag) {
    memset(tag, 0, TAG_SIZE);
    memcpy(tag, STATE_MAGIC, strlen(STATE_MAGIC));
    memcpy(tag + 16, BUILD_STAMP, strlen(BUILD_STAMP) < TAG_SIZE - 17 ? strlen(BUILD_STAMP) : TAG_SIZE - 17);
}

static void set_start_values(State *s) {
    int i;
    for (i = 0; i < NV; i++) s->v[i] = VARS[i].start;
}

/* 0 if a Real parameter's `value` lies within its bounds (VARS: min, max, unit, reason), else a message */
static int check_bounds(const VarInfo *var, double value, char *msg, size_t n) {
    char a[32];
    if (var->type != 'R' || (isfinite(value) && value >= var->min && value <= var->max)) return 0;
    snprintf(msg, n, "parameter %s = %s is invalid: must lie in [%g, %g] %s (%s)", var->name, num(value, a),
             var->min, var->max, var->unit, var->bound_reason);
    return 1;
}

/* 0 if `value` may be given to variable `vr` now, else a message (nothing is changed) */
static int check_value(const Instance *in, fmi2ValueReference vr, double value, char *msg, size_t n) {
    const VarInfo *var = &VARS[vr];
    char a[32], b[32], c[32];
    if (var->causality == 'o') {
        snprintf(msg, n, "output %s cannot be set", var->name);
        return 1;
    }
    if (var->type == 'I' && !(value >= var->min && value <= var->max)) {
        snprintf(msg, n, "parameter %s = %s is invalid: must be an integer in [%s, %s]%s%s%s", var->name,
                 num(value, a), num(var->min, b), num(var->max, c), var->items[0] ? " (" : "", var->items,
                 var->items[0] ? ")" : "");
        return 1;
    }
    if (var->causality == 'i') {
        if (!isfinite(value)) {
            snprintf(msg, n, "input %s = %s is invalid: must be a finite number", var->name, num(value, a));
            return 1;
        }
        return 0;
    }
    if (value == in->st.v[vr]) return 0; /* a parameter set to its own value: nothing to refuse */
    if (var->variability == 'f' && in->st.mode >= MODE_STEP) {
        snprintf(msg, n, "parameter %s = %s refused: %s is a fixed parameter and can only be set before "
                 "fmi2ExitInitializationMode (it stays %s)", var->name, num(value, a), var->name,
                 num(in->st.v[vr], b));
        return 1;
    }
    if (var->structural) {
        snprintf(msg, n, "parameter %s = %s refused: this standalone FMU was generated for %s = %s and "
                 "exports the model for that value only (generate another with `smartbeam build --standalone "
                 "--config FILE`, or use the Python FMU, which takes any value)", var->name, num(value, a),
                 var->name, num(var->start, b));
        return 1;
    }
    return check_bounds(var, value, msg, n) || model_check_parameter(in, vr, value, msg, n);
}

static fmi2Status set_values(Instance *in, const fmi2ValueReference vr[], size_t nvr, const double *values,
                             char type, const char *call) {
    char msg[1024];
    size_t i;
    fmi2Status status = fmi2OK;
    REQUIRE_MODE(in, 1 << MODE_INSTANTIATED | 1 << MODE_INITIALIZATION | 1 << MODE_STEP, call);
    if (nvr > 0 && (vr == NULL || values == NULL)) return refuse(in, fmi2Error, "a NULL array was passed");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= NV || VARS[vr[i]].type != type) {
            snprintf(msg, sizeof msg, "%s: value reference %u is not a%s %s variable", call, vr[i],
                     type == 'I' ? "n" : "", type == 'R' ? "Real" : type == 'I' ? "Integer" : "Boolean");
            status = refuse(in, fmi2Error, msg);
            continue;
        }
        if (check_value(in, vr[i], values[i], msg, sizeof msg)) {
            status = refuse(in, fmi2Error, msg); /* the others are still applied: each is independent */
            continue;
        }
        if (values[i] != in->st.v[vr[i]]) {
            in->st.v[vr[i]] = values[i];
            if (VARS[vr[i]].causality == 'p') model_parameters_changed(in, vr[i]);
        }
    }
    return status;
}

static fmi2Status get_values(Instance *in, const fmi2ValueReference vr[], size_t nvr, char type, const char *call,
                             void *out) {
    size_t i;
    char msg[256];
    if (in == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || out == NULL)) return refuse(in, fmi2Error, "a NULL array was passed");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= NV || VARS[vr[i]].type != type) {
            snprintf(msg, sizeof msg, "%s: value reference %u is not a%s %s variable", call, vr[i],
                     type == 'I' ? "n" : "", type == 'R' ? "Real" : type == 'I' ? "Integer" : "Boolean");
            return refuse(in, fmi2Error, msg);
        }
    }
    for (i = 0; i < nvr; i++) {
        double v = in->st.v[vr[i]];
        if (type == 'R') ((fmi2Real *)out)[i] = v;
        else if (type == 'I') ((fmi2Integer *)out)[i] = (fmi2Integer)v;
        else ((fmi2Boolean *)out)[i] = v != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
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
    if (s->mode < MODE_INSTANTIATED || s->mode > MODE_TERMINATED) {
        snprintf(msg, n, "the state's mode %d is invalid", s->mode);
        return 1;
    }
    if (!isfinite(s->time) || fabs(s->time) > STEP_MAX) {
        snprintf(msg, n, "the state's time %.17g is invalid", s->time);
        return 1;
    }
    for (i = 0; i < NV; i++) {
        const VarInfo *var = &VARS[i];
        double v = s->v[i];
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
        if (!var->structural && check_bounds(var, v, msg, n)) return 1;  /* the rest: model_check_state */
    }
    return model_check_state(in, s, msg, n);
}

/* --- FMI functions: common ------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (in == NULL) return fmi2Error;
    in->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

static void reset_instance(Instance *in) {
    memset(&in->st, 0, sizeof in->st);
    state_tag(in->st.tag);
    in->st.mode = MODE_INSTANTIATED;
    in->st.time = 0.0;
    in->last_successful_time = 0.0;
    set_start_values(&in->st);
    model_reset(in);
    model_state_changed(in);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *in;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation; /* everything this FMU needs is compiled in */
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    if (functions != NULL) tmp.cb = *functions;
    tmp.name = (char *)name;
    if (tmp.cb.allocateMemory == NULL || tmp.cb.freeMemory == NULL) {
        tmp.cb.allocateMemory = calloc;
        tmp.cb.freeMemory = free;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        refuse(&tmp, fmi2Error, "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        refuse(&tmp, fmi2Error, "fmi2Instantiate: this FMU supports Co-Simulation only (fmuType = fmi2CoSimulation)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_message(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: GUID %s is not this FMU's %s",
                    fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    in = (Instance *)tmp.cb.allocateMemory(1, sizeof(Instance));
    if (in == NULL) {
        refuse(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memset(in, 0, sizeof *in);
    in->cb = tmp.cb;
    in->name = (char *)in->cb.allocateMemory(strlen(name) + 1, 1);
    if (in->name == NULL) {
        in->cb.freeMemory(in);
        refuse(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(in->name, name, strlen(name) + 1);
    in->logging_on = loggingOn ? 1 : 0;
    reset_instance(in);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    fmi2CallbackFreeMemory release;
    if (in == NULL) return;
    release = in->cb.freeMemory;
    release(in->name);
    release(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *in = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    REQUIRE_MODE(in, 1 << MODE_INSTANTIATED, "fmi2SetupExperiment");
    if (!isfinite(startTime) || fabs(startTime) > STEP_MAX) {
        char a[32];
        log_message(in, fmi2Error, "logStatusError", "startTime = %s s is invalid: must be finite, |t| <= %g",
                    num(startTime, a), STEP_MAX);
        return fmi2Error;
    }
    in->st.time = startTime;
    in->last_successful_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    REQUIRE_MODE(in, 1 << MODE_INSTANTIATED, "fmi2EnterInitializationMode");
    in->st.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    char msg[1024];
    REQUIRE_MODE(in, 1 << MODE_INITIALIZATION, "fmi2ExitInitializationMode");
    if (model_initialize(in, msg, sizeof msg)) return refuse(in, fmi2Error, msg);
    in->st.mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *in = (Instance *)c;
    REQUIRE_MODE(in, 1 << MODE_INITIALIZATION | 1 << MODE_STEP, "fmi2Terminate");
    in->st.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    reset_instance(in);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values((Instance *)c, vr, nvr, 'R', "fmi2GetReal", value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values((Instance *)c, vr, nvr, 'I', "fmi2GetInteger", value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return get_values((Instance *)c, vr, nvr, 'B', "fmi2GetBoolean", value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *in = (Instance *)c;
    (void)vr;
    (void)value;
    if (in == NULL) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(in, fmi2Error, "fmi2GetString: this FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values((Instance *)c, vr, nvr, value, 'R', "fmi2SetReal");
}

/* Integer and Boolean values go through set_values as doubles, in chunks (no allocation) */
static fmi2Status set_converted(Instance *in, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer *value,
                                char type, const char *call) {
    double buf[64];
    size_t i, done = 0;
    fmi2Status status = fmi2OK, r;
    if (nvr == 0 || vr == NULL || value == NULL) return set_values(in, vr, nvr, NULL, type, call);
    while (done < nvr) {
        size_t k = nvr - done < 64 ? nvr - done : 64;
        for (i = 0; i < k; i++) buf[i] = type == 'B' ? (value[done + i] ? 1.0 : 0.0) : (double)value[done + i];
        r = set_values(in, vr + done, k, buf, type, call);
        if (r > status) status = r;
        done += k;
    }
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return set_converted((Instance *)c, vr, nvr, value, 'I', "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return set_converted((Instance *)c, vr, nvr, value, 'B', "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *in = (Instance *)c;
    (void)vr;
    (void)value;
    if (in == NULL) return fmi2Error;
    return nvr == 0 ? fmi2OK : refuse(in, fmi2Error, "fmi2SetString: this FMU has no String variables");
}

/* --- FMU states -------------------------------------------------------------------------------- */

typedef struct {
    char magic[16];
    unsigned int format;
    char stamp[32];
    unsigned long long size; /* sizeof(State) */
} StateHeader;

/* 1 if the in-memory state `s` carries this FMU's and build's tag. The tag is the first member of
 * every smartbeam FMU state (of either FMU, of any build) and every such state is larger than it, so
 * reading it stays within the state's memory; nothing else of a state is read or written before this
 * check (a state of another FMU or build has another size). */
static int own_state(const void *s) {
    char tag[TAG_SIZE];
    state_tag(tag);
    return memcmp(s, tag, TAG_SIZE) == 0;
}

static fmi2Status refuse_foreign(Instance *in, const char *call, const char *what) {
    log_message(in, fmi2Error, "logStatusError", "%s refused: %s is not a state of this FMU and build (%s); "
                "nothing of it was read or written", call, what, BUILD_STAMP);
    return fmi2Error;
}

static int restore_state(Instance *in, const State *s) {
    char msg[1024];
    if (check_state_values(in, s, msg, sizeof msg)) {
        log_message(in, fmi2Error, "logStatusError", "FMU state refused, nothing changed: %s", msg);
        return 1;
    }
    if (s != &in->st) memcpy(&in->st, s, sizeof(State));
    in->last_successful_time = in->st.time;
    model_state_changed(in);
    return 0;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    State *s;
    if (in == NULL) return fmi2Error;
    if (FMUstate == NULL) return refuse(in, fmi2Error, "fmi2GetFMUstate: FMUstate is NULL");
    s = (State *)*FMUstate;
    if (s != NULL && !own_state(s)) return refuse_foreign(in, "fmi2GetFMUstate", "the state passed for reuse");
    if (s == NULL) {
        s = (State *)in->cb.allocateMemory(1, sizeof(State));
        if (s == NULL) return refuse(in, fmi2Error, "fmi2GetFMUstate: out of memory");
    }
    memcpy(s, &in->st, sizeof(State));
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (FMUstate == NULL) return refuse(in, fmi2Error, "fmi2SetFMUstate: FMUstate is NULL");
    if (!own_state(FMUstate)) return refuse_foreign(in, "fmi2SetFMUstate", "FMUstate");
    return restore_state(in, (const State *)FMUstate) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    if (!own_state(*FMUstate)) return refuse_foreign(in, "fmi2FreeFMUstate", "FMUstate");
    in->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    if (size == NULL || FMUstate == NULL) return refuse(in, fmi2Error, "fmi2SerializedFMUstateSize: NULL argument");
    if (!own_state(FMUstate)) return refuse_foreign(in, "fmi2SerializedFMUstateSize", "FMUstate");
    *size = sizeof(StateHeader) + sizeof(State);
    return fmi2OK;
}

static void state_header(StateHeader *h) {
    memset(h, 0, sizeof *h);
    memcpy(h->magic, STATE_MAGIC, strlen(STATE_MAGIC) < sizeof h->magic ? strlen(STATE_MAGIC) : sizeof h->magic - 1);
    h->format = STATE_FORMAT;
    memcpy(h->stamp, BUILD_STAMP, strlen(BUILD_STAMP) < sizeof h->stamp ? strlen(BUILD_STAMP) : sizeof h->stamp - 1);
    h->size = sizeof(State);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *in = (Instance *)c;
    StateHeader h;
    if (in == NULL) return fmi2Error;
    if (FMUstate == NULL || serializedState == NULL)
        return refuse(in, fmi2Error, "fmi2SerializeFMUstate: NULL argument");
    if (!own_state(FMUstate)) return refuse_foreign(in, "fmi2SerializeFMUstate", "FMUstate");
    if (size < sizeof h + sizeof(State)) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: the buffer of %lu bytes is too small "
                    "(%lu needed)", (unsigned long)size, (unsigned long)(sizeof h + sizeof(State)));
        return fmi2Error;
    }
    state_header(&h);
    memcpy(serializedState, &h, sizeof h);
    memcpy(serializedState + sizeof h, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    StateHeader h, expected;
    State *s;
    char msg[1024];
    if (in == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL)
        return refuse(in, fmi2Error, "fmi2DeSerializeFMUstate: NULL argument");
    if (*FMUstate != NULL && !own_state(*FMUstate))
        return refuse_foreign(in, "fmi2DeSerializeFMUstate", "the state to fill");
    state_header(&expected);
    if (size != sizeof h + sizeof(State)) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate refused: %lu bytes, a state of this "
                    "FMU has %lu", (unsigned long)size, (unsigned long)(sizeof h + sizeof(State)));
        return fmi2Error;
    }
    memcpy(&h, serializedState, sizeof h);
    if (memcmp(h.magic, expected.magic, sizeof h.magic) != 0)
        return refuse(in, fmi2Error, "fmi2DeSerializeFMUstate refused: not a smartbeam FMU state");
    if (h.format != STATE_FORMAT) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate refused: state format %u, this FMU "
                    "reads format %u", h.format, STATE_FORMAT);
        return fmi2Error;
    }
    h.stamp[sizeof h.stamp - 1] = '\0';
    if (strcmp(h.stamp, expected.stamp) != 0 || h.size != expected.size) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate refused: the state of build %s, "
                    "this FMU is build %s", h.stamp, expected.stamp);
        return fmi2Error;
    }
    s = (State *)in->cb.allocateMemory(1, sizeof(State)); /* validated apart: a refusal leaves *FMUstate as it was */
    if (s == NULL) return refuse(in, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(s, serializedState + sizeof h, sizeof(State));
    if (check_state_values(in, s, msg, sizeof msg)) {
        in->cb.freeMemory(s);
        log_message(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate refused: %s", msg);
        return fmi2Error;
    }
    if (*FMUstate != NULL) {
        memcpy(*FMUstate, s, sizeof(State));
        in->cb.freeMemory(s);
    } else {
        *FMUstate = s;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (c == NULL) return fmi2Error;
    return refuse((Instance *)c, fmi2Error, "fmi2GetDirectionalDerivative is not provided "
                  "(providesDirectionalDerivative = false)");
}

/* --- FMI functions: Co-Simulation ------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    return refuse((Instance *)c, fmi2Error, "fmi2SetRealInputDerivatives: inputs are held over each step "
                  "(canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    return refuse((Instance *)c, fmi2Error, "fmi2GetRealOutputDerivatives: not provided "
                  "(maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in = (Instance *)c;
    char msg[1024], a[32], b[32], d[32];
    double t, h, tol;
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_MODE(in, 1 << MODE_STEP, "fmi2DoStep");
    t = in->st.time;
    h = communicationStepSize;
    if (!(isfinite(h) && h > 0.0 && h <= STEP_MAX)) {
        log_message(in, fmi2Error, "logStatusError", "step refused, state kept at t = %s s: "
                    "communicationStepSize = %s s is invalid: must be a finite number in (0, %g]", num(t, a),
                    num(h, b), STEP_MAX);
        return fmi2Error;
    }
    if (fabs(t + h) > STEP_MAX) {
        log_message(in, fmi2Error, "logStatusError", "step refused, state kept at t = %s s: the step would end at "
                    "t = %s s, beyond the largest time %g s", num(t, a), num(t + h, b), STEP_MAX);
        return fmi2Error;
    }
    tol = TIME_RTOL * (fabs(t) > 1.0 ? fabs(t) : 1.0);
    if (tol > STEP_FRACTION * h) tol = STEP_FRACTION * h;
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - t) > tol) {
        log_message(in, fmi2Error, "logStatusError", "step refused, state kept at t = %s s: "
                    "currentCommunicationPoint = %s s is invalid: must equal the FMU's current time %s s "
                    "(steps must be contiguous; use fmi2SetFMUstate to go back)", num(t, a),
                    num(currentCommunicationPoint, b), num(t, d));
        return fmi2Error;
    }
    status = model_step(in, currentCommunicationPoint, h, msg, sizeof msg);
    if (status != fmi2OK) {
        log_message(in, status, status == fmi2Discard ? "logStatusDiscard" : "logStatusError",
                    "step refused, state kept at t = %s s: %s", num(t, a), msg);
        return status;
    }
    in->st.time = currentCommunicationPoint + h;
    in->last_successful_time = in->st.time;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    return refuse((Instance *)c, fmi2Error, "fmi2CancelStep: steps are synchronous (canRunAsynchronuously = false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard; /* no asynchronous steps: nothing to report */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *in = (Instance *)c;
    if (in == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = in->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* a discarded step can be retried: the slave never ends the simulation itself */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

#endif
