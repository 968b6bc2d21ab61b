/* The null model's types (benchmarks/csrc/null_model.c). */
#ifndef NULL_MODEL_H
#define NULL_MODEL_H

#define NX 0

typedef struct {
    int unused;
} ModelState;

typedef struct {
    int unused;
} ModelWork;

#endif
