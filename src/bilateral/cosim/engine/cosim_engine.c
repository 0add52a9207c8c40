/* The compiled step loop of the fixed-step master: see cosim_engine.h.  C99, no globals. */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#endif
#include <string.h>

#include "cosim_engine.h"

#define BL_COSIM_ABI 1

#if defined(_WIN32)
#include <windows.h>
static long long now_ns(void) {
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (long long)((double)c.QuadPart * 1e9 / (double)f.QuadPart);
}
#else
#include <time.h>
static long long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}
#endif

#ifndef BL_COSIM_DIGEST
#define BL_COSIM_DIGEST "unknown"
#endif

int bl_cosim_abi(void) { return BL_COSIM_ABI; }
const char *bl_cosim_source_digest(void) { return BL_COSIM_DIGEST; }

/* one operation; returns the FMI status */
static int call(const BLOp *op, double *V, int *VI, double t, double h) {
    size_t j;
    switch (op->kind) {
    case BL_SET_REAL:
        for (j = 0; j < op->n; j++) {
            double v = V[op->src[j]];
            /* two roundings, as Python's v * factor + offset (built with -ffp-contract=off: no FMA) */
            op->rbuf[j] = op->transformed && op->transformed[j] ? v * op->factor[j] + op->offset[j] : v;
        }
        return ((BLSetReal)op->fn)(op->instance, op->vr, op->n, op->rbuf);
    case BL_SET_INTEGER:
    case BL_SET_BOOLEAN:
        for (j = 0; j < op->n; j++) op->ibuf[j] = VI[op->src[j]];
        return ((BLSetInt)op->fn)(op->instance, op->vr, op->n, op->ibuf);
    case BL_GET_REAL:
        return ((BLGetReal)op->fn)(op->instance, op->vr, op->n, V + op->first);
    case BL_GET_INTEGER:
    case BL_GET_BOOLEAN:
        return ((BLGetInt)op->fn)(op->instance, op->vr, op->n, VI + op->first);
    case BL_DO_STEP:
        return ((BLDoStep)op->fn)(op->instance, t, h, 1);
    default:
        return 3; /* fmi2Error: an operation this engine does not know (never made by the Python side) */
    }
}

static void record(const BLLoop *L, long long row) {
    if (L->nV) memcpy(L->R + (size_t)row * L->nV, L->V, L->nV * sizeof(double));
    if (L->nVI) memcpy(L->RI + (size_t)row * L->nVI, L->VI, L->nVI * sizeof(int));
}

int bl_cosim_run(const BLLoop *L, long long k0, long long k1, double t0, double h, long long b, BLStop *stop) {
    long long k;
    size_t i;
    for (k = k0; k < k1; k++) {
        double t = t0 + (double)k * h; /* as the Python loops: t0 + k * h */
        for (i = 0; i < L->nops; i++) {
            const BLOp *op = &L->ops[i];
            long long tic = L->op_ns ? now_ns() : 0;
            int s = call(op, L->V, L->VI, t, h);
            if (L->op_ns) L->op_ns[i] += now_ns() - tic;
            if (s > 1) { /* above fmi2Warning: the step stops here */
                stop->k = k;
                stop->component = op->component;
                stop->what = op->kind;
                stop->status = s;
                return 1;
            }
        }
        if (L->op_ns) {
            long long tic = now_ns();
            record(L, k - b);
            L->op_ns[L->nops] += now_ns() - tic;
        } else {
            record(L, k - b);
        }
        for (i = 0; i < L->nstatus; i++) {
            int v = L->VI[L->status_slot[i]];
            if (v) {
                stop->k = k + 1;
                stop->component = L->status_component[i];
                stop->what = BL_STATUS;
                stop->status = v;
                return 1;
            }
        }
    }
    stop->k = k1;
    stop->component = -1;
    stop->what = -1;
    stop->status = 0;
    return 0;
}
