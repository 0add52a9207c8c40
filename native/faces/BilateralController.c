/* BilateralController FMU, native edition: the thin face between the generic FMI layer and the
 * controller algorithm (native/models/controller), with the pythonfmu face's semantics
 * (fmu_src/bilateral_controller.py):
 *
 * - one sample per communication point: at exitInitializationMode from the inputs set then
 *   (the outputs are the control for [t0, t0 + h]) and in each doStep(t, h) from the inputs set
 *   before it (the control for [t + h, t + 2h]); the step must equal `dt` (the layer refuses
 *   any other with fmi2Discard);
 * - parameters of the other preset are ignored, and a warning names those that differ from their
 *   default, once each (at setup and when retuned);
 * - a divergence sets status = 1 and refuses the step (fmi2Discard) with the algorithm's reason;
 * - tunable parameters set while running are applied at the next doStep, in sorted name order,
 *   the first refusal refusing that step.
 *
 * Variable <-> config/input/output mapping: the field names are the variable names, so the
 * generated X-macros (BilateralController_variables.h) fill the structs.
 */
#include <stdio.h>
#include <string.h>

#include "BilateralController_variables.h"
#include "bilateral_controller.h"

static void config_of(const double *v, blc_Config *cfg) {
    memset(cfg, 0, sizeof *cfg);
#define SCALAR(name, vr) cfg->name = v[vr];
#define ELEMENT(base, k, vr) cfg->base[k] = v[vr];
    BL_PARAMETERS(SCALAR, ELEMENT)
#undef SCALAR
#undef ELEMENT
}

static void put_outputs(double *v, const blc_Outputs *out) {
#define SCALAR(name, vr) v[vr] = out->name;
#define ELEMENT(base, k, vr) v[vr] = out->base[k];
    BL_OUTPUTS(SCALAR, ELEMENT)
#undef SCALAR
#undef ELEMENT
}

static size_t state_size(const double *v, double h) {
    blc_Config cfg;
    (void)h;
    config_of(v, &cfg);
    return blc_state_size(&cfg);
}

/* 1 if the preset does not read a parameter of BL_PRESET_OF class `of` (fmu_src _ignored) */
static int ignored_in(int preset, unsigned of) {
    if (preset == BL_Preset_paper) return of == 2 || of == 3;
    if (preset == BL_Preset_adaptive) return of == 1;
    return of == 1 || of == 3;
}

/* One warning naming the parameters (flagged in `names`, or all if NULL) of the other preset
 * that differ from their default and were not named before (FmuFace._warn_ignored). */
static void warn_ignored(BLInstance *inst, const double *v, const unsigned char *names) {
    char msg[4096], value[48];
    size_t j = 0;
    int preset = (int)v[VR_preset], any = 0;
    int known = preset >= 1 && (size_t)preset < sizeof BLC_PRESET_ITEM / sizeof *BLC_PRESET_ITEM;
    j += (size_t)snprintf(msg, sizeof msg, "ignored in the %s preset (parameters of the other preset): ",
                          BLC_PRESET_ITEM[known ? preset : 0]);
    for (unsigned vr = 0; vr < BL_NVARS; vr++) {
        if (!ignored_in(preset, BL_PRESET_OF[vr]) || (names && !names[vr])) continue;
        if (v[vr] == BL_VARIABLES[vr].start || !bl_first_warning(inst, vr)) continue;
        if (j < sizeof msg)
            j += (size_t)snprintf(msg + j, sizeof msg - j, "%s%s = %s", any ? ", " : "", BL_VARIABLES[vr].name,
                                  bl_value_text(&BL_VARIABLES[vr], v[vr], value, sizeof value));
        any = 1;
    }
    if (any) bl_log(inst, BL_WARNING, "%s", msg);
}

/* the sample at time t from the inputs in v; the outputs into v */
static int sample(void *state, double *v, double t, char *why, size_t why_len) {
    blc_Inputs in;
    blc_Outputs out;
    int rc;
#define SCALAR(name, vr) in.name = v[vr];
#define ELEMENT(base, k, vr) in.base[k] = v[vr];
    BL_INPUTS(SCALAR, ELEMENT)
#undef SCALAR
#undef ELEMENT
    rc = blc_step(state, &in, t, &out, why, why_len);
    put_outputs(v, &out);
    if (rc != BLC_OK) {
        v[VR_status] = 1;
        return 1;
    }
    return 0;
}

static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {
    blc_Config cfg;
    warn_ignored(inst, v, NULL);
    config_of(v, &cfg);
    if (blc_init(state, &cfg, why, why_len) != BLC_OK) return 1;
    v[VR_status] = 0;
    return sample(state, v, t0, why, why_len);
}

static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {
    (void)inst;
    return sample(state, v, t + h, why, why_len);
}

static int retune(BLInstance *inst, void *state, double *v, const unsigned char *changed, char *why,
                  size_t why_len) {
    unsigned order[BL_NVARS], n = 0;
    unsigned char ignored[BL_NVARS];
    int preset = (int)v[VR_preset];
    memset(ignored, 0, sizeof ignored);
    for (unsigned vr = 0; vr < BL_NVARS; vr++) {
        if (!changed[vr]) continue;
        if (ignored_in(preset, BL_PRESET_OF[vr])) ignored[vr] = 1;
        else order[n++] = vr;
    }
    warn_ignored(inst, v, ignored);
    for (unsigned i = 1; i < n; i++) /* sorted by name, as the Python face applies them */
        for (unsigned j = i; j > 0 && strcmp(BL_VARIABLES[order[j - 1]].name, BL_VARIABLES[order[j]].name) > 0; j--) {
            unsigned x = order[j];
            order[j] = order[j - 1];
            order[j - 1] = x;
        }
    for (unsigned i = 0; i < n; i++) {
        int rc = blc_retune(state, BL_VARIABLES[order[i]].name, v[order[i]], why, why_len);
        if (rc == BLC_REFUSED) return 1;
    }
    return 0;
}

/* a restored state: a consistent block of the algorithm (sizes, offsets, filter orders: its
 * blc_state_valid) built from the instance's fixed parameters (the tunable ones may differ: a
 * change is applied at the next doStep, a refused one is not applied) */
static int validate(const double *v, const void *state, size_t size, double h, char *why, size_t why_len) {
    blc_Config cfg;
    const blc_Config *saved;
    (void)h;
    if (!state || !blc_state_valid(state, size)) {
        snprintf(why, why_len, "its sizes, offsets or filter orders are not consistent");
        return 1;
    }
    config_of(v, &cfg);
    saved = blc_config(state);
#define SCALAR(field, vr) \
    if (BL_VARIABLES[vr].variability != BL_TUNABLE && !(saved->field == cfg.field)) { \
        snprintf(why, why_len, "its %s is not the instance's", BL_VARIABLES[vr].name); \
        return 1; \
    }
#define ELEMENT(base, k, vr) SCALAR(base[k], vr)
    BL_PARAMETERS(SCALAR, ELEMENT)
#undef SCALAR
#undef ELEMENT
    return 0;
}

const BLModel BL_MODEL_SYMBOL = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, VR_dt, NULL, 0,
                          NULL, state_size, setup, NULL, NULL, step, retune, validate};
