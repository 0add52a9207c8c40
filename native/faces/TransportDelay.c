/* TransportDelay FMU, native edition: the thin face over the delay algorithm
 * (native/models/plants), with the pythonfmu face's semantics (plants/bilateral_transport_delay.py):
 * a FIFO of n = D / h samples built at the first doStep, when h is known (the step is latched and
 * must stay constant); within doStep(t_k, h) u(t_k) enters and y(t_{k+1}) = u(t_{k+1} - D); y =
 * initial before the first D. */
#include <stdio.h>
#include <string.h>

#include "TransportDelay_variables.h"
#include "transport_delay.h"

static bld_Config config_of(const double *v, double h) {
    bld_Config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.D = v[VR_D];
    cfg.h = h;
    cfg.initial = v[VR_initial];
    return cfg;
}

static int check(const double *v, char *why, size_t why_len) { return bld_check_fmu(v[VR_D], 0.0, why, why_len); }

static size_t state_size(const double *v, double h) {
    bld_Config cfg = config_of(v, h);
    return h > 0.0 ? bld_state_size(&cfg) : 0; /* nothing before the first doStep */
}

static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {
    (void)inst, (void)state, (void)t0, (void)why, (void)why_len;
    v[VR_y] = v[VR_initial];
    return 0;
}

static int check_step(BLInstance *inst, const double *v, double h, char *why, size_t why_len) {
    (void)inst;
    return bld_check_fmu(v[VR_D], h, why, why_len);
}

static int begin(BLInstance *inst, void *state, double *v, double h, char *why, size_t why_len) {
    bld_Config cfg = config_of(v, h);
    (void)inst;
    return bld_init(state, &cfg, why, why_len);
}

static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {
    bld_Inputs in;
    bld_Outputs out;
    (void)inst, (void)t, (void)h;
    in.u = v[VR_u];
    if (bld_step(state, &in, &out, why, why_len) != 0) return 1;
    v[VR_y] = out.y; /* u(t_{k+1} - D) */
    return 0;
}

/* a restored state: nothing before the first doStep; then the FIFO of D / h samples */
static int validate(const double *v, const void *state, size_t size, double h, char *why, size_t why_len) {
    if (h == 0.0) {
        if (size == 0) return 0;
        snprintf(why, why_len, "it holds samples before the first doStep");
        return 1;
    }
    return bld_state_check(state, size, v[VR_D], h, why, why_len);
}

const BLModel BL_MODEL_SYMBOL = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, -1, NULL, 1,
                          check, state_size, setup, check_step, begin, step, NULL, validate};
