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
    double z[2][RMAX + 2 * NP]; /* [x_hat; u; y] (a command and a measurement per pair) */
    double u[NP];     /* the saturated command of the current sample (per pair) */
    double last_u[NP]; /* the command applied over the last sample of the last step */
    int on_grid;      /* the current time is a sample instant */
    double next_sample; /* Model Exchange: the index k of the next sample instant k T */
} ModelState;

typedef struct {
    double P[RMAX * RMAX], Q[RMAX * RMAX]; /* matrix powers for the closed-form jump */
    double x[RMAX], y[RMAX];
#if NP > 1
#define DIRECT_GRID 2048 /* the uniform part of direct_loop_stable's frequency grid over [0, pi] */
    double theta[DIRECT_GRID + 1 + 19 * NM]; /* its grid: uniform, and 19 points about every mode's resonance */
#endif
} ModelWork;

#if NP > 1
/* several pairs: the full plant sampled at the sample period, for direct_loop_stable (model_data.c) */
#define PHI11 SB_NAME(PHI11)
#define PHI12 SB_NAME(PHI12)
#define PHI21 SB_NAME(PHI21)
#define PHI22 SB_NAME(PHI22)
#define GAM_D SB_NAME(GAM_D)
#define GAM_V SB_NAME(GAM_V)
#define CS SB_NAME(CS)
extern const double PHI11[NM], PHI12[NM], PHI21[NM], PHI22[NM]; /* each mode's exact ZOH block */
extern const double GAM_D[NP * NM], GAM_V[NP * NM]; /* its held response to each actuator (row per pair) */
extern const double CS[NP * NM];                    /* each sensor's row on the modal velocities */
#endif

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
