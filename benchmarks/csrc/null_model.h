/* The null model's types (benchmarks/csrc/null_model.c). */
#ifndef NULL_MODEL_H
#define NULL_MODEL_H

/* as many continuous states as the FMU it replaces (-DNULL_NX=...), for Model Exchange's floor */
#ifndef NULL_NX
#define NULL_NX 0
#endif
#define NX NULL_NX
#define PROVIDES_JACOBIAN 0

typedef struct {
    double x[NX > 0 ? NX : 1];
} ModelState;

typedef struct {
    int unused;
} ModelWork;

#endif
