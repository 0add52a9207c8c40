/* The compiled step loop of the fixed-step master (bilateral.cosim.compiled): a chunk of
 * co-simulation steps of FMI 2.0 co-simulation FMUs, called through the function pointers of the
 * libraries the master loaded.
 *
 * What a step does is a program of operations made once per run from the run's plan (Python:
 * bilateral/cosim/compiled.py): per component, in the order the coupling asks for (Gauss-Seidel:
 * set, doStep, get per component; Jacobi: set and doStep of every component, then every get), a
 * batched fmi2Set<Type> of its connected inputs from the value table, fmi2DoStep(t, h), a batched
 * fmi2Get<Type> of its slots into the value table.  After the step the values are copied into the
 * row buffer and the `status` slots checked.  The same calls, in the same order, with the same
 * arguments as the generated Python loop (bilateral/cosim/codegen.py): the same bits.
 *
 * No globals: everything a call needs is in its arguments.  This engine knows nothing of the
 * application, nor of any model. */
#ifndef BL_COSIM_ENGINE_H
#define BL_COSIM_ENGINE_H

#include <stddef.h>

#if defined(_WIN32)
#define BL_COSIM_EXPORT __declspec(dllexport)
#else
#define BL_COSIM_EXPORT __attribute__((visibility("default")))
#endif

/* the fmi2 entry points the engine calls (fmi2Component is void *; fmi2Boolean is int) */
typedef int (*BLSetReal)(void *, const unsigned *, size_t, const double *);
typedef int (*BLSetInt)(void *, const unsigned *, size_t, const int *);
typedef int (*BLGetReal)(void *, const unsigned *, size_t, double *);
typedef int (*BLGetInt)(void *, const unsigned *, size_t, int *);
typedef int (*BLDoStep)(void *, double, double, int);

/* what an operation calls; the index is also what a refusal reports (BLStop.what) */
enum {
    BL_SET_REAL, BL_SET_INTEGER, BL_SET_BOOLEAN, BL_GET_REAL, BL_GET_INTEGER, BL_GET_BOOLEAN, BL_DO_STEP,
    BL_STATUS /* a non-zero status slot (not an operation) */
};

/* one FMI call of a step */
typedef struct {
    int kind;              /* BL_SET_* / BL_GET_* / BL_DO_STEP */
    int component;         /* the component's index in the system (reported on a refusal) */
    void *instance;        /* its fmi2Component */
    void *fn;              /* the entry point (BLSetReal, BLSetInt, BLGetReal, BLGetInt or BLDoStep) */
    size_t n;              /* values set or got */
    const unsigned *vr;    /* their value references */
    const int *src;        /* set: each value's slot in V (Real) or VI (Integer, Boolean) */
    const double *factor;  /* set Real: NULL, or per value u = v * factor + offset where transformed */
    const double *offset;
    const unsigned char *transformed;
    double *rbuf;          /* set Real: n doubles of scratch */
    int *ibuf;             /* set Integer/Boolean: n ints of scratch */
    size_t first;          /* get: the first of n consecutive slots in V (Real) or VI (Integer, Boolean) */
} BLOp;

typedef struct {
    const BLOp *ops;
    size_t nops;
    double *V;             /* the current values: Reals */
    size_t nV;
    int *VI;               /* Integers and Booleans */
    size_t nVI;
    double *R;             /* the row buffer: row j at R + j * nV (C order), rows of VI in RI */
    int *RI;
    const size_t *status_slot;  /* the `status` outputs: slot in VI, and component index */
    const int *status_component;
    size_t nstatus;
    long long *op_ns;      /* NULL, or nops + 1 accumulators: ns spent in each operation, then recording */
} BLLoop;

/* why a chunk ended early: the step k, the component, what (BL_*), the status (or the status value) */
typedef struct {
    long long k;
    int component, what, status;
} BLStop;

/* Steps k0 .. k1 - 1 from t = t0 + k h; row k + 1 (after step k) recorded at buffer row k - b.
 * Returns 0 when every step was done, 1 when a call returned more than fmi2Warning (the step did
 * not complete, its row is not recorded: stop->k = k) or a status slot became non-zero (its row
 * is recorded: stop->k = k + 1). */
BL_COSIM_EXPORT int bl_cosim_run(const BLLoop *loop, long long k0, long long k1, double t0, double h, long long b,
                                 BLStop *stop);

/* the version of the structures above (the Python side checks it) */
BL_COSIM_EXPORT int bl_cosim_abi(void);
/* the digest of the sources and flags it was built from (bilateral/cosim/engine/build.py) */
BL_COSIM_EXPORT const char *bl_cosim_source_digest(void);

#endif
