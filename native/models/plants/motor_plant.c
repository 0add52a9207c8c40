/* MotorPlant algorithm: the C twin of bilateral.plants.motor.MotorPlant (the step) and of the
 * MotorPlant FMU face's outputs (plants/bilateral_motor_plant.py: theta + encoder noise, theta +
 * measurement noise, drawn once per communication point). Same operations, same order. */
#include "bl_strict_fp.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bl_math.h"
#include "bl_repr.h"
#include "MotorPlant_ranges.h"
#include "motor_plant.h"

typedef struct {
    blm_Config cfg;
    double t, theta, omega; /* MotorPlant.t, .theta, .omega */
    double y_prev, v_prev;  /* printed-discrete memory y(k-1), v(k-1) */
    blm_Outputs out;        /* the outputs at the current time (noise drawn) */
    bln_Noise enc, meas;
} Motor;

size_t blm_state_size(const blm_Config *cfg)
{
    (void)cfg;
    return sizeof(Motor);
}

/* The reason into why (fmt takes up to two strings; a surplus argument is ignored, C99 7.19.6.1). */
static int refuse(char *why, size_t why_len, const char *fmt, const char *a, const char *b)
{
    if (why && why_len)
        snprintf(why, why_len, fmt, a, b);
    return 1;
}

/* zoh_response of motor.py: exact state of K/(s(tau s+1)) after h for v(t) = v0 + ramp t. */
static void zoh_response(double theta, double omega, double v0, double ramp, double h, double K, double tau,
                         double *theta_h, double *omega_h)
{
    const double q = -bl_expm1(-h / tau); /* 1 - exp(-h/tau) */
    const double p = 1.0 - q;
    *omega_h = p * omega + K * (v0 * q + ramp * (h - tau * q));
    *theta_h = theta + tau * q * omega + K * v0 * (h - tau * q) + K * ramp * (0.5 * h * h - tau * h + tau * tau * q);
}

/* Delta(theta, t) of eq. (1): Coulomb friction and mass imbalance (MotorPlant.nonlinear_torque). */
static double nonlinear_torque(const blm_Config *c, double theta, double omega)
{
    double tq = 0.0;
    if (c->coulomb != 0.0)
        tq -= c->coulomb * (omega > 0.0 ? 1.0 : omega < 0.0 ? -1.0 : 0.0);
    if (c->imbalance != 0.0)
        tq -= c->imbalance * bl_sin(theta);
    return tq;
}

/* theta + noise for both measurements, encoder first (the face's order; separate streams). */
static void draw_outputs(Motor *m)
{
    m->out.theta = m->theta;
    m->out.omega = m->omega;
    m->out.theta_enc = m->theta + bln_sample(&m->enc);
    m->out.theta_meas = m->theta + bln_sample(&m->meas);
}

int blm_init(void *state, const blm_Config *cfg, char *why, size_t why_len)
{
    const double noise_std[] = {cfg->enc_noise_std, cfg->meas_noise_std};
    const int64_t noise_seed[] = {cfg->enc_noise_seed, cfg->meas_noise_seed};
    char a[BL_REPR_LEN];
    Motor *m = (Motor *)state;
    int i;
    /* MotorPlant.validate: the declared ranges in its order (MotorPlant_ranges.h, generated from
     * bilateral.parameters.motor.MOTOR) */
    BLR_MOTOR(BLR_CHECK, cfg)
    if (cfg->model != BLM_CONTINUOUS && cfg->model != BLM_PRINTED_DISCRETE) {
        snprintf(a, sizeof a, "%d", cfg->model);
        return refuse(why, why_len, "model must be 1 (continuous) or 2 (printed-discrete), got %s", a, "");
    }
    if (!(isfinite(cfg->a1) && isfinite(cfg->a2) && isfinite(cfg->b0) && isfinite(cfg->b1)))
        return refuse(why, why_len, "printed model coefficients must be finite", "", "");
    if (!(isfinite(cfg->theta0) && isfinite(cfg->omega0)))
        return refuse(why, why_len, "theta0 and omega0 must be finite", "", "");
    for (i = 0; i < 2; ++i) { /* GaussianNoise: encoder first, as the face builds them */
        if (!isfinite(noise_std[i]) || noise_std[i] < 0.0)
            return refuse(why, why_len, "noise std must be finite and >= 0, got %s", bl_repr(a, sizeof a, noise_std[i]),
                          "");
        if (noise_seed[i] < 0) {
            snprintf(a, sizeof a, "%lld", (long long)noise_seed[i]);
            return refuse(why, why_len, "noise seed must be an integer in [0, 2**64), got %s", a, "");
        }
    }
    memset(m, 0, sizeof *m); /* padding included: the block's bytes are its whole state */
    memcpy(&m->cfg, cfg, sizeof *cfg);
    m->t = 0.0;
    m->theta = cfg->theta0;
    m->omega = cfg->omega0;
    m->y_prev = cfg->theta0 - cfg->omega0 * cfg->dt;
    m->v_prev = 0.0;
    bln_seed(&m->enc, (uint64_t)cfg->enc_noise_seed, cfg->enc_noise_std);
    bln_seed(&m->meas, (uint64_t)cfg->meas_noise_seed, cfg->meas_noise_std);
    draw_outputs(m);
    return 0;
}

int blm_step(void *state, const blm_Inputs *in, double h, blm_Outputs *out, char *why, size_t why_len)
{
    Motor *m = (Motor *)state;
    const blm_Config *c = &m->cfg;
    const double v = in->u + in->d;
    double th, om, y_prev = m->y_prev, v_prev = m->v_prev;
    char a[BL_REPR_LEN], b[BL_REPR_LEN];
    if (!(isfinite(h) && h > 0.0))
        return refuse(why, why_len, "step h = %s s must be finite and > 0", bl_repr(a, sizeof a, h), "");
    if (c->model == BLM_PRINTED_DISCRETE) {
        if (fabs(h - c->dt) > 1e-9 * c->dt)
            return refuse(why, why_len, "printed-discrete model runs at dt = %s s only, step was %s s",
                          bl_repr(a, sizeof a, c->dt), bl_repr(b, sizeof b, h));
        /* y(k+1) = (-a1 y(k) - a2 y(k-1) + b0 v(k) + b1 v(k-1)) / a0, a0 = 1 (x / 1.0 == x) */
        th = -c->a1 * m->theta - c->a2 * m->y_prev + c->b0 * v + c->b1 * m->v_prev;
        y_prev = m->theta;
        v_prev = v;
        om = (th - y_prev) / c->dt;
    } else if (!(c->coulomb > 0.0 || c->imbalance > 0.0)) {
        zoh_response(m->theta, m->omega, v, 0.0, h, c->K, c->tau, &th, &om);
    } else {
        /* ETD-RK2 over n equal sub-steps <= max_substep: predictor with the torque held,
         * corrector with it ramped between the two ends */
        const double nd = ceil(h / c->max_substep - 1e-12);
        long n, i;
        double hs, t0, t1, thp, omp;
        if (!(nd < 2147483647.0))
            return refuse(why, why_len, "max_substep = %s s: step h = %s s needs too many sub-steps",
                          bl_repr(a, sizeof a, c->max_substep), bl_repr(b, sizeof b, h));
        n = nd < 1.0 ? 1 : (long)nd;
        hs = h / (double)n;
        th = m->theta;
        om = m->omega;
        for (i = 0; i < n; ++i) {
            t0 = v + nonlinear_torque(c, th, om);
            zoh_response(th, om, t0, 0.0, hs, c->K, c->tau, &thp, &omp);
            t1 = v + nonlinear_torque(c, thp, omp);
            zoh_response(th, om, t0, (t1 - t0) / hs, hs, c->K, c->tau, &th, &om);
        }
    }
    if (!(isfinite(th) && isfinite(om))) { /* MotorPlant.step_checked: state kept, nothing drawn */
        char r3[BL_REPR_LEN], r4[BL_REPR_LEN];
        if (why && why_len)
            snprintf(why, why_len, "the motor state would not be finite (theta = %s, omega = %s) with u = %s, d = %s",
                     bl_repr(a, sizeof a, th), bl_repr(b, sizeof b, om), bl_repr(r3, sizeof r3, in->u),
                     bl_repr(r4, sizeof r4, in->d));
        return 1;
    }
    m->theta = th;
    m->omega = om;
    m->y_prev = y_prev;
    m->v_prev = v_prev;
    m->t += h;
    draw_outputs(m);
    if (out)
        *out = m->out;
    return 0;
}

void blm_outputs(const void *state, blm_Outputs *out) { *out = ((const Motor *)state)->out; }

double blm_time(const void *state) { return ((const Motor *)state)->t; }

static int stream_ok(const bln_Noise *g, double std)
{
    if (!(g->std == std) || g->has_spare > 1u || g->reserved != 0u)
        return 0;
    /* xoshiro256** never leaves the all-zero state: drawing from it would loop forever */
    return std == 0.0 || (g->s[0] | g->s[1] | g->s[2] | g->s[3]) != 0u;
}

int blm_state_check(const void *state, size_t size, const blm_Config *cfg, char *why, size_t why_len)
{
    const Motor *m = (const Motor *)state;
    if (!state || size != sizeof(Motor))
        return refuse(why, why_len, "its size is not a motor's", "", "");
    if (memcmp(&m->cfg, cfg, sizeof *cfg) != 0)
        return refuse(why, why_len, "its parameters are not the instance's", "", "");
    if (!stream_ok(&m->enc, cfg->enc_noise_std) || !stream_ok(&m->meas, cfg->meas_noise_std))
        return refuse(why, why_len, "a noise stream is not a seeded stream", "", "");
    return 0;
}
