/* TransportDelay algorithm (no FMI): a FIFO of n = D / h samples, y(t) = u(t - D). The C
 * twin of bilateral.plants.delay (delay_samples, TransportDelay) and of the TransportDelay
 * FMU's step rule (plants/bilateral_transport_delay.py). */
#ifndef BILATERAL_TRANSPORT_DELAY_H
#define BILATERAL_TRANSPORT_DELAY_H

#include <stddef.h>

typedef struct {
    double D;       /* delay, s, >= 0 */
    double h;       /* step, s, > 0 (the FMU's communication step, latched at the first doStep) */
    double initial; /* output before n samples have entered */
} bld_Config;

typedef struct {
    double u; /* the sample entering at this step */
} bld_Inputs;

typedef struct {
    double out; /* the sample that left: u(k - n) (TransportDelay.step's return; u(k) if n = 0) */
    double y;   /* the oldest sample kept after the step: u(k + 1 - n), the FMU's y(t_{k+1}) */
} bld_Outputs;

/* n = D / h as a whole number (delay_samples): 0 and n set, or non-zero with the reason
 * ("delay 0.003 s is not a multiple of the step 0.002 s", ...). */
int bld_samples(double D, double h, long *n, char *why, size_t why_len);

/* The FMU's rules with the pythonfmu face's reasons: D <= 0 refused (check_parameters, also at
 * initialization: pass h = 0 to check only this), then D must be n >= 1 whole steps h (check_step,
 * at the first doStep). */
int bld_check_fmu(double D, double h, char *why, size_t why_len);

/* Bytes of the state block: a header and n doubles. 0 if cfg is invalid. */
size_t bld_state_size(const bld_Config *cfg);

/* Validate cfg (bld_samples) and fill the FIFO with cfg->initial. n = 0 passes through. */
int bld_init(void *state, const bld_Config *cfg, char *why, size_t why_len);

/* u enters, the oldest sample leaves (out->out); out->y is the sample the next step returns
 * (NaN for n = 0, as TransportDelay.peek). */
int bld_step(void *state, const bld_Inputs *in, bld_Outputs *out, char *why, size_t why_len);

/* The oldest sample (the FMU's y); NaN if n = 0. */
double bld_peek(const void *state);

/* n of this instance. */
long bld_n(const void *state);

/* 0 if `size` bytes at `state` are a state block bld_step can run for the delay D and the step h
 * (n = D / h samples, the head inside the buffer, the size n samples); else 1 and the reason. For
 * a restored or deserialized state. */
int bld_state_check(const void *state, size_t size, double D, double h, char *why, size_t why_len);

#endif
