/* NoopController: the BilateralController's inputs and two outputs, nothing computed -- the floor
 * of the benchmarks (what a native FMU costs the host per call). */
#include <stdio.h>

#include "NoopController_variables.h"

static size_t state_size(const double *v, double h) {
    (void)v, (void)h;
    return 0;
}

static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {
    (void)inst, (void)state, (void)t0, (void)why, (void)why_len;
    v[VR_u_s] = v[VR_u_I] = 0.0;
    return 0;
}

static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {
    (void)inst, (void)state, (void)v, (void)t, (void)h, (void)why, (void)why_len;
    return 0;
}

const BLModel BL_MODEL_SYMBOL = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, VR_dt, NULL, 0,
                          NULL, state_size, setup, NULL, NULL, step, NULL, NULL};
