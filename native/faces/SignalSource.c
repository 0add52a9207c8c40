/* SignalSource FMU, native edition: the thin face over the signal algorithm
 * (native/models/plants), with the pythonfmu face's semantics (plants/bilateral_signal_source.py):
 * y = value(t) and y_next = value(t + h) on the counted grid t0 + n h, h the last step (before the
 * first: preview_step, or the DefaultExperiment step when 0); the signal parameters are tunable,
 * effective at the next step. */
#include <string.h>

#include "SignalSource_variables.h"
#include "signal_source.h"

static bls_Config config_of(const double *v) {
    bls_Config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.kind = (int)v[VR_kind];
    cfg.amplitude = v[VR_amplitude];
    cfg.frequency = v[VR_frequency];
    cfg.phase = v[VR_phase];
    cfg.offset = v[VR_offset];
    cfg.start_time = v[VR_start_time];
    cfg.preview_h = v[VR_preview_step] != 0.0 ? v[VR_preview_step] : BL_DEFAULT_STEP;
    return cfg;
}

static void put_outputs(const void *state, double *v) {
    bls_Outputs out;
    bls_outputs(state, &out);
    v[VR_y] = out.y;
    v[VR_y_next] = out.y_next;
}

static size_t state_size(const double *v, double h) {
    bls_Config cfg = config_of(v);
    (void)h;
    return bls_state_size(&cfg);
}

static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {
    bls_Config cfg = config_of(v);
    (void)inst;
    if (bls_init(state, &cfg, t0, why, why_len) != 0) return 1;
    put_outputs(state, v);
    return 0;
}

static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {
    bls_Outputs out;
    (void)inst;
    if (bls_step(state, t, h, &out, why, why_len) != 0) return 1; /* (its y is the last step's y_next) */
    v[VR_y] = out.y;
    v[VR_y_next] = out.y_next;
    return 0;
}

static int retune(BLInstance *inst, void *state, double *v, const unsigned char *changed, char *why,
                  size_t why_len) {
    static const struct { unsigned vr; bls_Param which; } TUNABLE[] = {
        {VR_amplitude, BLS_AMPLITUDE}, {VR_frequency, BLS_FREQUENCY}, {VR_kind, BLS_KIND},
        {VR_offset, BLS_OFFSET}, {VR_phase, BLS_PHASE}, {VR_start_time, BLS_START_TIME}}; /* by name */
    (void)inst;
    for (size_t i = 0; i < sizeof TUNABLE / sizeof TUNABLE[0]; i++)
        if (changed[TUNABLE[i].vr] && bls_retune(state, TUNABLE[i].which, v[TUNABLE[i].vr], why, why_len) != 0)
            return 1;
    return 0;
}

static int validate(const double *v, const void *state, size_t size, double h, char *why, size_t why_len) {
    (void)h;
    return bls_state_check(state, size, config_of(v).preview_h, why, why_len);
}

const BLModel BL_MODEL_SYMBOL = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, -1, NULL, 0,
                          NULL, state_size, setup, NULL, NULL, step, retune, validate};
