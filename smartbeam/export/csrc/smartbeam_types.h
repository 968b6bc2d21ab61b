/* smartbeam standalone FMUs: the types every layer and model shares (hand-written; no FMI header needed).
 *
 * The FMUs' C is laid out as modelica/Reference-FMUs does it:
 *   smartbeam_types.h   these types (variables' metadata, designs, statuses, modes)
 *   model.h             the model contract: the instance, the model's hooks, the shared core's functions
 *   core.c              instance, values, states, serialisation, logging, step checks (any FMI standard)
 *   fmi2.c              the FMI 2.0 layer (Co-Simulation and Model Exchange) over the core
 *   beam.c / controller.c / source.c (+ .h)   one small model file per block, implementing the hooks
 *   model_data.h / model_data.c   generated per build: the numbers only (sizes, names, tables)
 * Every file but the layer is free of FMI types, so another standard's layer reuses them.
 */
#ifndef SMARTBEAM_TYPES_H
#define SMARTBEAM_TYPES_H

#include <stddef.h>

/* Statuses of the core and the models, in the order (and with the values) of fmi2Status and fmi3Status. */
typedef enum { SB_OK = 0, SB_WARNING = 1, SB_DISCARD = 2, SB_ERROR = 3, SB_FATAL = 4 } SbStatus;

/* The instance's modes. SB_RUNNING is Co-Simulation's step mode, and Model Exchange's event and
 * continuous-time modes (which of the two: Instance.st.event_mode). */
enum { SB_INSTANTIATED = 0, SB_INITIALIZATION = 1, SB_RUNNING = 2, SB_TERMINATED = 3 };

/* The interface an instance was made for. */
enum { SB_COSIMULATION = 0, SB_MODEL_EXCHANGE = 1 };

/* Communication points are compared with tolerance min(TIME_RTOL max(1, |t|), STEP_FRACTION h)
 * (as the Python FMUs do). */
#define TIME_RTOL 1e-9
#define STEP_FRACTION 1e-3
/* Longest communication step and largest |time| [s]. */
#define STEP_MAX 1e9
/* Layout version of a serialised FMU state. */
#define STATE_FORMAT 2u
#define STATE_MAGIC "smartbeam-state"
#define TAG_SIZE 48

/* One model variable (value reference = position in the model's VARS table). */
typedef struct {
    const char *name;
    char type;        /* R(eal), I(nteger: also the choices), B(oolean) */
    char causality;   /* p(arameter), i(nput), o(utput), c(alculated parameter), l(ocal: Model Exchange's
                       * states and derivatives) */
    char variability; /* f(ixed), t(unable), c(ontinuous), d(iscrete) */
    int structural;   /* fixed to its start value by this build */
    double start, min, max;
    const char *unit, *items, *bound_reason;
} VarInfo;

/* One designed compensator of the controller (see controller.h). */
typedef struct {
    int r;
    const double *W, *A_u, *F, *K, *XL_u, *XL_s, *XG_s;
    double sup_u, sup_s, kn; /* sup_j ||A^j|| of each regime (< 0: not certifiable) and ||K|| */
    int stable;              /* its closed loop with the full plant is stable */
    double max_pole;         /* the largest closed-loop pole modulus with the full plant (< 0: no design could be
                              * made for this beam: never run) */
#if defined(NP) && NP > 1
    /* several pairs: per mask of unsaturated channels (bit k: channel k free), the regime's A (r x r),
     * (I - A)^-1 L and (I - A)^-1 G (r x NP), sup_j ||A^j|| (< 0: not certifiable); ||K_k|| per channel */
    const double *A_m, *XL_m, *XG_m, *sup_m, *kn_m;
#endif
} Design;

/* How the core reaches the host (set by the FMI layer). */
typedef void (*SbLogger)(void *env, const char *instance, SbStatus status, const char *category,
                         const char *message);
typedef void *(*SbAllocate)(size_t n, size_t size);
typedef void (*SbFree)(void *p);

#endif
