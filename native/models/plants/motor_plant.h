/* MotorPlant algorithm (no FMI): the servo motor K/(s(tau s+1)) of eq. (1)-(3) with
 * Coulomb friction and mass imbalance, or the paper's printed difference equation, plus
 * the seeded noise on both position measurements. The C twin of
 * bilateral.plants.motor.MotorPlant and the MotorPlant FMU's outputs
 * (plants/bilateral_motor_plant.py): same operations in the same order. */
#ifndef BILATERAL_MOTOR_PLANT_H
#define BILATERAL_MOTOR_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "noise.h"

enum { BLM_CONTINUOUS = 1, BLM_PRINTED_DISCRETE = 2 }; /* the FMU's Enumeration "model" */

typedef struct {
    double K;              /* gain of K/(s(tau s+1)) */
    double tau;            /* mechanical time constant, s */
    int    model;          /* BLM_CONTINUOUS or BLM_PRINTED_DISCRETE */
    double a1, a2;         /* printed model: 1 + a1 z^-1 + a2 z^-2 (a0 = 1) */
    double b0, b1;         /* printed model: b0 + b1 z^-1 */
    double dt;             /* sample period of the printed model, s */
    double coulomb;        /* Coulomb friction torque, >= 0 */
    double imbalance;      /* mass-imbalance torque amplitude, >= 0 */
    double max_substep;    /* largest ETD-RK2 sub-step with nonlinear torques, s */
    double theta0, omega0; /* initial angle (rad) and speed (rad/s) */
    double enc_noise_std;  /* encoder noise std (rad), >= 0 */
    int64_t enc_noise_seed;  /* seed of the encoder noise stream, >= 0 */
    double meas_noise_std; /* position-measurement noise std (rad), >= 0 */
    int64_t meas_noise_seed; /* seed of the measurement noise stream, >= 0 */
} blm_Config;

typedef struct {
    double u; /* control torque, held over the step */
    double d; /* disturbance torque, added to u */
} blm_Inputs;

typedef struct {
    double theta;      /* motor angle, rad */
    double omega;      /* motor speed, rad/s */
    double theta_enc;  /* theta + encoder noise */
    double theta_meas; /* theta + measurement noise */
} blm_Outputs;

/* Bytes of the state block (a fixed size: the config, the motor state, two noise streams). */
size_t blm_state_size(const blm_Config *cfg);

/* Validate cfg (reason names the parameter), set the initial state, draw the outputs at the
 * start time (one draw from each noisy stream, as the FMU does when it starts). */
int blm_init(void *state, const blm_Config *cfg, char *why, size_t why_len);

/* Advance by h with in held; then draw the outputs at the new time (as the FMU's doStep).
 * A non-finite result (e.g. u = 1e308) is refused, naming the variables; the state and the
 * outputs are then unchanged and nothing is drawn. */
int blm_step(void *state, const blm_Inputs *in, double h, blm_Outputs *out, char *why, size_t why_len);

/* The outputs at the current time (no draw). */
void blm_outputs(const void *state, blm_Outputs *out);

/* The motor time (sum of the steps), as MotorPlant.t. */
double blm_time(const void *state);

/* 0 if `size` bytes at `state` are a state block of this library built from cfg (the same config
 * bytes, each noise stream seeded: never all-zero words while it draws); else 1 and the reason. */
int blm_state_check(const void *state, size_t size, const blm_Config *cfg, char *why, size_t why_len);

#endif
