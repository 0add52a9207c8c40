/* BilateralController algorithm (Ren & Wang 2023), C99, no FMI inside.
 *
 * Two presets, the same numbers as the Python edition:
 *   preset 1 "paper":  bilateral.control.nsmp.CompoundController (NSMP + RDOB / DOB / none)
 *   preset 2 "robust": bilateral.control.robust.RobustController (Smith predictor + band RDOB)
 *   preset 3 "adaptive": bilateral.control.adaptive.AdaptiveController (robust outer loop +
 *                      AdaptiveRejection: two RDOBs, frequency tracker, line observer, gate)
 * configured exactly as fmu_src/bilateral_controller.py configures them from its parameters.
 *
 * Config field names are the FMU variable names (coefficient k of a filter parameter block
 * <base>_<k> is <base>[k]), so a face maps variables to fields one to one; the struct is generated
 * (BilateralController_config.h) and the algorithm names no parameter itself.
 *
 * State: ONE pointer-free block of blc_state_size(cfg) bytes, allocated by the caller
 * (aligned for double, e.g. by malloc/calloc), holding a copy of the config and every
 * hidden state.  Copying the bytes copies the controller (get/set/serialize FMU state).
 *
 * Return codes: BLC_OK; BLC_REFUSED with `why` naming the FMU variable; BLC_DIVERGED
 * (latched: later steps return it again and leave the outputs as they are); BLC_IGNORED
 * from blc_retune for a parameter of the other preset (the face warns).
 *
 * Build with -ffp-contract=off (or ISO C mode, which gcc defaults to off) on targets
 * with FMA: a fused multiply-add would change the last bit of the results.
 */
#ifndef BILATERAL_CONTROLLER_H
#define BILATERAL_CONTROLLER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BLC_OK 0
#define BLC_REFUSED 1
#define BLC_DIVERGED 2
#define BLC_IGNORED 3

/* blc_Config (every parameter the algorithm reads; field name = FMU variable name), blc_Inputs and
 * blc_Outputs (the FMU's inputs and outputs of one step), the filter block lengths BLC_<PRESET>_TAPS and
 * the Enumerations' values BLC_<PARAM>_<ITEM>: generated from the declarations by
 * bilateral.build.controller_config */
#include "BilateralController_config.h"


/* Bytes of the state block for this config (>= a fixed header even for an invalid config;
 * blc_init refuses such a config without touching memory beyond what this returned). */
size_t blc_state_size(const blc_Config *cfg);

/* Validate cfg (every rule of the Python edition; `why` names the FMU variable) and set up
 * the controller in `state` (blc_state_size(cfg) bytes): GPC polynomials, ZOH models,
 * filters, zero histories.  BLC_OK or BLC_REFUSED. */
int blc_init(void *state, const blc_Config *cfg, char *why, size_t why_len);

/* One sample: inputs of the sample at time t (t only names the time in the divergence
 * message).  Writes the outputs.  BLC_OK, BLC_DIVERGED (why: "controller diverged at t = ...").
 * After divergence every call returns BLC_DIVERGED with the latched outputs. */
int blc_step(void *state, const blc_Inputs *in, double t, blc_Outputs *out, char *why, size_t why_len);

/* The outputs of the last step (all 0 before the first), e.g. after restoring a state. */
void blc_outputs(const void *state, blc_Outputs *out);

/* Change a tunable parameter while running, by FMU variable name ("beta", "k1_s",
 * "robust_phi", ...), effective from the next step.  BLC_OK; BLC_REFUSED (bad value, or not
 * tunable: "<name> cannot be changed while running"; the state is unchanged); BLC_IGNORED
 * (a parameter of the other preset: no effect). */
int blc_retune(void *state, const char *name, double value, char *why, size_t why_len);

/* The config the state runs with (including retuned values). */
const blc_Config *blc_config(const void *state);

/* 1 if `size` bytes at `state` are a state block of this library that blc_step can run safely
 * (header, sizes, offsets and filter orders consistent), else 0: check a deserialized or
 * restored state before using it. */
int blc_state_valid(const void *state, size_t size);

#ifdef __cplusplus
}
#endif

#endif /* BILATERAL_CONTROLLER_H */
