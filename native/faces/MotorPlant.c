/* MotorPlant FMU, native edition: the thin face over the motor algorithm (native/models/plants),
 * with the pythonfmu face's semantics (plants/bilateral_motor_plant.py): u and d held over the
 * step, the outputs at a communication point are the state there (no direct feedthrough), each
 * noisy measurement drawn once per communication point from its own seeded stream; in the
 * printed-discrete model the step must equal dt. */
#include <string.h>

#include "MotorPlant_variables.h"
#include "motor_plant.h"

static void config_of(const double *v, blm_Config *cfg) {
    memset(cfg, 0, sizeof *cfg);
#define SCALAR(name, vr) cfg->name = v[vr];
#define ELEMENT(base, k, vr) cfg->base[k] = v[vr];
    BL_PARAMETERS(SCALAR, ELEMENT)
#undef SCALAR
#undef ELEMENT
}

static void put_outputs(const void *state, double *v) {
    blm_Outputs out;
    blm_outputs(state, &out);
#define SCALAR(name, vr) v[vr] = out.name;
    BL_OUTPUTS(SCALAR, SCALAR)
#undef SCALAR
}

static size_t state_size(const double *v, double h) {
    blm_Config cfg;
    (void)h;
    config_of(v, &cfg);
    return blm_state_size(&cfg);
}

static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {
    blm_Config cfg;
    (void)inst, (void)t0;
    config_of(v, &cfg);
    if (blm_init(state, &cfg, why, why_len) != 0) return 1;
    put_outputs(state, v);
    return 0;
}

static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {
    blm_Inputs in;
    blm_Outputs out;
    (void)inst, (void)t;
#define SCALAR(name, vr) in.name = v[vr];
    BL_INPUTS(SCALAR, SCALAR)
#undef SCALAR
    if (blm_step(state, &in, h, &out, why, why_len) != 0) return 1;
    put_outputs(state, v);
    return 0;
}

/* the step is fixed (= dt) only in the printed-discrete model (the face's fixed_step()) */
static int fixed_step(const double *v, double *h) {
    if ((int)v[VR_model] != BL_MotorModel_printed_discrete) return 0;
    *h = v[VR_dt];
    return 1;
}

static int validate(const double *v, const void *state, size_t size, double h, char *why, size_t why_len) {
    blm_Config cfg;
    (void)h;
    config_of(v, &cfg);
    return blm_state_check(state, size, &cfg, why, why_len);
}

const BLModel BL_MODEL_SYMBOL = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, VR_dt, fixed_step, 0,
                          NULL, state_size, setup, NULL, NULL, step, NULL, validate};
