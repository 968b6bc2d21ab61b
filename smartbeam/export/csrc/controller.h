/* smartbeam standalone AvcController FMU: the model's types and data (see controller.c). */
#ifndef SMARTBEAM_CONTROLLER_H
#define SMARTBEAM_CONTROLLER_H

/* directional derivatives: not provided */
#define PROVIDES_JACOBIAN 0
#define NX 0 /* Model Exchange: a sampled system, no continuous states (its samples are time events) */

typedef struct {
    int law;          /* 0: none yet, 1: a designed compensator (DESIGNS[method][kind]), 2: direct feedback */
    int method;       /* 0: balanced, 1: modal */
    int kind;         /* 0: pole_placement, 1: lqg, 2: ppf */
    int cur;          /* which buffer holds z */
    double z[2][RMAX + 2]; /* [x_hat; u; y] */
    double u;         /* the saturated command of the current sample */
    double last_u;    /* the command applied over the last sample of the last step */
    int on_grid;      /* the current time is a sample instant */
    double next_sample; /* Model Exchange: the index k of the next sample instant k T */
} ModelState;

typedef struct {
    double P[RMAX * RMAX], Q[RMAX * RMAX]; /* matrix powers for the closed-form jump */
    double x[RMAX], y[RMAX];
} ModelWork;

/* the build's designs (model_data.c) */
#define DESIGNS SB_NAME(DESIGNS)
#define REDUCTION_METHOD_NAMES SB_NAME(REDUCTION_METHOD_NAMES)
#define CONTROL_LAW_NAMES SB_NAME(CONTROL_LAW_NAMES)
#define DROPPED_LOW_MODES SB_NAME(DROPPED_LOW_MODES)
/* [reduction_method - 1][control_law - 1] */
extern const Design DESIGNS[NMETHODS][NLAWS];
/* the choices' item names, in the order of their values 1, 2, ... */
extern const char *const REDUCTION_METHOD_NAMES[NMETHODS];
extern const char *const CONTROL_LAW_NAMES[NCHOICES];
/* per reduction_method: the modes below the highest kept that its design model drops */
extern const char *const DROPPED_LOW_MODES[NMETHODS];

#endif
