/* BilateralController algorithm: the paper preset (bilateral.control.nsmp.CompoundController): the GPC
 * predictor (gpc.py), the gains, the checks, the set-up and the step.  See blc_internal.h. */
#include "blc_internal.h"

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

Gains blc_gains_of(const blc_Config *c, int axis)
{
    Gains g;
#define GAIN(f) g.f = BLC_AXIS_FIELD(c, f, axis);
    BLC_AXIS_GAINS(GAIN)
#undef GAIN
    return g;
}

/* nsmp.AxisGains.validate, with the FMU names (alpha_s for scan_mirror.alpha): the declared ranges
 * (BilateralController_ranges.h, generated from bilateral.parameters.paper.AXIS_GAINS) */
int blc_gains_validate(const blc_Config *c, int axis, char *why, size_t why_len)
{
    if (axis == 0) {
        BLR_GAINS_s(BLR_CHECK, c)
    } else {
        BLR_GAINS_I(BLR_CHECK, c)
    }
    return BLC_OK;
}

/* nsmp._Axis.set_gains (with ReachingLaw's cached products) */
void blc_paper_set_gains(PaperAxis *ax, const Gains *g, const blc_Config *cfg)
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
double blc_coupling(const blc_Config *c)
{
    return c->structure == BLC_STRUCTURE_BILATERAL ? c->beta : 0.0;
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
        if (blc_check_finite_block(c->dob_q_num, BLC_DOB_TAPS, NAME(dob_q_num), why, why_len)) return BLC_REFUSED;
        if (blc_check_finite_block(c->dob_q_den, BLC_DOB_TAPS, NAME(dob_q_den), why, why_len)) return BLC_REFUSED;
        if (c->dob_q_den[0] == 0.0) {
            WHY("%s_0 must be non-zero (the denominator must start with a non-zero coefficient)", NAME(dob_q_den));
            return BLC_REFUSED;
        }
        o->kind = OBS_DOB;
        blc_filt_init(&o->f1, a, 3, b, 2);
        blc_filt_init(&o->f2, c->dob_q_num, BLC_DOB_TAPS, c->dob_q_den, BLC_DOB_TAPS);
    } else {
        const double *qn = BLC_AXIS_FIELD(c, rdob_q_num, axis), *qd = BLC_AXIS_FIELD(c, rdob_q_den, axis);
        const double *kn = BLC_AXIS_FIELD(c, rdob_ks_num, axis), *kd = BLC_AXIS_FIELD(c, rdob_ks_den, axis);
        int nqn = blc_trimmed(qn, BLC_PAPER_TAPS), nqd = blc_trimmed(qd, BLC_PAPER_TAPS);
        int nkn = blc_trimmed(kn, BLC_PAPER_TAPS), nkd = blc_trimmed(kd, BLC_PAPER_TAPS);
        if (blc_check_denominators(c, qd, kd, why, why_len)) return BLC_REFUSED;
        /* RDOB._floats order: ks_num, q_num, ks_den, q_den */
        if (blc_check_finite_block(kn, nkn, blc_name_at(c, kn), why, why_len)) return BLC_REFUSED;
        if (blc_check_finite_block(qn, nqn, blc_name_at(c, qn), why, why_len)) return BLC_REFUSED;
        if (blc_check_finite_block(kd, nkd, blc_name_at(c, kd), why, why_len)) return BLC_REFUSED;
        if (blc_check_finite_block(qd, nqd, blc_name_at(c, qd), why, why_len)) return BLC_REFUSED;
        if (qn[0] / qd[0] != 0.0) { /* Filter.strictly_proper: b[0] == 0 after normalisation */
            WHY("%s_0 = %s: Q must be strictly proper (q_num[0] == 0): G contains z^-1", blc_name_at(c, qn),
                REPR(rb, qn[0]));
            return BLC_REFUSED;
        }
        blc_rdob_init(o, kn, nkn, kd, nkd, qn, nqn, qd, nqd);
    }
    return BLC_OK;
}

/* ControllerConfig.validate: the declared ranges (BilateralController_ranges.h, generated from
 * bilateral.parameters.paper.CONTROLLER) */
int blc_paper_ranges(const blc_Config *c, char *why, size_t why_len)
{
    BLR_PAPER(BLR_CHECK, c)
    return BLC_OK;
}

/* fmu_src BilateralController._setup_paper -> CompoundController.__init__: the checks, in the
 * Python order (they touch the header only: the tail may not exist for a refused config) */
int blc_paper_validate(State *s, char *why, size_t why_len)
{
    const blc_Config *c = &s->cfg;
    int i;
#define ENUM(f, n, allowed) blc_check_enum(c->f, n, NAME(f), allowed, why, why_len) ||
    if (BLC_PAPER_ENUMS(ENUM) 0) return BLC_REFUSED;
#undef ENUM
    for (i = 0; i < 2; i++)
        if (paper_observer(s, i, why, why_len)) return BLC_REFUSED;
    if (blc_paper_ranges(c, why, why_len)) return BLC_REFUSED;
    for (i = 0; i < 2; i++) {
        if (blc_gains_validate(c, i, why, why_len)) return BLC_REFUSED;
        if (BLC_AXIS_FIELD(c, b0, i) == 0.0) { WHY("%s must be non-zero", AXIS_NAME(c, b0, i)); return BLC_REFUSED; }
    }
    return BLC_OK;
}

/* the construction part of CompoundController.__init__ (after paper_validate) */
void blc_paper_init(State *s)
{
    const blc_Config *c = &s->cfg;
    double *tail = tail_of(s);
    size_t off = 0;
    int i, d = c->delay, m = c->encoder_delay;
    s->beta = blc_coupling(c);
    for (i = 0; i < 2; i++) {
        PaperAxis *ax = &s->pa[i];
        double a[3], b[2];
        Gains g = blc_gains_of(c, i);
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
        blc_paper_set_gains(ax, &g, c);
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

/* CompoundController._step (+ AxisController.step: latch) */
int blc_paper_step(State *s, const blc_Inputs *in)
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
        dh[i] = blc_obs_update(&ax->obs, enc[i]);
        u[i] = uf[i] - dh[i];
        out[i][0] = u[i]; out[i][1] = uf[i]; out[i][2] = dh[i]; out[i][3] = y_now[i]; out[i][4] = sv[i];
        if (ax->gpc) { /* push_increment: h.pop(); h.insert(n_y, du) */
            double *h = tail + ax->hist;
            memmove(h + NY + 1, h + NY, (size_t)d * sizeof *h);
            h[NY] = du[i];
        } else {
            ax->os_u_prev += du[i];
        }
        blc_obs_apply(&ax->obs, tail, s->m, u[i]);
        ax->uf = uf[i];
    }
    return blc_latch(s, out, bound);
}
