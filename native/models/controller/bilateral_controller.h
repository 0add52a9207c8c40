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
 * "rdob_q_num_s_<k>" is rdob_q_num_s[k]), so a face maps variables to fields one to one.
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

#define BLC_PAPER_TAPS 8   /* coefficients per paper RDOB polynomial (FILTER_TAPS) */
#define BLC_DOB_TAPS 4     /* coefficients of the printed Q_S numerator / denominator */
#define BLC_ROBUST_TAPS 12 /* coefficients per robust RDOB polynomial (robust.FMU_TAPS) */
#define BLC_ADAPTIVE_TAPS 8 /* coefficients per low-noise RDOB polynomial (adaptive.FMU_TAPS) */

/* Enumerations: the FMU's values (1-based, as declared). */
enum { BLC_PRESET_PAPER = 1, BLC_PRESET_ROBUST = 2, BLC_PRESET_ADAPTIVE = 3 };
enum { BLC_STRUCTURE_BILATERAL = 1, BLC_STRUCTURE_UNILATERAL = 2 };
enum { BLC_SOLVE_JOINT = 1, BLC_SOLVE_DECENTRALISED = 2 };
enum { BLC_PREDICTOR_GPC = 1, BLC_PREDICTOR_NONE = 2 };
enum { BLC_SWITCHING_FAL = 1, BLC_SWITCHING_SATURATION = 2, BLC_SWITCHING_SGN = 3 };
enum { BLC_OBSERVER_RDOB = 1, BLC_OBSERVER_DOB = 2, BLC_OBSERVER_NONE = 3 };

/* Every parameter the algorithm reads; names = FMU variable names. Booleans are int 0/1. */
typedef struct {
    int preset;
    /* both presets */
    double dt;
    int delay;
    int encoder_delay;
    double beta; /* tunable */
    double divergence_bound;
    /* paper preset */
    int structure, solve, predictor, switching, observer, preview;
    /* tunable per-axis gains (eq. 26, 35, 37, 56) */
    double alpha_s, c_s, k1_s, k2_s, k3_s, alpha1_s, alpha2_s, rho_s;
    double alpha_I, c_I, k1_I, k2_I, k3_I, alpha1_I, alpha2_I, rho_I;
    /* nominal models A = 1 + a1 z^-1 + a2 z^-2, B = b0 + b1 z^-1 (eq. 4) */
    double a1_s, a2_s, b0_s, b1_s;
    double a1_I, a2_I, b0_I, b1_I;
    /* RDOB filters (build-time H-infinity design), coefficient k of z^-k */
    double rdob_q_num_s[BLC_PAPER_TAPS], rdob_q_den_s[BLC_PAPER_TAPS];
    double rdob_ks_num_s[BLC_PAPER_TAPS], rdob_ks_den_s[BLC_PAPER_TAPS];
    double rdob_q_num_I[BLC_PAPER_TAPS], rdob_q_den_I[BLC_PAPER_TAPS];
    double rdob_ks_num_I[BLC_PAPER_TAPS], rdob_ks_den_I[BLC_PAPER_TAPS];
    /* traditional DOB filter Q_S (printed) */
    double dob_q_num[BLC_DOB_TAPS], dob_q_den[BLC_DOB_TAPS];
    /* robust preset */
    double robust_K_s, robust_tau_s, robust_K_I, robust_tau_I;
    double robust_c, robust_k1, robust_k2, robust_k3, robust_alpha1, robust_alpha2, robust_phi; /* tunable */
    int robust_horizon;
    double robust_mismatch_pole;
    int robust_observer;
    double robust_rdob_q_num_s[BLC_ROBUST_TAPS], robust_rdob_q_den_s[BLC_ROBUST_TAPS];
    double robust_rdob_ks_num_s[BLC_ROBUST_TAPS], robust_rdob_ks_den_s[BLC_ROBUST_TAPS];
    double robust_rdob_q_num_I[BLC_ROBUST_TAPS], robust_rdob_q_den_I[BLC_ROBUST_TAPS];
    double robust_rdob_ks_num_I[BLC_ROBUST_TAPS], robust_rdob_ks_den_I[BLC_ROBUST_TAPS];
    /* adaptive preset (bilateral.control.adaptive.FMU_RULES; fixed while running); it reads robust_* too */
    double adaptive_f_min, adaptive_f_max, adaptive_f_init, adaptive_bp_low_hz, adaptive_bp_high_hz;
    double adaptive_rho, adaptive_rho_acquire, adaptive_rho_gate, adaptive_forget, adaptive_p_max;
    double adaptive_power_tc, adaptive_freq_tc, adaptive_line_tc, adaptive_line_tc_fast, adaptive_dc_tc, adaptive_gate_on, adaptive_gate_off, adaptive_gate_tc,
        adaptive_shut_tc;
    double adaptive_rdob_q_num_s[BLC_ADAPTIVE_TAPS], adaptive_rdob_q_den_s[BLC_ADAPTIVE_TAPS];
    double adaptive_rdob_ks_num_s[BLC_ADAPTIVE_TAPS], adaptive_rdob_ks_den_s[BLC_ADAPTIVE_TAPS];
    double adaptive_rdob_q_num_I[BLC_ADAPTIVE_TAPS], adaptive_rdob_q_den_I[BLC_ADAPTIVE_TAPS];
    double adaptive_rdob_ks_num_I[BLC_ADAPTIVE_TAPS], adaptive_rdob_ks_den_I[BLC_ADAPTIVE_TAPS];
    /* what each observer block was designed for, and its fingerprint (controller_presets.DESIGN_BLOCKS) */
    double rdob_design_a1_s, rdob_design_a2_s, rdob_design_b0_s, rdob_design_b1_s, rdob_design_dt_s;
    int rdob_fingerprint_s;
    double rdob_design_a1_I, rdob_design_a2_I, rdob_design_b0_I, rdob_design_b1_I, rdob_design_dt_I;
    int rdob_fingerprint_I;
    double robust_rdob_design_K_s, robust_rdob_design_tau_s, robust_rdob_design_dt_s;
    int robust_rdob_fingerprint_s;
    double robust_rdob_design_K_I, robust_rdob_design_tau_I, robust_rdob_design_dt_I;
    int robust_rdob_fingerprint_I;
    double adaptive_rdob_design_K_s, adaptive_rdob_design_tau_s, adaptive_rdob_design_dt_s;
    int adaptive_rdob_fingerprint_s;
    double adaptive_rdob_design_K_I, adaptive_rdob_design_tau_I, adaptive_rdob_design_dt_I;
    int adaptive_rdob_fingerprint_I;
} blc_Config;

/* The sampled inputs of one step (FMU inputs). */
typedef struct {
    double yr, yr_next, y_s, y_I, enc_s, enc_I;
} blc_Inputs;

/* The outputs of one step (FMU outputs); status 0 = running, 1 = diverged. */
typedef struct {
    double u_s, u_I, uf_s, uf_I, d_hat_s, d_hat_I, y_hat_s, y_hat_I, s_s, s_I;
    int status;
} blc_Outputs;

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
