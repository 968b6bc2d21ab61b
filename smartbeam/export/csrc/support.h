/* smartbeam standalone Support FMU: the model's types (see support.c). */
#ifndef SMARTBEAM_SUPPORT_H
#define SMARTBEAM_SUPPORT_H

/* directional derivatives: not provided */
#define PROVIDES_JACOBIAN 0
/* Model Exchange's continuous states: [z; z'], the support's displacement from the ground and its velocity */
#define NX 2
/* made on demand by model_values: the acceleration follows the inputs directly */
#define DERIVED_OUTPUT(vr) ((vr) == VR_acceleration)

typedef struct {
    double z[2]; /* [z; z'] */
} ModelState;

typedef struct {
    double h;                  /* step size of the coefficients below (0: none) */
    double e00, e10, v00, v10; /* the step's 2x2 map of [z; z'] */
    double g0[3], g1[3];       /* and of the held inputs [drive_force, beam_force, ground_acceleration] */
} ModelWork;

#endif
