/* smartbeam standalone SmartBeam FMU: the model's types and data (see beam.c). */
#ifndef SMARTBEAM_BEAM_H
#define SMARTBEAM_BEAM_H

/* directional derivatives: the linear model's Jacobian (model_partial) */
#define PROVIDES_JACOBIAN 1
/* Model Exchange's continuous states: [eta; eta'], the modal displacements and velocities */
#define NX (2 * NM)

typedef struct {
    int cur;              /* which buffer holds the state */
    double s[2][2 * NM];  /* modal state [eta; eta'], double-buffered: a refused step changes nothing */
} ModelState;

typedef struct {
    double h;           /* step size of the coefficients below (0: none) */
    double alpha, beta; /* damping they were computed for */
    double c[NM];       /* modal damping */
    double p11[NM], g[NM], dg[NM], G[NM];
} ModelWork;

/* the build's modal data (model_data.c) */
#define W2 SB_NAME(W2)
#define B_ACT SB_NAME(B_ACT)
#define B_TIP SB_NAME(B_TIP)
#define C_SENSOR SB_NAME(C_SENSOR)
#define C_TIP SB_NAME(C_TIP)
#define ETA0 SB_NAME(ETA0)
#define NOMINAL SB_NAME(NOMINAL)
extern const double W2[NM];       /* omega_i^2 of the mass-normalised modes [1/s^2] */
extern const double B_ACT[NM];    /* modal load per volt of actuator voltage */
extern const double B_TIP[NM];    /* modal load per newton of tip force */
extern const double C_SENSOR[NM]; /* sensor voltage per unit modal velocity */
extern const double C_TIP[NM];    /* tip displacement per unit modal displacement */
extern const double ETA0[NM];     /* the initial (static tip-load) shape per metre of tip displacement */
extern const double NOMINAL[NX];  /* Model Exchange: the states' nominal values */

#endif
