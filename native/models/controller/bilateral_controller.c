/* BilateralController algorithm, C99: see bilateral_controller.h and README.md.
 *
 * Every function mirrors one Python function (named in its comment) with the same
 * floating-point operations in the same order, so that the results are bit for bit
 * those of the Python edition (same libm).  Keep it that way: no reassociation, no
 * "simplifications", no fused multiply-add (bl_strict_fp.h; -ffp-contract=off for other compilers).
 */
#include "bl_strict_fp.h" /* first: no FMA contraction (native/models/plants) */

#include "bilateral_controller.h"
#include "bl_math.h" /* the elementary functions, the same bits everywhere (native/models/plants) */
#include "bl_repr.h" /* Python's repr(float) for the reasons (native/models/plants) */
/* generated from the declarations: the declared ranges, the design blocks (bilateral.build.cgen) and the
 * field table BLC_FIELDS (bilateral.build.controller_config) with which the names in the messages and the
 * retune table are looked up -- no parameter name is written in this file */
#include "BilateralController_ranges.h"
#include "bl_fnv1a.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define MAXN 12 /* longest filter polynomial (robust.FMU_TAPS) */
#define NY 3    /* len(F_j) = deg A + 1 (gpc.DelayPredictor.n_y) */
#define MAGIC 0x424c4331u /* "BLC1" */
#define MAX_DELAY (1 << 24) /* samples; keeps every index computation inside int */

#define WHY(...) ((why && why_len) ? (void)snprintf(why, why_len, __VA_ARGS__) : (void)0)

/* ------------------------------------------------------------------ messages */

/* repr(x) into a local buffer `buf` (a char array), as an expression */
#define REPR(buf, x) bl_repr(buf, sizeof buf, (x))

/* The FMU name of the config field at byte `offset` (BLC_FIELDS, generated from the declarations:
 * no parameter name is written here) */
static const char *field_name(size_t offset)
{
    int i;
    for (i = 0; i < BLC_NFIELDS; i++)
        if (BLC_FIELDS[i].offset == offset) return BLC_FIELDS[i].name;
    return "?";
}

/* the name of the field (or block) `field` points to in *c */
static const char *name_at(const blc_Config *c, const void *field)
{
    return field_name((size_t)((const char *)field - (const char *)c));
}

#define NAME(f) field_name(offsetof(blc_Config, f))
#define AXIS_NAME(c, f, axis) name_at(c, &BLC_AXIS_FIELD(c, f, axis))

/* ------------------------------------------------------------------ filters */

/* bilateral.control.filters.Filter: B/A in direct form II transposed. */
typedef struct {
    double b[MAXN], a[MAXN], z[MAXN];
    int n; /* order = len - 1 */
} Filt;

/* Filter.__init__: pad num/den to the same length, divide by den[0] (caller checked != 0). */
static void filt_init(Filt *f, const double *num, int nn, const double *den, int nd)
{
    int n = nn > nd ? nn : nd, i;
    double a0 = den[0];
    memset(f, 0, sizeof *f);
    for (i = 0; i < n; i++) {
        f->b[i] = (i < nn ? num[i] : 0.0) / a0;
        f->a[i] = (i < nd ? den[i] : 0.0) / a0;
    }
    f->n = n - 1;
}

/* Filter.step */
static double filt_step(Filt *f, double u)
{
    int n = f->n, i;
    double y;
    if (n == 0) return f->b[0] * u;
    y = f->b[0] * u + f->z[0];
    for (i = 0; i < n - 1; i++) f->z[i] = f->z[i + 1] + f->b[i + 1] * u - f->a[i + 1] * y;
    f->z[n - 1] = f->b[n] * u - f->a[n] * y;
    return y;
}

/* Filter.peek */
static double filt_peek(const Filt *f) { return f->n ? f->z[0] : 0.0; }

/* filters.SharedDenominatorFilter: (B1 u1 + B2 u2)/A in one DF-II-T state. */
typedef struct {
    double b1[MAXN], b2[MAXN], a[MAXN], z[MAXN];
    int n;
    double u1, y;
} Shared;

/* SharedDenominatorFilter.__init__(ks.b, [-x for x in q.b], ks.a): all of length n + 1. */
static void shared_init(Shared *f, const Filt *ks, const Filt *q)
{
    int i, n = ks->n;
    double a0 = ks->a[0];
    memset(f, 0, sizeof *f);
    for (i = 0; i <= n; i++) {
        f->b1[i] = ks->b[i] / a0;
        f->b2[i] = -q->b[i] / a0;
        f->a[i] = ks->a[i] / a0;
    }
    f->n = n;
}

/* SharedDenominatorFilter.output */
static double shared_output(Shared *f, double u1)
{
    f->u1 = u1;
    f->y = f->b1[0] * u1 + (f->n ? f->z[0] : 0.0);
    return f->y;
}

/* SharedDenominatorFilter.advance */
static void shared_advance(Shared *f, double u2)
{
    int n = f->n, i;
    double u1 = f->u1, y = f->y;
    for (i = 0; i < n - 1; i++) f->z[i] = f->z[i + 1] + f->b1[i + 1] * u1 + f->b2[i + 1] * u2 - f->a[i + 1] * y;
    if (n) f->z[n - 1] = f->b1[n] * u1 + f->b2[n] * u2 - f->a[n] * y;
}

/* ---------------------------------------------------------------- observers */

enum { OBS_NONE = 0, OBS_RDOB = 1, OBS_DOB = 2 };

/* observers.NoObserver / RDOB / DOB, wrapped in InputDelayed when encoder_delay > 0. */
typedef struct {
    int kind, fused;
    Filt f1, f2;   /* RDOB: KS, Q (unfused); DOB: A/B, Q_S */
    Shared sh;     /* RDOB fused */
    double u_prev; /* DOB: u(k-1) */
    size_t fifo;   /* offset (in doubles) of InputDelayed's FIFO in the tail */
} Obs;

/* Observer.update -> d_hat */
static double obs_update(Obs *o, double y)
{
    switch (o->kind) {
    case OBS_RDOB:
        if (o->fused) return shared_output(&o->sh, y);
        return filt_step(&o->f1, y) - filt_peek(&o->f2);
    case OBS_DOB:
        return filt_step(&o->f2, filt_step(&o->f1, y) - o->u_prev);
    default:
        return 0.0;
    }
}

/* InputDelayed.apply: fifo.append(u); return fifo.pop(0) */
static double fifo_shift(double *q, int m, double u)
{
    double out;
    if (!m) return u;
    out = q[0];
    memmove(q, q + 1, (size_t)(m - 1) * sizeof *q);
    q[m - 1] = u;
    return out;
}

/* InputDelayed.apply + Observer.apply */
static void obs_apply(Obs *o, double *tail, int m, double u)
{
    if (m) u = fifo_shift(tail + o->fifo, m, u);
    switch (o->kind) {
    case OBS_RDOB:
        if (o->fused) shared_advance(&o->sh, u);
        else (void)filt_step(&o->f2, u);
        break;
    case OBS_DOB:
        o->u_prev = u;
        break;
    default:
        break;
    }
}

/* length after fmu_src _poly / robust.design_from_fmu: trailing zeros dropped, >= 1 kept */
static int trimmed(const double *c, int n)
{
    while (n > 1 && c[n - 1] == 0.0) n--;
    return n;
}

/* RDOB.__init__ (after the face's trimming and denominator checks). */
static void rdob_init(Obs *o, const double *ksn, int nksn, const double *ksd, int nksd,
                      const double *qn, int nqn, const double *qd, int nqd)
{
    int i, same;
    o->kind = OBS_RDOB;
    filt_init(&o->f1, ksn, nksn, ksd, nksd);
    filt_init(&o->f2, qn, nqn, qd, nqd);
    same = o->f1.n == o->f2.n; /* self._ks.a == self._q.a (lists) */
    for (i = 0; same && i <= o->f1.n; i++) same = o->f1.a[i] == o->f2.a[i];
    o->fused = same;
    if (same) shared_init(&o->sh, &o->f1, &o->f2);
}

/* ------------------------------------------------------------------ state */

/* Paper preset, one axis: nsmp._Axis with its predictor and observer. */
typedef struct {
    int gpc;                  /* 1: gpc.DelayPredictor, 0: gpc.OneStepModel */
    size_t c_now, c_next, hist; /* DelayPredictor arrays (offsets in the tail), NY + d + 1 each */
    double g0;
    double os_a1, os_a2, os_b0, os_b1, os_y0, os_y1, os_u_prev; /* OneStepModel */
    double c, inv_c, tk1, tk2, tk3, alpha1, alpha2, rho;        /* gains, ReachingLaw */
    int w_now_none;
    double w_now_pow, w_next_pow;
    double ym_prev, uf;
    Obs obs;
} PaperAxis;

/* smith.NominalModel */
typedef struct {
    double K, tau, dt, p, q, a12, b1, b2, theta, omega;
} Nominal;

/* Adaptive preset, one axis: adaptive.AdaptiveRejection (its wide RDOB is RobustAxis.obs). */
typedef struct {
    Obs narrow;   /* the low-noise RDOB Q_n */
    Filt hp, lp;  /* band-pass in front of the tracker */
    /* FrequencyTracker */
    double rho, rho_gate, lam, p_max, a_lo, a_hi, a, P, v1, v2, u1, u2, px, pe, pf, tbeta, tbeta_fast;
    double rho_lock, rho_acquire;
    double line_r, line_r0, x1, x2, x0; /* LineObserver: phasor x1, x2 and constant x0 */
    double line_r_lock, line_r_fast; /* its radius with the gate open / shut (A8c) */
    double qn0, qw0; /* DC gains of z^-m Q_n, z^-m Q_w (A7) */
    double gate_on, gate_off, g_beta, g_shut, f_beta, theta, g, d_c;
    /* Q_n and Q_w for the complex gains (the z^-m of the encoder delay is the exponent offset m) */
    double qn_num[MAXN], qn_den[MAXN], qw_num[MAXN], qw_den[MAXN];
    int nqn_num, nqn_den, nqw_num, nqw_den;
} Adapt;

/* Robust preset, one axis: SmithPredictor, ReferenceModel, observer, h-step constants. */
typedef struct {
    Nominal smith, ref;
    double pole, mismatch;
    size_t hist; /* y_M(k) .. y_M(k-d), d + 1 doubles in the tail */
    double gh, free;
    double uc;
    Obs obs;
    Adapt ad; /* adaptive preset only */
} RobustAxis;

typedef struct {
    uint32_t magic;
    int status; /* 0 ok, 1 diverged (latched) */
    blc_Config cfg;
    int d, m;       /* delay, encoder_delay */
    size_t n_tail;  /* doubles after the header */
    double beta;    /* paper: ControllerConfig.coupling; robust: RobustController.beta */
    blc_Outputs out;
    double tripped[2][2]; /* u and s per axis of the sample that diverged, as computed (the message) */
    PaperAxis pa[2];
    RobustAxis ra[2];
} State;

static double *tail_of(State *s) { return (double *)(void *)((char *)s + sizeof(State)); }

/* doubles after the header; 0 when the config cannot be sized (init refuses it) */
static size_t tail_doubles(const blc_Config *cfg, int *ok)
{
    size_t d, m, per_axis;
    *ok = 0;
    if (!cfg || cfg->delay < 0 || cfg->encoder_delay < 0) return 0;
    d = (size_t)cfg->delay;
    m = (size_t)cfg->encoder_delay;
    if (cfg->delay > MAX_DELAY || cfg->encoder_delay > MAX_DELAY) return 0;
    if (cfg->preset == BLC_PRESET_PAPER)
        per_axis = 3 * (NY + d + 1) + m;
    else if (cfg->preset == BLC_PRESET_ROBUST || cfg->preset == BLC_PRESET_ADAPTIVE)
        per_axis = (d + 1) + m;
    else
        return 0;
    if (per_axis > (SIZE_MAX - sizeof(State)) / (2 * sizeof(double))) return 0;
    *ok = 1;
    return 2 * per_axis;
}

size_t blc_state_size(const blc_Config *cfg)
{
    int ok;
    return sizeof(State) + tail_doubles(cfg, &ok) * sizeof(double);
}

/* ---------------------------------------------------------- GPC (gpc.py) */

/* gpc.diophantine(a, j) for a = (1, a1, a2): E_j (j values), F_j (NY values).
 * polymul = np.convolve: every output here has at most two terms, which numpy
 * sums as 0.0 + p0 + p1 like this loop (checked bit for bit in the tests). */
static void diophantine(const double a[3], int j, double *e, double f[NY], double *r /* j + 3 scratch */)
{
    static const double delta[2] = {1.0, -1.0};
    double at[4], scale;
    int i, k, m, n = 3;
    for (k = 0; k < 4; k++) { /* np.convolve(a, DELTA) */
        double acc = 0.0;
        for (m = 0; m < 3; m++)
            if (k - m >= 0 && k - m < 2) acc += a[m] * delta[k - m];
        at[k] = acc;
    }
    {
        double a0 = at[0];
        for (k = 0; k < 4; k++) at[k] = at[k] / a0;
    }
    scale = 1.0 / a[0];
    for (i = 0; i < j + n; i++) r[i] = 0.0;
    r[0] = 1.0;
    for (i = 0; i < j; i++) {
        e[i] = r[i];
        for (k = 0; k <= n; k++) { /* r[i:i+n+1] -= e[i] * a_tilde */
            double t = e[i] * at[k];
            r[i + k] = r[i + k] - t;
        }
    }
    for (k = 0; k < NY; k++) f[k] = r[j + k];
    for (i = 0; i < j; i++) e[i] = e[i] * scale;
}

/* polymul(e, b) for len(b) = 2: j + 1 values (none for j = 0, an empty E).  Every output has at
 * most two terms, so numpy's BLAS dot and this loop give the same sum (0.0 + p0 + p1, commutative). */
static void polymul_b(const double *e, int j, const double b[2], double *g)
{
    int k, m;
    if (j == 0) return;
    for (k = 0; k < j + 1; k++) {
        double acc = 0.0;
        for (m = 0; m < j; m++)
            if (k - m >= 0 && k - m < 2) acc += e[m] * b[k - m];
        g[k] = acc;
    }
}

/* gpc.DelayPredictor.__init__: c_now = F_d ++ G_d (padded to d + 1), c_next = F_{d+1} ++ G_{d+1}[1:],
 * g0 = G_{d+1}[0].  Scratch in the axis' own arrays: E in hist (d + 1 <= NY + d + 1), the long
 * division's remainder (j + 3 <= NY + d + 1) in c_next before c_next is written; hist is zeroed after. */
static void gpc_init(PaperAxis *ax, double *tail, const double a[3], const double b[2], int d)
{
    double *c_now = tail + ax->c_now, *c_next = tail + ax->c_next, *e = tail + ax->hist;
    double f[NY];
    int n_h = NY + d + 1, i;
    diophantine(a, d, e, f, c_next);
    for (i = 0; i < NY; i++) c_now[i] = f[i];
    for (i = 0; i < d + 1; i++) c_now[NY + i] = 0.0; /* d = 0: G empty, padded with one 0.0 */
    polymul_b(e, d, b, c_now + NY);
    diophantine(a, d + 1, e, f, c_next);
    polymul_b(e, d + 1, b, c_next + NY - 1); /* G_{d+1}: g0 lands on c_next[NY - 1], overwritten by F below */
    ax->g0 = c_next[NY - 1];
    for (i = 0; i < NY; i++) c_next[i] = f[i];
    for (i = 0; i < n_h; i++) e[i] = 0.0;
}

/* ------------------------------------------------------------ paper preset */

/* one axis' gains (BLC_AXIS_GAINS: bilateral.parameters.paper.AXIS_GAINS) */
typedef struct {
#define GAIN(g) double g;
    BLC_AXIS_GAINS(GAIN)
#undef GAIN
} Gains;

static Gains gains_of(const blc_Config *c, int axis)
{
    Gains g;
#define GAIN(f) g.f = BLC_AXIS_FIELD(c, f, axis);
    BLC_AXIS_GAINS(GAIN)
#undef GAIN
    return g;
}

/* nsmp.AxisGains.validate, with the FMU names (alpha_s for scan_mirror.alpha): the declared ranges
 * (BilateralController_ranges.h, generated from bilateral.parameters.paper.AXIS_GAINS) */
static int gains_validate(const blc_Config *c, int axis, char *why, size_t why_len)
{
    if (axis == 0) {
        BLR_GAINS_s(BLR_CHECK, c)
    } else {
        BLR_GAINS_I(BLR_CHECK, c)
    }
    return BLC_OK;
}

/* nsmp._Axis.set_gains (with ReachingLaw's cached products) */
static void paper_set_gains(PaperAxis *ax, const Gains *g, const blc_Config *cfg)
{
    ax->c = g->c;
    ax->inv_c = 1.0 / g->c;
    ax->tk1 = cfg->dt * g->k1;
    ax->tk2 = cfg->dt * g->k2;
    ax->tk3 = cfg->dt * g->k3;
    ax->alpha1 = g->alpha1;
    ax->alpha2 = g->alpha2;
    ax->rho = g->rho;
    if (cfg->predictor == BLC_PREDICTOR_GPC && cfg->delay > 0) {
        ax->w_now_none = 0;
        ax->w_now_pow = bl_pow(g->alpha, (double)cfg->delay);
        ax->w_next_pow = bl_pow(g->alpha, (double)(cfg->delay + 1));
    } else {
        ax->w_now_none = 1;
        ax->w_now_pow = 0.0;
        ax->w_next_pow = g->alpha;
    }
}

/* ControllerConfig.coupling */
static double coupling(const blc_Config *c)
{
    return c->structure == BLC_STRUCTURE_BILATERAL ? c->beta : 0.0;
}

static int check_finite_block(const double *c, int n, const char *name, char *why, size_t why_len)
{
    char rb[40];
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(c[i])) {
            WHY("%s_%d = %s must be finite", name, i, REPR(rb, c[i]));
            return BLC_REFUSED;
        }
    return BLC_OK;
}

/* an RDOB's Q and KS denominators (blocks of *c) start with a non-zero coefficient (fmu_src _observer,
 * robust.design_from_fmu) */
static int check_denominators(const blc_Config *c, const double *qd, const double *kd, char *why, size_t why_len)
{
    const double *den[2];
    int k;
    den[0] = qd;
    den[1] = kd;
    for (k = 0; k < 2; k++)
        if (den[k][0] == 0.0) {
            WHY("%s_0 must be non-zero (the RDOB filter denominator)", name_at(c, den[k]));
            return BLC_REFUSED;
        }
    return BLC_OK;
}

static double cfg_double(const blc_Config *c, size_t off)
{
    double x;
    memcpy(&x, (const char *)c + off, sizeof x);
    return x;
}

/* controller_presets.fingerprint: 64-bit FNV-1a over the bits of each covered value, 8 bytes
 * little-endian each (whatever the platform's byte order), folded to 31 bits */
static long design_fingerprint(const blc_Config *c, const BLDesignBlock *b)
{
    uint64_t h = BL_FNV1A_OFFSET, bits;
    int i, k;
    for (i = 0; i < b->n_hashed; i++) {
        double x = cfg_double(c, b->hashed[i]);
        memcpy(&bits, &x, sizeof bits);
        for (k = 0; k < 8; k++) h = bl_fnv1a(h, (unsigned char)(bits >> (8 * k)));
    }
    return (long)((h ^ (h >> 32)) & 0x7fffffffu);
}

/* controller_presets.check_designed_for: the block's run-time inputs equal, bit for bit, what it was designed for */
static int designed_for(const blc_Config *c, int block, char *why, size_t why_len)
{
    const BLDesignBlock *b = &BLD_BLOCKS[block];
    char r1[40], r2[40];
    int i;
    for (i = 0; i < b->n_inputs; i++) {
        double r = cfg_double(c, b->input[i]), d = cfg_double(c, b->design[i]);
        if (memcmp(&r, &d, sizeof r) != 0) {
            WHY("%s preset: %s = %s but %s were designed for %s = %s (%s): design the observer for this motor "
                "(bilateral design) or set %s back",
                b->preset, b->input_name[i], REPR(r1, r), b->block, b->input_name[i], REPR(r2, d), b->design_name[i],
                b->input_name[i]);
            return BLC_REFUSED;
        }
    }
    return BLC_OK;
}

/* controller_presets.check_designs: the last check of the set-up (docs/designs.md, no silent mismatch) */
static int designs_check(const blc_Config *c, char *why, size_t why_len)
{
    int used[6], n = 0, i;
    if (c->preset == BLC_PRESET_PAPER) {
        if (c->observer == BLC_OBSERVER_RDOB) { used[n++] = BLD_paper_s; used[n++] = BLD_paper_I; }
    } else if (c->robust_observer) {
        used[n++] = BLD_robust_s; used[n++] = BLD_robust_I;
        if (c->preset == BLC_PRESET_ADAPTIVE) { used[n++] = BLD_adaptive_s; used[n++] = BLD_adaptive_I; }
    }
    for (i = 0; i < n; i++)
        if (c->preset == BLC_PRESET_PAPER && designed_for(c, used[i], why, why_len)) return BLC_REFUSED;
    for (i = 0; i < n; i++) {
        const BLDesignBlock *b = &BLD_BLOCKS[used[i]];
        long got = design_fingerprint(c, b);
        int want;
        memcpy(&want, (const char *)c + b->fingerprint, sizeof want);
        if (got != (long)want) {
            WHY("%s preset: %s and %s do not match %s = %d (they give %ld): the coefficients were edited or come "
                "from different designs; set the whole block of one design (bilateral design writes it)",
                b->preset, b->block, b->designs, b->fingerprint_name, want, got);
            return BLC_REFUSED;
        }
    }
    return BLC_OK;
}

/* fmu_src BilateralController._observer + the observer constructors: checks (in that order) */
static int paper_observer(State *s, int axis, char *why, size_t why_len)
{
    char rb[40];
    const blc_Config *c = &s->cfg;
    Obs *o = &s->pa[axis].obs;
    memset(o, 0, sizeof *o);
    if (c->observer == BLC_OBSERVER_NONE) {
        o->kind = OBS_NONE;
    } else if (c->observer == BLC_OBSERVER_DOB) {
        double a[3], b[2];
        a[0] = 1.0;
        a[1] = BLC_AXIS_FIELD(c, a1, axis);
        a[2] = BLC_AXIS_FIELD(c, a2, axis);
        b[0] = BLC_AXIS_FIELD(c, b0, axis);
        b[1] = BLC_AXIS_FIELD(c, b1, axis);
        if (!isfinite(a[1]) || !isfinite(a[2])) {
            WHY("%s = %s must be finite", isfinite(a[1]) ? AXIS_NAME(c, a2, axis) : AXIS_NAME(c, a1, axis),
                REPR(rb, isfinite(a[1]) ? a[2] : a[1]));
            return BLC_REFUSED;
        }
        if (!isfinite(b[0]) || !isfinite(b[1])) {
            WHY("%s = %s must be finite", isfinite(b[0]) ? AXIS_NAME(c, b1, axis) : AXIS_NAME(c, b0, axis),
                REPR(rb, isfinite(b[0]) ? b[1] : b[0]));
            return BLC_REFUSED;
        }
        if (b[0] == 0.0) {
            WHY("%s must be non-zero: (A/B) is realised as a causal filter", AXIS_NAME(c, b0, axis));
            return BLC_REFUSED;
        }
        if (check_finite_block(c->dob_q_num, BLC_DOB_TAPS, NAME(dob_q_num), why, why_len)) return BLC_REFUSED;
        if (check_finite_block(c->dob_q_den, BLC_DOB_TAPS, NAME(dob_q_den), why, why_len)) return BLC_REFUSED;
        if (c->dob_q_den[0] == 0.0) {
            WHY("%s_0 must be non-zero (the denominator must start with a non-zero coefficient)", NAME(dob_q_den));
            return BLC_REFUSED;
        }
        o->kind = OBS_DOB;
        filt_init(&o->f1, a, 3, b, 2);
        filt_init(&o->f2, c->dob_q_num, BLC_DOB_TAPS, c->dob_q_den, BLC_DOB_TAPS);
    } else {
        const double *qn = BLC_AXIS_FIELD(c, rdob_q_num, axis), *qd = BLC_AXIS_FIELD(c, rdob_q_den, axis);
        const double *kn = BLC_AXIS_FIELD(c, rdob_ks_num, axis), *kd = BLC_AXIS_FIELD(c, rdob_ks_den, axis);
        int nqn = trimmed(qn, BLC_PAPER_TAPS), nqd = trimmed(qd, BLC_PAPER_TAPS);
        int nkn = trimmed(kn, BLC_PAPER_TAPS), nkd = trimmed(kd, BLC_PAPER_TAPS);
        if (check_denominators(c, qd, kd, why, why_len)) return BLC_REFUSED;
        /* RDOB._floats order: ks_num, q_num, ks_den, q_den */
        if (check_finite_block(kn, nkn, name_at(c, kn), why, why_len)) return BLC_REFUSED;
        if (check_finite_block(qn, nqn, name_at(c, qn), why, why_len)) return BLC_REFUSED;
        if (check_finite_block(kd, nkd, name_at(c, kd), why, why_len)) return BLC_REFUSED;
        if (check_finite_block(qd, nqd, name_at(c, qd), why, why_len)) return BLC_REFUSED;
        if (qn[0] / qd[0] != 0.0) { /* Filter.strictly_proper: b[0] == 0 after normalisation */
            WHY("%s_0 = %s: Q must be strictly proper (q_num[0] == 0): G contains z^-1", name_at(c, qn),
                REPR(rb, qn[0]));
            return BLC_REFUSED;
        }
        rdob_init(o, kn, nkn, kd, nkd, qn, nqn, qd, nqd);
    }
    return BLC_OK;
}

static int check_enum(int v, int n, const char *name, const char *items, char *why, size_t why_len)
{
    if (v >= 1 && v <= n) return BLC_OK;
    WHY("%s = %d must be one of %s", name, v, items);
    return BLC_REFUSED;
}

/* ControllerConfig.validate: the declared ranges (BilateralController_ranges.h, generated from
 * bilateral.parameters.paper.CONTROLLER) */
static int paper_ranges(const blc_Config *c, char *why, size_t why_len)
{
    BLR_PAPER(BLR_CHECK, c)
    return BLC_OK;
}

/* fmu_src BilateralController._setup_paper -> CompoundController.__init__: the checks, in the
 * Python order (they touch the header only: the tail may not exist for a refused config) */
static int paper_validate(State *s, char *why, size_t why_len)
{
    const blc_Config *c = &s->cfg;
    int i;
#define ENUM(f, n, allowed) check_enum(c->f, n, NAME(f), allowed, why, why_len) ||
    if (BLC_PAPER_ENUMS(ENUM) 0) return BLC_REFUSED;
#undef ENUM
    for (i = 0; i < 2; i++)
        if (paper_observer(s, i, why, why_len)) return BLC_REFUSED;
    if (paper_ranges(c, why, why_len)) return BLC_REFUSED;
    for (i = 0; i < 2; i++) {
        if (gains_validate(c, i, why, why_len)) return BLC_REFUSED;
        if (BLC_AXIS_FIELD(c, b0, i) == 0.0) { WHY("%s must be non-zero", AXIS_NAME(c, b0, i)); return BLC_REFUSED; }
    }
    return BLC_OK;
}

/* the construction part of CompoundController.__init__ (after paper_validate) */
static void paper_init(State *s)
{
    const blc_Config *c = &s->cfg;
    double *tail = tail_of(s);
    size_t off = 0;
    int i, d = c->delay, m = c->encoder_delay;
    s->beta = coupling(c);
    for (i = 0; i < 2; i++) {
        PaperAxis *ax = &s->pa[i];
        double a[3], b[2];
        Gains g = gains_of(c, i);
        a[0] = 1.0;
        a[1] = BLC_AXIS_FIELD(c, a1, i);
        a[2] = BLC_AXIS_FIELD(c, a2, i);
        b[0] = BLC_AXIS_FIELD(c, b0, i);
        b[1] = BLC_AXIS_FIELD(c, b1, i);
        ax->gpc = c->predictor == BLC_PREDICTOR_GPC;
        ax->c_now = off;
        ax->c_next = off + (size_t)(NY + d + 1);
        ax->hist = off + 2 * (size_t)(NY + d + 1);
        off += 3 * (size_t)(NY + d + 1);
        ax->obs.fifo = off;
        off += (size_t)m;
        if (ax->gpc) {
            gpc_init(ax, tail, a, b, d);
        } else { /* OneStepModel (a0 = 1) */
            ax->os_a1 = a[1] / a[0];
            ax->os_a2 = a[2] / a[0];
            ax->os_b0 = b[0] / a[0];
            ax->os_b1 = b[1] / a[0];
            ax->g0 = ax->os_b0;
        }
        paper_set_gains(ax, &g, c);
    }
}

/* reaching.fal / saturation / sgn */
static double switching(int kind, double s, double rho)
{
    if (kind == BLC_SWITCHING_FAL) return fabs(s) <= rho ? bl_atan(s) : s / rho;
    if (kind == BLC_SWITCHING_SATURATION) {
        double x = s / rho;
        return x > 1.0 ? 1.0 : x < -1.0 ? -1.0 : x;
    }
    return s > 0.0 ? 1.0 : s < 0.0 ? -1.0 : 0.0;
}

/* ReachingLaw.decrement */
static double paper_decrement(const PaperAxis *ax, int kind, double s)
{
    double a = fabs(s);
    return ax->tk1 * s + (ax->tk2 * bl_pow(a, ax->alpha1) + ax->tk3 * bl_pow(a, ax->alpha2)) * switching(kind, s, ax->rho);
}

/* "[u_s, u_I]" as Python prints a list of floats */
static void list2(char *out, size_t n, double a, double b)
{
    char ra[40], rb[40];
    snprintf(out, n, "[%s, %s]", REPR(ra, a), REPR(rb, b));
}

static void diverged_why(const State *s, double t, char *why, size_t why_len)
{
    char u[96], sv[96];
    list2(u, sizeof u, s->tripped[0][0], s->tripped[1][0]);
    list2(sv, sizeof sv, s->tripped[0][1], s->tripped[1][1]);
    WHY("controller diverged at t = %.6g s (u = %s, s = %s); status = 1", t, u, sv);
}

/* AxisController.step (bilateral.control.interface), after a preset's _step: the rows [u, uf, d_hat,
 * y_hat, s] per axis; diverged when u, uf, y_hat or s (CHECKED) is non-finite or beyond the bound,
 * then u and s as computed are kept for the message (tripped) and the outputs beyond the bound are 0.
 * Returns 1 (ok) or 0 (diverged). */
static int latch(State *s, double out[2][5], double bound)
{
    static const int checked[4] = {0, 1, 3, 4};
    int i, k, ok = 1;
    for (i = 0; i < 2; i++)
        for (k = 0; k < 4; k++)
            if (!(-bound <= out[i][checked[k]] && out[i][checked[k]] <= bound)) ok = 0; /* also catches NaN */
    if (!ok)
        for (i = 0; i < 2; i++) {
            s->tripped[i][0] = out[i][0];
            s->tripped[i][1] = out[i][4];
            for (k = 0; k < 5; k++)
                if (!(-bound <= out[i][k] && out[i][k] <= bound)) out[i][k] = 0.0;
        }
    for (i = 0; i < 2; i++) {
        BLC_AXIS_FIELD(&s->out, u, i) = out[i][0];
        BLC_AXIS_FIELD(&s->out, uf, i) = out[i][1];
        BLC_AXIS_FIELD(&s->out, d_hat, i) = out[i][2];
        BLC_AXIS_FIELD(&s->out, y_hat, i) = out[i][3];
        BLC_AXIS_FIELD(&s->out, s, i) = out[i][4];
    }
    return ok;
}

/* CompoundController._step (+ AxisController.step: latch) */
static int paper_step(State *s, const blc_Inputs *in)
{
    const blc_Config *c = &s->cfg;
    double *tail = tail_of(s);
    const double ym[2] = {BLC_AXIS_FIELD(in, y, 0), BLC_AXIS_FIELD(in, y, 1)};
    const double enc[2] = {BLC_AXIS_FIELD(in, enc, 0), BLC_AXIS_FIELD(in, enc, 1)};
    double yr = in->yr, yr_next = c->preview ? in->yr_next : in->yr;
    double beta = s->beta, bp1 = 1.0 + beta, bound = c->divergence_bound;
    double y_now[2], fr[2], w_now[2], w_next[2], sv[2], rhs[2], du[2], uf[2], dh[2], u[2], out[2][5];
    int i, d = s->d;
    /* predictions and softened references (eq. 22, 26) */
    for (i = 0; i < 2; i++) {
        PaperAxis *ax = &s->pa[i];
        double wp;
        if (ax->gpc) {
            double *h = tail + ax->hist, *cn = tail + ax->c_now, *cx = tail + ax->c_next, a0 = 0.0, a1 = 0.0;
            int n = NY + d + 1, k;
            /* push_measurement: del h[n_y - 1]; h.insert(0, y_m) */
            memmove(h + 1, h, (NY - 1) * sizeof *h);
            h[0] = ym[i];
            /* predict: sum(map(mul, c, h)) -- Python's sum: 0 + c0 h0 + c1 h1 + ... in order */
            for (k = 0; k < n; k++) a0 += cn[k] * h[k];
            for (k = 0; k < n; k++) a1 += cx[k] * h[k];
            y_now[i] = a0;
            fr[i] = a1;
        } else {
            ax->os_y1 = ax->os_y0;
            ax->os_y0 = ym[i];
            y_now[i] = ax->os_y0;
            fr[i] = -ax->os_a1 * ax->os_y0 - ax->os_a2 * ax->os_y1 + (ax->os_b0 + ax->os_b1) * ax->os_u_prev;
        }
        wp = ax->w_next_pow;
        if (ax->w_now_none)
            w_now[i] = wp * ax->ym_prev + (1.0 - wp) * yr;
        else
            w_now[i] = ax->w_now_pow * ym[i] + (1.0 - ax->w_now_pow) * yr;
        w_next[i] = wp * ym[i] + (1.0 - wp) * yr_next;
        ax->ym_prev = ym[i];
    }
    /* sliding variables and the reaching laws' right-hand sides (eq. 33, 35, 37) */
    for (i = 0; i < 2; i++) {
        PaperAxis *ax = &s->pa[i];
        int p = 1 - i;
        double si = ax->c * (w_now[i] - y_now[i] + beta * (y_now[p] - y_now[i]));
        double target = si - paper_decrement(ax, c->switching, si);
        sv[i] = si;
        rhs[i] = w_next[i] - bp1 * fr[i] + beta * fr[p] - target * ax->inv_c;
    }
    /* the increments: joint 2x2 solve, or per axis */
    if (beta != 0.0 && c->solve == BLC_SOLVE_JOINT) {
        double g_s = s->pa[0].g0, g_i = s->pa[1].g0;
        double det = g_s * g_i * (bp1 * bp1 - beta * beta);
        du[0] = (rhs[0] * bp1 * g_i + beta * g_i * rhs[1]) / det;
        du[1] = (bp1 * g_s * rhs[1] + beta * g_s * rhs[0]) / det;
    } else {
        for (i = 0; i < 2; i++) du[i] = rhs[i] / (bp1 * s->pa[i].g0);
    }
    /* compound input u = u_f - d_hat (Fig. 1) */
    for (i = 0; i < 2; i++) {
        PaperAxis *ax = &s->pa[i];
        uf[i] = ax->uf + du[i];
        dh[i] = obs_update(&ax->obs, enc[i]);
        u[i] = uf[i] - dh[i];
        out[i][0] = u[i]; out[i][1] = uf[i]; out[i][2] = dh[i]; out[i][3] = y_now[i]; out[i][4] = sv[i];
        if (ax->gpc) { /* push_increment: h.pop(); h.insert(n_y, du) */
            double *h = tail + ax->hist;
            memmove(h + NY + 1, h + NY, (size_t)d * sizeof *h);
            h[NY] = du[i];
        } else {
            ax->os_u_prev += du[i];
        }
        obs_apply(&ax->obs, tail, s->m, u[i]);
        ax->uf = uf[i];
    }
    return latch(s, out, bound);
}

/* ----------------------------------------------------------- robust preset */

/* smith.NominalModel.__init__ */
static void nominal_init(Nominal *m, double K, double tau, double dt)
{
    double q = -bl_expm1(-dt / tau);
    m->K = K; m->tau = tau; m->dt = dt;
    m->q = q;
    m->p = 1.0 - q;
    m->a12 = tau * q;
    m->b1 = K * (dt - tau * q);
    m->b2 = K * q;
    m->theta = m->omega = 0.0;
}

/* NominalModel.advance */
static void nominal_advance(Nominal *m, double v)
{
    double th = m->theta + m->a12 * m->omega + m->b1 * v;
    double om = m->p * m->omega + m->b2 * v;
    m->theta = th;
    m->omega = om;
}

/* robust._conv: out[i + j] += x * y, i outer, j inner */
static int conv(const double *a, int na, const double *b, int nb, double *out)
{
    int i, j, n = na + nb - 1;
    for (i = 0; i < n; i++) out[i] = 0.0;
    for (i = 0; i < na; i++)
        for (j = 0; j < nb; j++) out[i + j] += a[i] * b[j];
    return n;
}

/* robust.filter_residual */
static double filter_residual(double K, double tau, double dt, const double *qn, int nqn, const double *qd, int nqd,
                              const double *kn, int nkn, const double *kd, int nkd)
{
    Nominal m;
    double a[3], zb[3], t1[MAXN + 3], lhs[2 * MAXN + 3], rhs[2 * MAXN + 3], tk, scale = 0.0, mx = 0.0, x;
    int nl, nr, n, i, nt;
    nominal_init(&m, K, tau, dt);
    /* NominalModel.ab */
    tk = m.tau * m.q;
    a[0] = 1.0; a[1] = -(1.0 + m.p); a[2] = m.p;
    zb[0] = 0.0; zb[1] = m.K * (m.dt - tk); zb[2] = m.K * (tk - m.p * m.dt);
    nt = conv(qn, nqn, a, 3, t1);
    nl = conv(t1, nt, kd, nkd, lhs);
    nt = conv(zb, 3, kn, nkn, t1);
    nr = conv(t1, nt, qd, nqd, rhs);
    n = nl > nr ? nl : nr;
    for (i = nl; i < n; i++) lhs[i] = 0.0;
    for (i = nr; i < n; i++) rhs[i] = 0.0;
    /* scale = max(max(abs(lhs)), max(abs(rhs))): Python's max keeps the first of equals, and skips NaN
     * comparisons the same way as this loop (x > best is False for NaN) */
    {
        double ml = fabs(lhs[0]), mr = fabs(rhs[0]);
        for (i = 1; i < n; i++) { x = fabs(lhs[i]); if (x > ml) ml = x; }
        for (i = 1; i < n; i++) { x = fabs(rhs[i]); if (x > mr) mr = x; }
        scale = mr > ml ? mr : ml;
    }
    if (!(scale > 0)) return 0.0;
    mx = fabs(lhs[0] - rhs[0]);
    for (i = 1; i < n; i++) { x = fabs(lhs[i] - rhs[i]); if (x > mx) mx = x; }
    return mx / scale;
}

/* Largest |root| of c0 z^(n-1) + c1 z^(n-2) + ... + c_{n-1} (np.roots order), c0 != 0:
 * Aberth-Ehrlich iteration in double complex arithmetic.  np.roots computes the eigenvalues
 * of the companion matrix instead: the two agree to rounding (~1e-12 for these filters),
 * which only matters for a pole on the unit circle itself. */
typedef struct { double re, im; } Cx;
static Cx cx(double re, double im) { Cx z; z.re = re; z.im = im; return z; }
static Cx cadd(Cx a, Cx b) { return cx(a.re + b.re, a.im + b.im); }
static Cx csub(Cx a, Cx b) { return cx(a.re - b.re, a.im - b.im); }
static Cx cmul(Cx a, Cx b) { return cx(a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re); }
static Cx cdiv(Cx a, Cx b)
{
    double d = b.re * b.re + b.im * b.im;
    return cx((a.re * b.re + a.im * b.im) / d, (a.im * b.re - a.re * b.im) / d);
}
static double cabs_(Cx a) { return bl_hypot(a.re, a.im); }

static double max_root_radius(const double *c, int n)
{
    Cx z[MAXN];
    double p[MAXN], rad = 0.0;
    int deg = n - 1, i, j, it;
    if (deg < 1) return 0.0;
    for (i = 0; i < n; i++) p[i] = c[i] / c[0];
    {
        double r0 = bl_pow(fabs(p[deg]), 1.0 / deg); /* geometric mean of the root moduli */
        if (!(r0 > 0.0)) r0 = 0.5;
        for (i = 0; i < deg; i++) {
            double ang = 6.283185307179586 * i / deg + 0.4;
            z[i] = cx(r0 * bl_cos(ang), r0 * bl_sin(ang));
        }
    }
    for (it = 0; it < 1000; it++) {
        double worst = 0.0;
        for (i = 0; i < deg; i++) {
            Cx pv = cx(p[0], 0.0), dv = cx(0.0, 0.0), ratio, sum = cx(0.0, 0.0), w;
            for (j = 1; j < n; j++) { /* Horner: value and derivative */
                dv = cadd(cmul(dv, z[i]), pv);
                pv = cadd(cmul(pv, z[i]), cx(p[j], 0.0));
            }
            if (pv.re == 0.0 && pv.im == 0.0) continue;
            if (dv.re == 0.0 && dv.im == 0.0) dv = cx(1e-300, 0.0);
            ratio = cdiv(pv, dv);
            for (j = 0; j < deg; j++)
                if (j != i) {
                    Cx dz = csub(z[i], z[j]);
                    if (dz.re == 0.0 && dz.im == 0.0) dz = cx(1e-300, 0.0);
                    sum = cadd(sum, cdiv(cx(1.0, 0.0), dz));
                }
            w = cdiv(ratio, csub(cx(1.0, 0.0), cmul(ratio, sum)));
            z[i] = csub(z[i], w);
            {
                double rel = cabs_(w) / (cabs_(z[i]) > 1.0 ? cabs_(z[i]) : 1.0);
                if (!(rel <= worst)) worst = rel;
            }
        }
        if (worst <= 1e-16) break;
    }
    for (i = 0; i < deg; i++) {
        double r = cabs_(z[i]);
        if (!(r <= rad)) rad = r;
    }
    return rad;
}

/* robust.RobustParameters.validate(names=FMU_NAMES) for the run-time fields: the declared ranges
 * (BilateralController_ranges.h, from bilateral.parameters.robust.ROBUST; the design-time fields are
 * always their defaults here), then the relation of horizon and beta */
static int robust_validate(const blc_Config *c, char *why, size_t why_len)
{
    BLR_ROBUST(BLR_CHECK, c)
    if (c->robust_horizon == 1 && c->beta > 0) {
        WHY("%s = 1 with %s > 0: the per-axis solve of the coupled surfaces is unstable (see "
            "correction_loop_radius); use %s >= 2 or %s = 0", NAME(robust_horizon), NAME(beta), NAME(robust_horizon),
            NAME(beta));
        return BLC_REFUSED;
    }
    return BLC_OK;
}

/* coefficient block `poly` (0 q_num, 1 q_den, 2 ks_num, 3 ks_den) of one axis' RDOB: the robust preset's (Q_w)
 * or (narrow) the adaptive Q_n */
static const double *rdob_poly(const blc_Config *c, int narrow, int axis, int poly)
{
    if (narrow) {
        switch (poly) {
        case 0: return BLC_AXIS_FIELD(c, adaptive_rdob_q_num, axis);
        case 1: return BLC_AXIS_FIELD(c, adaptive_rdob_q_den, axis);
        case 2: return BLC_AXIS_FIELD(c, adaptive_rdob_ks_num, axis);
        default: return BLC_AXIS_FIELD(c, adaptive_rdob_ks_den, axis);
        }
    }
    switch (poly) {
    case 0: return BLC_AXIS_FIELD(c, robust_rdob_q_num, axis);
    case 1: return BLC_AXIS_FIELD(c, robust_rdob_q_den, axis);
    case 2: return BLC_AXIS_FIELD(c, robust_rdob_ks_num, axis);
    default: return BLC_AXIS_FIELD(c, robust_rdob_ks_den, axis);
    }
}

static const double *robust_poly(const blc_Config *c, int axis, int poly) { return rdob_poly(c, 0, axis, poly); }

/* the filter checks of robust.design_from_fmu, on the robust_rdob_* blocks or (narrow) on the adaptive_rdob_*
 * ones, worded as adaptive.design_from_fmu rewords them */
static int rdob_check(const blc_Config *c, int narrow, char *why, size_t why_len)
{
    char rb[40];
    const char *hint = narrow ? "bilateral.fmi.controller_presets.adaptive_fmu_parameters(design_adaptive(...))"
                              : "bilateral.fmi.controller_presets.robust_fmu_parameters(design_robust(RobustParameters(...)))";
    int taps = narrow ? BLC_ADAPTIVE_TAPS : BLC_ROBUST_TAPS, i, k;
    for (i = 0; i < 2 && c->robust_observer; i++) {
        const double *qn = rdob_poly(c, narrow, i, 0), *qd = rdob_poly(c, narrow, i, 1);
        const double *kn = rdob_poly(c, narrow, i, 2), *kd = rdob_poly(c, narrow, i, 3);
        int nqn = trimmed(qn, taps), nqd = trimmed(qd, taps);
        int nkn = trimmed(kn, taps), nkd = trimmed(kd, taps);
        int block = narrow ? (i ? BLD_adaptive_I : BLD_adaptive_s) : (i ? BLD_robust_I : BLD_robust_s);
        double r;
        if (designed_for(c, block, why, why_len)) return BLC_REFUSED;
        if (check_denominators(c, qd, kd, why, why_len)) return BLC_REFUSED;
        if (qn[0] != 0.0) {
            WHY("%s_0 = %s must be 0 (Q = GK/(1+GK) is strictly proper)", name_at(c, qn), REPR(rb, qn[0]));
            return BLC_REFUSED;
        }
        r = filter_residual(BLC_AXIS_FIELD(c, robust_K, i), BLC_AXIS_FIELD(c, robust_tau, i), c->dt,
                            qn, nqn, qd, nqd, kn, nkn, kd, nkd);
        if (!(r <= 1e-9)) {
            WHY("%s do not belong to the nominal model %s, %s, %s (Q != G KS, relative residual "
                "%.3g > %g): synthesise them for that model with %s",
                BLD_BLOCKS[block].block, AXIS_NAME(c, robust_K, i), AXIS_NAME(c, robust_tau, i), NAME(dt), r, 1e-9,
                hint);
            return BLC_REFUSED;
        }
        for (k = 0; k < 2; k++) {
            const double *p = k ? kd : qd;
            int np = k ? nkd : nqd;
            double radius = np > 1 ? max_root_radius(p, np) : 0.0;
            if (!(radius < 1.0)) {
                WHY("%s_*: the RDOB filter is unstable (pole radius %.6g)", name_at(c, p), radius);
                return BLC_REFUSED;
            }
        }
        /* RDOB._floats: the face refuses non-finite values; an inf that slipped through is refused here */
        for (k = 0; k < 4; k++) {
            const double *p = rdob_poly(c, narrow, i, k);
            if (check_finite_block(p, trimmed(p, taps), name_at(c, p), why, why_len)) return BLC_REFUSED;
        }
    }
    return BLC_OK;
}

/* adaptive.AdaptiveParameters.validate(names=FMU_NAMES), the adaptive fields (after the robust ones):
 * first each declared range in declaration order (BilateralController_ranges.h, from
 * bilateral.parameters.adaptive), then the relations between the fields, as the Python edition does */
static int adaptive_validate(const blc_Config *c, char *why, size_t why_len)
{
    char rb[40], rule[96];
    double nyq = 0.5 / c->dt;
    BLR_ADAPTIVE(BLR_CHECK, c)
#define REL(f, ok, ...) \
    if (!(ok)) { \
        snprintf(rule, sizeof rule, __VA_ARGS__); \
        WHY("%s = %s must be %s", NAME(f), REPR(rb, c->f), rule); \
        return BLC_REFUSED; \
    }
    REL(adaptive_f_min, c->adaptive_f_min < c->adaptive_f_max, "< %s", NAME(adaptive_f_max))
    REL(adaptive_f_max, c->adaptive_f_max < nyq, "< 1/(2 %s)", NAME(dt))
    REL(adaptive_f_init, c->adaptive_f_min <= c->adaptive_f_init && c->adaptive_f_init <= c->adaptive_f_max,
        "in [%s, %s]", NAME(adaptive_f_min), NAME(adaptive_f_max))
    REL(adaptive_bp_low_hz, c->adaptive_bp_low_hz < c->adaptive_bp_high_hz, "< %s", NAME(adaptive_bp_high_hz))
    REL(adaptive_bp_high_hz, c->adaptive_bp_high_hz < nyq, "< 1/(2 %s)", NAME(dt))
    REL(adaptive_rho_acquire, c->adaptive_rho_acquire <= c->adaptive_rho, "<= %s", NAME(adaptive_rho))
    REL(adaptive_gate_on, c->adaptive_gate_on < c->adaptive_gate_off, "< %s", NAME(adaptive_gate_off))
#undef REL
    return BLC_OK;
}

/* robust.design_from_fmu (+ adaptive.design_from_fmu) and the checks of RobustController.__init__ (header only) */
static int robust_check(State *s, char *why, size_t why_len)
{
    const blc_Config *c = &s->cfg;
    if (robust_validate(c, why, why_len)) return BLC_REFUSED;
    if (rdob_check(c, 0, why, why_len)) return BLC_REFUSED;
    if (c->preset != BLC_PRESET_ADAPTIVE) return BLC_OK;
    if (adaptive_validate(c, why, why_len)) return BLC_REFUSED;
    return rdob_check(c, 1, why, why_len);
}

/* RobustController.__init__ (after robust_check) */
static void robust_init(State *s)
{
    const blc_Config *c = &s->cfg;
    size_t off = 0;
    int i, k, d = c->delay, m = c->encoder_delay, h = c->robust_horizon;
    s->beta = c->beta;
    for (i = 0; i < 2; i++) {
        RobustAxis *ax = &s->ra[i];
        double K = BLC_AXIS_FIELD(c, robust_K, i), tau = BLC_AXIS_FIELD(c, robust_tau, i);
        double cw = 0.0, pw = 1.0;
        Nominal m0;
        nominal_init(&ax->smith, K, tau, c->dt);
        nominal_init(&ax->ref, K, tau, c->dt);
        ax->pole = c->robust_mismatch_pole;
        ax->mismatch = 0.0;
        ax->hist = off;
        off += (size_t)d + 1;
        memset(&ax->obs, 0, sizeof ax->obs);
        ax->obs.fifo = off;
        off += (size_t)m;
        if (c->robust_observer) {
            const double *qn = robust_poly(c, i, 0), *qd = robust_poly(c, i, 1);
            const double *kn = robust_poly(c, i, 2), *kd = robust_poly(c, i, 3);
            rdob_init(&ax->obs, kn, trimmed(kn, BLC_ROBUST_TAPS), kd, trimmed(kd, BLC_ROBUST_TAPS),
                      qn, trimmed(qn, BLC_ROBUST_TAPS), qd, trimmed(qd, BLC_ROBUST_TAPS));
        } else {
            ax->obs.kind = OBS_NONE;
        }
        for (k = 0; k < h; k++) {
            cw += ax->smith.a12 * pw;
            pw *= ax->smith.p;
        }
        nominal_init(&m0, K, tau, c->dt);
        for (k = 0; k < h; k++) nominal_advance(&m0, 1.0);
        ax->gh = m0.theta;
        ax->free = cw;
        ax->uc = 0.0;
    }
}

/* ---------------------------------------------------------- adaptive preset */

/* CPython 3.11's complex arithmetic (Objects/complexobject.c), so _freq gives Python's bits */
static Cx py_prod(Cx a, Cx b) { return cx(a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re); }

static Cx py_quot(Cx a, Cx b) /* _Py_c_quot */
{
    double abr = b.re < 0 ? -b.re : b.re, abi = b.im < 0 ? -b.im : b.im;
    if (abr >= abi) {
        double ratio, denom;
        if (abr == 0.0) return cx(0.0, 0.0);
        ratio = b.im / b.re;
        denom = b.re + b.im * ratio;
        return cx((a.re + a.im * ratio) / denom, (a.im - a.re * ratio) / denom);
    }
    if (abi >= abr) {
        double ratio = b.re / b.im, denom = b.re * ratio + b.im;
        return cx((a.re * ratio + a.im) / denom, (a.im * ratio - a.re) / denom);
    }
    return cx(NAN, NAN);
}

static Cx py_powi(Cx x, long n) /* complex ** int, n >= 0: c_powu for n <= 100, else _Py_c_pow */
{
    if (n <= 100) {
        Cx r = cx(1.0, 0.0), p = x;
        long mask = 1;
        while (mask > 0 && n >= mask) {
            if (n & mask) r = py_prod(r, p);
            mask <<= 1;
            p = py_prod(p, p);
        }
        return r;
    }
    if (x.re == 0.0 && x.im == 0.0) return cx(0.0, 0.0);
    {
        double vabs = bl_hypot(x.re, x.im), len = bl_pow(vabs, (double)n), phase = bl_atan2(x.im, x.re) * (double)n;
        return cx(len * bl_cos(phase), len * bl_sin(phase));
    }
}

/* sum(c * zi ** k for k, c in enumerate([0.0] * m + coeffs)) (the m leading zeros add +-0: skipped) */
static Cx py_polyval(const double *c, int n, int m, Cx zi)
{
    Cx sum = cx(0.0, 0.0);
    int k;
    for (k = 0; k < n; k++) {
        Cx p = py_powi(zi, (long)m + k);
        Cx t = cx(c[k] * p.re - 0.0 * p.im, c[k] * p.im + 0.0 * p.re); /* float * complex */
        sum = cx(sum.re + t.re, sum.im + t.im);
    }
    return sum;
}

/* adaptive._freq(num, den, z) */
static Cx freq_at(const double *num, int nn, const double *den, int nd, int m_num, Cx z)
{
    Cx zi = py_quot(cx(1.0, 0.0), z);
    return py_quot(py_polyval(num, nn, m_num, zi), py_polyval(den, nd, 0, zi));
}

/* adaptive._first_order */
static void first_order(Filt *f, int low, double f_hz, double dt)
{
    double k = bl_tan(3.141592653589793 * f_hz * dt), num[2], den[2];
    if (low) { num[0] = k / (1 + k); num[1] = k / (1 + k); }
    else { num[0] = 1 / (1 + k); num[1] = -1 / (1 + k); }
    den[0] = 1.0;
    den[1] = (k - 1) / (1 + k);
    filt_init(f, num, 2, den, 2);
}

/* AdaptiveRejection.__init__ (+ FrequencyTracker, LineObserver), after robust_init built the wide RDOB */
static void adaptive_init(State *s)
{
    const blc_Config *c = &s->cfg;
    double dt = c->dt;
    int i;
    for (i = 0; i < 2; i++) {
        RobustAxis *ax = &s->ra[i];
        Adapt *ad = &ax->ad;
        const double *nqn = rdob_poly(c, 1, i, 0), *nqd = rdob_poly(c, 1, i, 1);
        const double *nkn = rdob_poly(c, 1, i, 2), *nkd = rdob_poly(c, 1, i, 3);
        const double *wqn = robust_poly(c, i, 0), *wqd = robust_poly(c, i, 1);
        int k;
        memset(ad, 0, sizeof *ad);
        if (ax->obs.kind != OBS_RDOB) { /* AdaptiveController builds the wide RDOB whatever robust_observer */
            const double *kn = robust_poly(c, i, 2), *kd = robust_poly(c, i, 3);
            rdob_init(&ax->obs, kn, trimmed(kn, BLC_ROBUST_TAPS), kd, trimmed(kd, BLC_ROBUST_TAPS),
                      wqn, trimmed(wqn, BLC_ROBUST_TAPS), wqd, trimmed(wqd, BLC_ROBUST_TAPS));
        }
        rdob_init(&ad->narrow, nkn, trimmed(nkn, BLC_ADAPTIVE_TAPS), nkd, trimmed(nkd, BLC_ADAPTIVE_TAPS),
                  nqn, trimmed(nqn, BLC_ADAPTIVE_TAPS), nqd, trimmed(nqd, BLC_ADAPTIVE_TAPS));
        ad->nqn_num = trimmed(nqn, BLC_ADAPTIVE_TAPS);
        ad->nqn_den = trimmed(nqd, BLC_ADAPTIVE_TAPS);
        ad->nqw_num = trimmed(wqn, BLC_ROBUST_TAPS);
        ad->nqw_den = trimmed(wqd, BLC_ROBUST_TAPS);
        for (k = 0; k < ad->nqn_num; k++) ad->qn_num[k] = nqn[k];
        for (k = 0; k < ad->nqn_den; k++) ad->qn_den[k] = nqd[k];
        for (k = 0; k < ad->nqw_num; k++) ad->qw_num[k] = wqn[k];
        for (k = 0; k < ad->nqw_den; k++) ad->qw_den[k] = wqd[k];
        /* FrequencyTracker(f_init, f_min, f_max, rho_acquire, forget, p_max, power_tc, dt, rho_gate) */
        ad->rho = c->adaptive_rho_acquire;
        ad->lam = c->adaptive_forget;
        ad->p_max = c->adaptive_p_max;
        ad->rho_gate = c->adaptive_rho_gate;
        ad->a_lo = -2.0 * bl_cos(2 * 3.141592653589793 * c->adaptive_f_min * dt);
        ad->a_hi = -2.0 * bl_cos(2 * 3.141592653589793 * c->adaptive_f_max * dt);
        ad->a = -2.0 * bl_cos(2 * 3.141592653589793 * c->adaptive_f_init * dt);
        ad->P = c->adaptive_p_max;
        ad->tbeta = -bl_expm1(-dt / c->adaptive_power_tc);
        ad->tbeta_fast = -bl_expm1(-dt / c->adaptive_shut_tc);
        ad->rho_lock = c->adaptive_rho;
        ad->rho_acquire = c->adaptive_rho_acquire;
        ad->line_r = bl_exp(-dt / c->adaptive_line_tc);
        ad->line_r0 = bl_exp(-dt / c->adaptive_dc_tc);
        ad->line_r_lock = ad->line_r;
        ad->line_r_fast = bl_exp(-dt / c->adaptive_line_tc_fast);
        first_order(&ad->hp, 0, c->adaptive_bp_low_hz, dt);
        first_order(&ad->lp, 1, c->adaptive_bp_high_hz, dt);
        ad->gate_on = c->adaptive_gate_on;
        ad->gate_off = c->adaptive_gate_off;
        ad->g_beta = -bl_expm1(-dt / c->adaptive_gate_tc);
        ad->g_shut = -bl_expm1(-dt / c->adaptive_shut_tc);
        ad->f_beta = -bl_expm1(-dt / c->adaptive_freq_tc);
        ad->theta = bl_acos(-0.5 * ad->a);
        ad->qn0 = freq_at(ad->qn_num, ad->nqn_num, ad->qn_den, ad->nqn_den, s->m, cx(1.0, 0.0)).re;
        ad->qw0 = freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, s->m, cx(1.0, 0.0)).re;
    }
}

/* FrequencyTracker.update */
static void tracker_update(Adapt *t, double x)
{
    double rho = t->rho, a = t->a, v, e, phi, P, k, rg, w, e_gate, b;
    v = x - rho * a * t->v1 - rho * rho * t->v2;
    e = v + t->v2 + a * t->v1; /* (A4) */
    phi = t->v1;
    P = t->P;
    k = P * phi / (t->lam + phi * P * phi);
    a -= k * e; /* (A5) */
    P = (P - k * phi * P) / t->lam;
    t->P = P < t->p_max ? P : t->p_max;
    t->a = a < t->a_lo ? t->a_lo : a > t->a_hi ? t->a_hi : a;
    t->v2 = t->v1;
    t->v1 = v;
    rg = t->rho_gate;
    a = t->a; /* the gate's notch (A9) */
    w = x - rg * a * t->u1 - rg * rg * t->u2;
    e_gate = w + t->u2 + a * t->u1;
    t->u2 = t->u1;
    t->u1 = w;
    b = t->tbeta;
    t->px += b * (x * x - t->px);
    t->pe += b * (e_gate * e_gate - t->pe);
    t->pf += t->tbeta_fast * (e_gate * e_gate - t->pf);
}

/* LineObserver.update: the phasor and the constant after the measurement update into x1, x2, x0; advances
 * the state */
static void line_update(Adapt *o, double m, double theta, Cx q, double q0, double *x1o, double *x2o, double *x0o)
{
    double c = bl_cos(theta), s = bl_sin(theta), h1 = q.re, h2 = -q.im, hh = h1 * h1 + h2 * h2;
    double x1 = o->x1, x2 = o->x2, x0 = o->x0;
    if (s > 1e-9 && hh > 1e-12 && q0 != 0.0) {
        double r = o->line_r, r0 = o->line_r0;
        double w = (1.0 - 2.0 * r * c + r * r) * (1.0 - r0) / (2.0 * (1.0 - c)); /* (A8) */
        double alpha = (2.0 * c + 1.0) - (2.0 * r * c + r0) - w;
        double b = (w - (1.0 - r * r * r0) + c * alpha) / s;
        double v1 = (h1 * alpha + h2 * b) / hh;
        double v2 = (h2 * alpha - h1 * b) / hh;
        double l1 = c * v1 + s * v2, l2 = -s * v1 + c * v2;
        double eps = m - (h1 * x1 + h2 * x2 + q0 * x0);
        x1 += l1 * eps;
        x2 += l2 * eps;
        x0 += (w / q0) * eps;
    }
    o->x1 = c * x1 - s * x2; /* (A6) */
    o->x2 = s * x1 + c * x2;
    o->x0 = x0;
    *x1o = x1;
    *x2o = x2;
    *x0o = x0;
}

/* AdaptiveRejection.update -> d_c (eq. A11) */
static double adaptive_update(RobustAxis *ax, double y, int m)
{
    Adapt *ad = &ax->ad;
    double dw = obs_update(&ax->obs, y), dn = obs_update(&ad->narrow, y), th, x1, x2, x0, hx_n, r, target, g;
    Cx z, qn;
    ad->rho = ad->rho_acquire + (ad->rho_lock - ad->rho_acquire) * ad->g; /* (A5b) */
    tracker_update(ad, filt_step(&ad->lp, filt_step(&ad->hp, dw)));
    ad->theta += ad->f_beta * (bl_acos(-0.5 * ad->a) - ad->theta); /* (A5c) */
    th = ad->theta;
    z = cx(bl_cos(th), bl_sin(th)); /* cmath.exp(1j * th) */
    qn = freq_at(ad->qn_num, ad->nqn_num, ad->qn_den, ad->nqn_den, m, z);
    ad->line_r = ad->line_r_fast + (ad->line_r_lock - ad->line_r_fast) * ad->g; /* (A8c) */
    line_update(ad, dw, th, freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, m, z), ad->qw0, &x1, &x2, &x0);
    hx_n = qn.re * x1 - qn.im * x2 + ad->qn0 * x0;
    r = ad->px > 0.0 ? (ad->pe > ad->pf ? ad->pe : ad->pf) / ad->px : 1.0; /* (A9), (A10b) */
    target = (ad->gate_off - r) / (ad->gate_off - ad->gate_on);
    target = target < 0.0 ? 0.0 : target > 1.0 ? 1.0 : target;
    ad->g += (target < ad->g ? ad->g_shut : ad->g_beta) * (target - ad->g); /* (A10), shuts fast (A10b) */
    g = ad->g;
    ad->d_c = (1.0 - g) * dw + g * (dn + x1 + x0 - hx_n); /* (A11) */
    return ad->d_c;
}

/* RobustController._decrement */
static double robust_decrement(const State *st, double s)
{
    const blc_Config *p = &st->cfg;
    double a = fabs(s), x = s / p->robust_phi, sat = x > 1.0 ? 1.0 : x < -1.0 ? -1.0 : x;
    double gain = 1.0 + st->beta;
    double dec = gain * p->dt * (p->robust_k1 * s + (p->robust_k2 * bl_pow(a, p->robust_alpha1) +
                                                     p->robust_k3 * bl_pow(a, p->robust_alpha2)) * sat);
    double lim = a / (double)p->robust_horizon;
    return dec > lim ? lim : dec < -lim ? -lim : dec;
}

/* RobustController._step + AxisController.step (divergence: hold the finite outputs, 0 for the others) */
static int robust_step(State *st, const blc_Inputs *in)
{
    const blc_Config *c = &st->cfg;
    double *tail = tail_of(st);
    const double ym[2] = {BLC_AXIS_FIELD(in, y, 0), BLC_AXIS_FIELD(in, y, 1)};
    const double enc[2] = {BLC_AXIS_FIELD(in, enc, 0), BLC_AXIS_FIELD(in, enc, 1)};
    double y_hat[2], th_r[2], u_ff[2], dev_free[2], mis[2], x_now[2], x_free[2], s_now[2], uc[2];
    double out[2][5], beta = st->beta, cc = c->robust_c, bound = c->divergence_bound;
    int i, h = c->robust_horizon, d = st->d;
    for (i = 0; i < 2; i++) {
        RobustAxis *ax = &st->ra[i];
        Nominal *m = &ax->smith, *r = &ax->ref;
        double *hist = tail + ax->hist, mm, th, om, uff;
        /* SmithPredictor.predict */
        mm = ym[i] - hist[d];
        ax->mismatch = ax->pole * ax->mismatch + (1.0 - ax->pole) * mm;
        y_hat[i] = m->theta + ax->mismatch;
        /* ReferenceModel.step(yr_next) */
        th = r->theta;
        om = r->omega;
        uff = (in->yr_next - r->theta - r->a12 * r->omega) / r->b1;
        nominal_advance(r, uff);
        th_r[i] = th;
        u_ff[i] = uff;
        dev_free[i] = (m->theta - th) + ax->free * (m->omega - om);
    }
    for (i = 0; i < 2; i++) mis[i] = y_hat[i] - st->ra[i].smith.theta;
    for (i = 0; i < 2; i++) x_now[i] = (st->ra[i].smith.theta - th_r[i]) + mis[i];
    for (i = 0; i < 2; i++) x_free[i] = dev_free[i] + mis[i];
    for (i = 0; i < 2; i++) {
        int p = 1 - i;
        double e = -(1.0 + beta) * x_now[i] + beta * x_now[p];
        double s = cc * e;
        double target = (s - (double)h * robust_decrement(st, s)) / cc;
        s_now[i] = s;
        uc[i] = (-(1.0 + beta) * x_free[i] + beta * x_free[p] - target) / ((1.0 + beta) * st->ra[i].gh);
    }
    for (i = 0; i < 2; i++) {
        RobustAxis *ax = &st->ra[i];
        double *hist = tail + ax->hist;
        int adaptive = c->preset == BLC_PRESET_ADAPTIVE;
        double uf = u_ff[i] + uc[i], dh = adaptive ? adaptive_update(ax, enc[i], st->m) : obs_update(&ax->obs, enc[i]);
        double u = uf - dh;
        if (adaptive) { /* InputDelayed(AdaptiveRejection).apply: both RDOBs get u(k - m) */
            double ud = fifo_shift(tail + ax->obs.fifo, st->m, u);
            obs_apply(&ax->obs, tail, 0, ud);
            obs_apply(&ax->ad.narrow, tail, 0, ud);
        } else {
            obs_apply(&ax->obs, tail, st->m, u);
        }
        /* SmithPredictor.advance: model.advance(v); hist.pop(); hist.insert(0, theta) */
        nominal_advance(&ax->smith, uf);
        memmove(hist + 1, hist, (size_t)d * sizeof *hist);
        hist[0] = ax->smith.theta;
        out[i][0] = u; out[i][1] = uf; out[i][2] = dh; out[i][3] = y_hat[i]; out[i][4] = s_now[i];
    }
    for (i = 0; i < 2; i++) st->ra[i].uc = uc[i];
    return latch(st, out, bound);
}

/* ------------------------------------------------------------- public API */

int blc_init(void *state, const blc_Config *cfg, char *why, size_t why_len)
{
    State *s = (State *)state;
    int ok, rc;
    size_t n;
    if (why && why_len) why[0] = 0;
    if (!state || !cfg) { WHY("no state or config"); return BLC_REFUSED; }
    memset(s, 0, sizeof *s);
    if (cfg->preset != BLC_PRESET_PAPER && cfg->preset != BLC_PRESET_ROBUST && cfg->preset != BLC_PRESET_ADAPTIVE) {
        WHY("%s = %d must be one of %s", NAME(preset), cfg->preset, BLC_PRESET_ALLOWED);
        return BLC_REFUSED;
    }
    s->cfg = *cfg;
    rc = cfg->preset == BLC_PRESET_PAPER ? paper_validate(s, why, why_len) : robust_check(s, why, why_len);
    if (rc == BLC_OK) rc = designs_check(cfg, why, why_len);
    if (rc != BLC_OK) return BLC_REFUSED;
    n = tail_doubles(cfg, &ok);
    if (!ok) {
        WHY("%s = %d, %s = %d: more than %d samples of history", NAME(delay), cfg->delay, NAME(encoder_delay),
            cfg->encoder_delay, MAX_DELAY);
        return BLC_REFUSED;
    }
    s->d = cfg->delay;
    s->m = cfg->encoder_delay;
    s->n_tail = n;
    memset(tail_of(s), 0, n * sizeof(double));
    if (cfg->preset == BLC_PRESET_PAPER) paper_init(s);
    else robust_init(s);
    if (cfg->preset == BLC_PRESET_ADAPTIVE) adaptive_init(s);
    s->magic = MAGIC;
    return BLC_OK;
}

int blc_step(void *state, const blc_Inputs *in, double t, blc_Outputs *out, char *why, size_t why_len)
{
    State *s = (State *)state;
    int ok;
    if (why && why_len) why[0] = 0;
    if (!s || s->magic != MAGIC || !in) { WHY("the controller is not initialized"); return BLC_REFUSED; }
    if (s->status) {
        if (out) *out = s->out;
        diverged_why(s, t, why, why_len);
        return BLC_DIVERGED;
    }
    ok = s->cfg.preset == BLC_PRESET_PAPER ? paper_step(s, in) : robust_step(s, in);
    if (!ok) {
        s->status = 1;
        s->out.status = 1;
    }
    if (out) *out = s->out;
    if (!ok) {
        diverged_why(s, t, why, why_len);
        return BLC_DIVERGED;
    }
    return BLC_OK;
}

void blc_outputs(const void *state, blc_Outputs *out)
{
    const State *s = (const State *)state;
    if (!out) return;
    if (!s || s->magic != MAGIC) { memset(out, 0, sizeof *out); return; }
    *out = s->out;
}

const blc_Config *blc_config(const void *state)
{
    const State *s = (const State *)state;
    return (s && s->magic == MAGIC) ? &s->cfg : NULL;
}

static int obs_valid(const Obs *o, size_t n_tail, int m)
{
    if (o->kind < OBS_NONE || o->kind > OBS_DOB) return 0;
    if (o->f1.n < 0 || o->f1.n >= MAXN || o->f2.n < 0 || o->f2.n >= MAXN || o->sh.n < 0 || o->sh.n >= MAXN) return 0;
    return o->fifo <= n_tail && (size_t)m <= n_tail - o->fifo;
}

static int span_valid(size_t off, size_t len, size_t n_tail) { return off <= n_tail && len <= n_tail - off; }

int blc_state_valid(const void *state, size_t size)
{
    const State *s = (const State *)state;
    int ok, i;
    size_t n;
    if (!s || size < sizeof(State) || s->magic != MAGIC) return 0;
    n = tail_doubles(&s->cfg, &ok);
    if (!ok || n != s->n_tail || size != sizeof(State) + n * sizeof(double)) return 0;
    if (s->d != s->cfg.delay || s->m != s->cfg.encoder_delay || (s->status != 0 && s->status != 1)) return 0;
    for (i = 0; i < 2; i++) {
        if (s->cfg.preset == BLC_PRESET_PAPER) {
            const PaperAxis *ax = &s->pa[i];
            size_t nh = (size_t)(NY + s->d + 1);
            if (!obs_valid(&ax->obs, n, s->m) || !span_valid(ax->c_now, nh, n) || !span_valid(ax->c_next, nh, n) ||
                !span_valid(ax->hist, nh, n))
                return 0;
        } else {
            const RobustAxis *ax = &s->ra[i];
            if (!obs_valid(&ax->obs, n, s->m) || !span_valid(ax->hist, (size_t)s->d + 1, n) ||
                s->cfg.robust_horizon < 1)
                return 0;
            if (s->cfg.preset == BLC_PRESET_ADAPTIVE &&
                (!obs_valid(&ax->ad.narrow, n, 0) || ax->ad.hp.n != 1 || ax->ad.lp.n != 1 || ax->ad.nqn_num < 1 ||
                 ax->ad.nqn_num > MAXN || ax->ad.nqn_den < 1 || ax->ad.nqn_den > MAXN || ax->ad.nqw_num < 1 ||
                 ax->ad.nqw_num > MAXN || ax->ad.nqw_den < 1 || ax->ad.nqw_den > MAXN))
                return 0;
        }
    }
    return 1;
}

/* the field named `name` (a scalar, or element *k of a block "<name>_<k>"), NULL if there is none */
static const BLCField *field_named(const char *name, int *k)
{
    int i;
    for (i = 0; i < BLC_NFIELDS; i++) {
        const BLCField *f = &BLC_FIELDS[i];
        size_t n = strlen(f->name);
        const char *d;
        if (strncmp(name, f->name, n)) continue;
        if (!name[n] && f->n == 1) { *k = 0; return f; }
        if (name[n] != '_' || !name[n + 1] || (name[n + 1] == '0' && name[n + 2])) continue;
        for (*k = 0, d = name + n + 1; *d >= '0' && *d <= '9' && *k < f->n; d++) *k = 10 * *k + (*d - '0');
        if (!*d && *k < f->n) return f;
    }
    return NULL;
}

/* 1 if `preset` does not read a field of BLCField.reads class `reads` (fmu_src _ignored) */
static int ignored_in(int preset, int reads)
{
    if (preset == BLC_PRESET_PAPER) return reads == 2 || reads == 3;
    if (preset == BLC_PRESET_ADAPTIVE) return reads == 1;
    return reads == 1 || reads == 3;
}

/* fmu_src BilateralController.retune for one parameter: the paper preset's CompoundController.set_beta /
 * set_gains, the robust and adaptive presets' RobustController.set_beta / set_gains (_replace_params) */
int blc_retune(void *state, const char *name, double value, char *why, size_t why_len)
{
    State *s = (State *)state;
    blc_Config *c;
    const BLCField *f;
    double *field, old;
    int k = 0, rc;
    if (why && why_len) why[0] = 0;
    if (!s || s->magic != MAGIC || !name) { WHY("the controller is not initialized"); return BLC_REFUSED; }
    c = &s->cfg;
    f = field_named(name, &k);
    if (f && ignored_in(c->preset, f->reads)) {
        WHY("%s is ignored in the %s preset (a parameter of the other preset)", name, BLC_PRESET_ITEM[c->preset]);
        return BLC_IGNORED;
    }
    if (!f || !f->tunable || f->is_int) { WHY("%s cannot be changed while running", name); return BLC_REFUSED; }
    field = (double *)(void *)((char *)c + f->offset) + k;
    old = *field;
    *field = value;
    if (c->preset == BLC_PRESET_PAPER)
        rc = f->gain_axis < 0 ? paper_ranges(c, why, why_len) : gains_validate(c, f->gain_axis, why, why_len);
    else
        rc = robust_validate(c, why, why_len);
    if (rc) { *field = old; return BLC_REFUSED; }
    if (c->preset != BLC_PRESET_PAPER) {
        s->beta = c->beta;
    } else if (f->gain_axis < 0) {
        s->beta = coupling(c);
    } else {
        Gains g = gains_of(c, f->gain_axis);
        paper_set_gains(&s->pa[f->gain_axis], &g, c);
    }
    return BLC_OK;
}
