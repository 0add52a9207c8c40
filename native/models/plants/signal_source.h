/* SignalSource algorithm (no FMI): constant, step, sine or ramp, y(t) and y_next = y(t + h)
 * on the counted time grid t0 + n h. The C twin of bilateral.plants.signals.Signal and of the
 * SignalSource FMU's clock (plants/bilateral_signal_source.py). */
#ifndef BILATERAL_SIGNAL_SOURCE_H
#define BILATERAL_SIGNAL_SOURCE_H

#include <stddef.h>

enum { BLS_CONSTANT = 1, BLS_STEP = 2, BLS_SINE = 3, BLS_RAMP = 4 }; /* the FMU's "kind" */

typedef struct {
    int    kind;       /* BLS_CONSTANT .. BLS_RAMP */
    double amplitude;  /* step height, sine amplitude or ramp slope (per s) */
    double frequency;  /* sine frequency, Hz, >= 0 */
    double phase;      /* sine phase, rad */
    double offset;     /* value before start_time */
    double start_time; /* step time / start of the sine or ramp, s */
    double preview_h;  /* h of y_next before the first step (the face resolves preview_step or
                          the DefaultExperiment step), > 0 */
} bls_Config;

typedef struct {
    double y;      /* value(t0 + n h) */
    double y_next; /* value(t0 + (n + 1) h) */
} bls_Outputs;

/* The tunable parameters, for bls_retune. */
typedef enum {
    BLS_KIND, BLS_AMPLITUDE, BLS_FREQUENCY, BLS_PHASE, BLS_OFFSET, BLS_START_TIME
} bls_Param;

/* Signal.validate: 0 or non-zero with the reason. */
int bls_validate(const bls_Config *cfg, char *why, size_t why_len);

/* Signal.value(t): a pure function. */
double bls_value(const bls_Config *cfg, double t);

size_t bls_state_size(const bls_Config *cfg);

/* Validate, start the clock at t_start (t0 = t_start, n = 0, h = preview_h), outputs at t_start. */
int bls_init(void *state, const bls_Config *cfg, double t_start, char *why, size_t why_len);

/* The step from communication point t by h: a new h (|h - h_prev| > 1e-12 h_prev) starts a new
 * run (t0 = t, n = 0); then n += 1 and the outputs at t0 + n h. */
int bls_step(void *state, double t, double h, bls_Outputs *out, char *why, size_t why_len);

/* Change one tunable parameter; the clock is kept. Refused (state unchanged) if the signal
 * would be invalid. kind takes the values 1..4 as a double. */
int bls_retune(void *state, bls_Param which, double value, char *why, size_t why_len);

/* The outputs at the current point (no state change). */
void bls_outputs(const void *state, bls_Outputs *out);

/* 0 if `size` bytes at `state` are a state block of this library for the resolved preview step
 * preview_h (the config valid, its clock finite); else 1 and the reason. For a restored state. */
int bls_state_check(const void *state, size_t size, double preview_h, char *why, size_t why_len);

#endif
