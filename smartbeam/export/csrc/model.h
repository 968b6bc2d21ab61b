/* smartbeam standalone FMUs: the model contract, shared by the core, the FMI layer and the model file.
 *
 * Semantics (the same contract as the Python FMUs, without pythonfmu's limits):
 *   - a bad value (out of bounds, non-finite, a fixed or structural parameter changed, a wrong type or
 *     value reference) returns an error with a logged message and changes nothing;
 *   - a bad step (wrong communication point, step size not in (0, 1e9] s) is an error, a step the model
 *     cannot take (non-finite result, a step size the controller cannot honour) is discarded; either way
 *     the state is kept and the instance stays usable;
 *   - FMU states: get/set/free and serialisation, checked for format, build stamp, interface and size,
 *     and validated in full before anything changes; every state function checks an in-memory state's
 *     tag (FMU and build) before it reads or writes anything else of it, and refuses another's;
 *   - no global state (any number of instances), no allocation in a step, an event or a derivative.
 *
 * Several of our FMUs compiled into one binary: define FMI2_FUNCTION_PREFIX (FMI 2.0's rule; or
 * FMI3_FUNCTION_PREFIX) differently for each FMU's sources. The FMI functions get it from the FMI
 * headers, and every other non-static name here (SB_NAME) gets it too, so nothing clashes.
 */
#ifndef SMARTBEAM_MODEL_H
#define SMARTBEAM_MODEL_H

#include <stddef.h>

#if defined(FMI2_FUNCTION_PREFIX)
#define SB_PREFIX FMI2_FUNCTION_PREFIX
#elif defined(FMI3_FUNCTION_PREFIX)
#define SB_PREFIX FMI3_FUNCTION_PREFIX
#endif
#ifdef SB_PREFIX
#define SB_PASTE2(a, b) a##b
#define SB_PASTE(a, b) SB_PASTE2(a, b)
#define SB_NAME(n) SB_PASTE(SB_PREFIX, n)
#else
#define SB_NAME(n) n
#endif

#include "model_data.h" /* generated: sizes, identifiers, value references, MODEL_HEADER (macros only) */
#include "smartbeam_types.h"

#define VARS SB_NAME(VARS)
extern const VarInfo VARS[NV];
#ifdef HAS_ARRAYS
/* several pairs: the number of scalars of the variable that starts at each index (an FMI 3.0 array's first
 * element: NP; its other elements: 0; any other variable: 1) */
#define VAR_SIZE SB_NAME(VAR_SIZE)
extern const int VAR_SIZE[NV];
#endif

#include MODEL_HEADER /* the model's ModelState, ModelWork, NX and its data tables */

/* The run-time state: what an FMU state saves, restores and serialises (plain data only). It starts
 * with a tag (STATE_MAGIC and the build stamp), so that a state of another FMU or build is refused
 * before anything else of it is read. */
typedef struct {
    char tag[TAG_SIZE];
    int mode;       /* SB_INSTANTIATED ... SB_TERMINATED */
    int interface;  /* SB_COSIMULATION or SB_MODEL_EXCHANGE */
    int event_mode; /* Model Exchange, running: 1 in event mode, 0 in continuous-time mode */
    double time;
    double v[NV];   /* every variable's value by value reference (Integer and Boolean too) */
    ModelState m;
} State;

typedef struct {
    SbLogger logger;
    void *env;
    SbAllocate allocate;
    SbFree release;
    char *name;
    int logging_on;
    int escape_percent; /* the host's logger takes a printf format (FMI 2.0): every '%' is doubled */
    double last_successful_time;
    State st;
    ModelWork w; /* derived from st (caches): rebuilt by model_state_changed */
    /* the call sb_set_values is applying (NULL, 0 otherwise): a model's check of one value may look at the
     * others it sets (the controller of several pairs checks one call's direct gains together) */
    const unsigned int *call_vr;
    const double *call_values;
    size_t call_n;
} Instance;

/* --- the model's hooks (defined by beam.c, controller.c, source.c) ------------------------------ */

#define model_reset SB_NAME(model_reset)
#define model_check_parameter SB_NAME(model_check_parameter)
#define model_parameters_changed SB_NAME(model_parameters_changed)
#define model_initialize SB_NAME(model_initialize)
#define model_step SB_NAME(model_step)
#define model_check_state SB_NAME(model_check_state)
#define model_state_changed SB_NAME(model_state_changed)
#define model_get_x SB_NAME(model_get_x)
#define model_set_x SB_NAME(model_set_x)
#define model_derivatives SB_NAME(model_derivatives)
#define model_nominals SB_NAME(model_nominals)
#define model_time_changed SB_NAME(model_time_changed)
#define model_event SB_NAME(model_event)
#define model_values SB_NAME(model_values)
#define model_partial SB_NAME(model_partial)

/* st.m from st.v (the start values and any parameter set so far); called at instantiation and reset */
void model_reset(Instance *in);
/* 0 if `value` is allowed for parameter `vr` beyond its bounds (checked by the core), else a message */
int model_check_parameter(const Instance *in, unsigned int vr, double value, char *msg, size_t n);
/* parameter `vr` got a new value (already in st.v) */
void model_parameters_changed(Instance *in, unsigned int vr);
/* leaving initialization mode: 0 on success, else a message */
int model_initialize(Instance *in, char *msg, size_t n);
/* one Co-Simulation step (arguments already checked): SB_OK, or SB_DISCARD with a message and the state
 * unchanged */
SbStatus model_step(Instance *in, double t, double h, char *msg, size_t n);
/* 0 if a state to restore is consistent, else a message */
int model_check_state(const Instance *in, const State *s, char *msg, size_t n);
/* st was replaced (restore): rebuild ModelWork and the outputs */
void model_state_changed(Instance *in);

/* Model Exchange: the NX continuous states (NX may be 0) */
void model_get_x(const Instance *in, double *x);
/* 0 if the states `x` were taken (outputs updated), else a message and nothing changed */
int model_set_x(Instance *in, const double *x, char *msg, size_t n);
/* their derivatives at the current time, states and inputs: 0, or a message (a load that is not finite) */
int model_derivatives(const Instance *in, double *dx, char *msg, size_t n);
/* their nominal values */
void model_nominals(double *x);
/* st.time was set (outputs that follow time follow it) */
void model_time_changed(Instance *in);
/* an event at st.time: update the discrete states once; the next time event (*next_defined, *next_time);
 * SB_OK, or SB_DISCARD/SB_ERROR with a message and the state unchanged */
SbStatus model_event(Instance *in, int *next_defined, double *next_time, char *msg, size_t n);
/* brings the values in st.v that are derived on demand (Model Exchange's states and derivatives) up to date */
void model_values(Instance *in);
/* the partial derivative d unknown / d known at the current state (a model with PROVIDES_JACOBIAN 1: the
 * beam's is constant, the model being linear); 0 where one does not depend on the other */
double model_partial(const Instance *in, unsigned int unknown, unsigned int known);

/* --- the core (core.c) ------------------------------------------------------------------------- */

#define sb_log SB_NAME(sb_log)
#define sb_refuse SB_NAME(sb_refuse)
#define sb_num SB_NAME(sb_num)
#define sb_time_tolerance SB_NAME(sb_time_tolerance)
#define sb_instantiate SB_NAME(sb_instantiate)
#define sb_free_instance SB_NAME(sb_free_instance)
#define sb_reset SB_NAME(sb_reset)
#define sb_require SB_NAME(sb_require)
#define sb_set_debug_logging SB_NAME(sb_set_debug_logging)
#define sb_setup SB_NAME(sb_setup)
#define sb_enter_initialization SB_NAME(sb_enter_initialization)
#define sb_exit_initialization SB_NAME(sb_exit_initialization)
#define sb_terminate SB_NAME(sb_terminate)
#define sb_begin_get SB_NAME(sb_begin_get)
#define sb_set_values SB_NAME(sb_set_values)
#define sb_do_step SB_NAME(sb_do_step)
#define sb_get_state SB_NAME(sb_get_state)
#define sb_set_state SB_NAME(sb_set_state)
#define sb_free_state SB_NAME(sb_free_state)
#define sb_serialized_size SB_NAME(sb_serialized_size)
#define sb_serialize SB_NAME(sb_serialize)
#define sb_deserialize SB_NAME(sb_deserialize)
#define sb_set_time SB_NAME(sb_set_time)
#define sb_set_x SB_NAME(sb_set_x)
#define sb_get_x SB_NAME(sb_get_x)
#define sb_get_derivatives SB_NAME(sb_get_derivatives)
#define sb_get_nominals SB_NAME(sb_get_nominals)
#define sb_enter_event_mode SB_NAME(sb_enter_event_mode)
#define sb_enter_continuous_mode SB_NAME(sb_enter_continuous_mode)
#define sb_update_discrete_states SB_NAME(sb_update_discrete_states)
#define sb_completed_integrator_step SB_NAME(sb_completed_integrator_step)
#define sb_directional_derivative SB_NAME(sb_directional_derivative)

#if defined(__GNUC__)
void sb_log(Instance *in, SbStatus status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
#else
void sb_log(Instance *in, SbStatus status, const char *category, const char *fmt, ...);
#endif
/* logs `msg` as a refusal (category by status) and returns `status` */
SbStatus sb_refuse(Instance *in, SbStatus status, const char *msg);
/* the shortest decimal form of v that reads back as v (what Python's repr prints); out: 32 chars */
const char *sb_num(double v, char *out);
/* the tolerance of time comparisons at t for steps of h (TIME_RTOL, STEP_FRACTION) */
double sb_time_tolerance(double t, double h);

/* NULL (logged) if the name, the GUID or the interface is refused, or memory runs out */
Instance *sb_instantiate(const char *name, int interface, const char *guid, SbLogger logger, void *env,
                         SbAllocate allocate, SbFree release, int logging_on, int escape_percent,
                         const char *call);
void sb_free_instance(Instance *in);
void sb_reset(Instance *in);
/* SB_ERROR (logged) unless the instance is in one of the modes of `mask` (bit i: mode i) and, with
 * `interface` >= 0, was made for that interface */
SbStatus sb_require(Instance *in, int mask, int interface, const char *call);
void sb_set_debug_logging(Instance *in, int on);
SbStatus sb_setup(Instance *in, double start_time, const char *call);
SbStatus sb_enter_initialization(Instance *in, const char *call);
SbStatus sb_exit_initialization(Instance *in, const char *call);
SbStatus sb_terminate(Instance *in, const char *call);

/* Variable types in the calls below: R (Real, Float64), B (Boolean), I (any integer: FMI 2.0's Integer,
 * the choices included), J (an integer that is no choice: FMI 3.0's Int32), E (a choice: FMI 3.0's
 * Enumeration, accessed as Int64). */
/* before a get: SB_ERROR (logged) if a value reference is no variable of `type` or an array is NULL;
 * else the values derived on demand are brought up to date (model_values) and st.v may be read */
SbStatus sb_begin_get(Instance *in, const unsigned int vr[], size_t nvr, const void *values, char type,
                       const char *call);
/* sets each value that may be set now (the others are refused, logged: each is independent) */
SbStatus sb_set_values(Instance *in, const unsigned int vr[], size_t nvr, const double *values, char type,
                       const char *call);

/* Co-Simulation: one step (all checks, then model_step) */
SbStatus sb_do_step(Instance *in, double t, double h, const char *call);

/* FMU states; `call` names the FMI function in messages */
SbStatus sb_get_state(Instance *in, void **state, const char *call);
SbStatus sb_set_state(Instance *in, const void *state, const char *call);
SbStatus sb_free_state(Instance *in, void **state, const char *call);
SbStatus sb_serialized_size(Instance *in, const void *state, size_t *size, const char *call);
SbStatus sb_serialize(Instance *in, const void *state, unsigned char *out, size_t size, const char *call);
SbStatus sb_deserialize(Instance *in, const unsigned char *data, size_t size, void **state, const char *call);

/* Model Exchange */
SbStatus sb_set_time(Instance *in, double t, const char *call);
SbStatus sb_set_x(Instance *in, const double x[], size_t nx, const char *call);
SbStatus sb_get_x(Instance *in, double x[], size_t nx, const char *call);
SbStatus sb_get_derivatives(Instance *in, double dx[], size_t nx, const char *call);
SbStatus sb_get_nominals(Instance *in, double x[], size_t nx, const char *call);
SbStatus sb_enter_event_mode(Instance *in, const char *call);
SbStatus sb_enter_continuous_mode(Instance *in, const char *call);
SbStatus sb_update_discrete_states(Instance *in, int *need_more, int *terminate, int *next_defined,
                                   double *next_time, const char *call);
SbStatus sb_completed_integrator_step(Instance *in, int *enter_event_mode, int *terminate, const char *call);

/* the directional derivative sensitivity = J seed of the unknowns by the knowns (value references of Real
 * variables); SB_ERROR (logged) for a model without PROVIDES_JACOBIAN or a bad argument */
SbStatus sb_directional_derivative(Instance *in, const unsigned int unknowns[], size_t n_unknowns,
                                   const unsigned int knowns[], size_t n_knowns, const double seed[],
                                   double sensitivity[], const char *call);

#endif
