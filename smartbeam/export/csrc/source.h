/* smartbeam standalone TipForce and BaseExcitation FMUs: the model's types (see source.c). */
#ifndef SMARTBEAM_SOURCE_H
#define SMARTBEAM_SOURCE_H

/* directional derivatives: not provided */
#define PROVIDES_JACOBIAN 0
#define NX 0 /* Model Exchange: a function of time, no continuous states (its window edges are time events) */

typedef struct {
    double ts, h, n; /* Co-Simulation: the points are ts + n h over steps of one size h (h = 0: none yet) */
    int phase;       /* Model Exchange: 0 before the window, 1 in it, 2 after; changed at its edges' events only */
} ModelState;

#define NOISE_LINES 64 /* smartbeam.runtime.source.NOISE_LINES */

typedef struct {
    double seed;                /* the seed the phases were made for (-1: none yet) */
    double phase[NOISE_LINES];  /* the noise's phases (splitmix64 of the seed) */
} ModelWork;

#endif
