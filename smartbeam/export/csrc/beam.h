/* smartbeam standalone SmartBeam FMU: the model's types and data (see beam.c). */
#ifndef SMARTBEAM_BEAM_H
#define SMARTBEAM_BEAM_H

/* directional derivatives: the linear model's Jacobian (model_partial) */
#define PROVIDES_JACOBIAN 1
/* Model Exchange's continuous states: [eta; eta'], the modal displacements and velocities */
#define NX (2 * NM)
/* values made on demand by model_values: the loads on the support (they follow the inputs directly) and the
 * mass the support carries directly (never read from a restored state) */
#define DERIVED_OUTPUT(vr) ((vr) == VR_clamp_force || (vr) == VR_clamp_moment || (vr) == VR_clamp_force_dynamic \
                            || (vr) == VR_clamp_mass)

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
#define B_BASE SB_NAME(B_BASE)
#define L_FORCE SB_NAME(L_FORCE)
#define L_MOMENT SB_NAME(L_MOMENT)
#define D_CLAMP SB_NAME(D_CLAMP)
#define C_SENSOR SB_NAME(C_SENSOR)
#define C_TIP SB_NAME(C_TIP)
#define ETA0 SB_NAME(ETA0)
#define NOMINAL SB_NAME(NOMINAL)
extern const double W2[NM];       /* omega_i^2 of the mass-normalised modes [1/s^2] */
extern const double B_ACT[NP * NM]; /* modal load per volt of actuator voltage (one row of NM per pair) */
extern const double B_TIP[NM];    /* modal load per newton of tip force */
extern const double B_BASE[NM];   /* modal load per m/s^2 of base acceleration (-l_i) */
extern const double L_FORCE[NM];  /* each mode's share l_i of the transverse momentum [kg^0.5] */
extern const double L_MOMENT[NM]; /* and k_i of the angular momentum about the clamp */
extern const double D_CLAMP[2 * (NP + 2)]; /* the loads' feedthrough: rows force, moment; columns V_a (per pair),
                                              F_tip, a_b */
extern const double C_SENSOR[NP * NM]; /* sensor voltage per unit modal velocity (one row of NM per pair) */
extern const double C_TIP[NM];    /* tip displacement per unit modal displacement */
extern const double ETA0[NM];     /* the initial (static tip-load) shape per metre of tip displacement */
extern const double NOMINAL[NX];  /* Model Exchange: the states' nominal values */

#endif
