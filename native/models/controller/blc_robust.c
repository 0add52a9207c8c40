/* BilateralController algorithm: the robust preset (bilateral.control.robust.RobustController): the nominal
 * model, the filter checks (residual, pole radius), the set-up and the step.  See blc_internal.h. */
#include "blc_internal.h"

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
void blc_nominal_advance(Nominal *m, double v)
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
int blc_robust_validate(const blc_Config *c, char *why, size_t why_len)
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


/* the filter checks of robust.design_from_fmu, on the robust_rdob_* blocks or (narrow) on the adaptive_rdob_*
 * ones, worded as adaptive.design_from_fmu rewords them */
static int rdob_check(const blc_Config *c, int narrow, char *why, size_t why_len)
{
    char rb[40];
    const char *hint = narrow ? BLC_SYNTHESISE_ADAPTIVE : BLC_SYNTHESISE_ROBUST;
    int taps = narrow ? BLC_ADAPTIVE_TAPS : BLC_ROBUST_TAPS, i, k;
    for (i = 0; i < 2 && c->robust_observer; i++) {
        const double *qn = blc_rdob_poly(c, narrow, i, 0), *qd = blc_rdob_poly(c, narrow, i, 1);
        const double *kn = blc_rdob_poly(c, narrow, i, 2), *kd = blc_rdob_poly(c, narrow, i, 3);
        int nqn = blc_trimmed(qn, taps), nqd = blc_trimmed(qd, taps);
        int nkn = blc_trimmed(kn, taps), nkd = blc_trimmed(kd, taps);
        int block = narrow ? (i ? BLD_adaptive_I : BLD_adaptive_s) : (i ? BLD_robust_I : BLD_robust_s);
        double r;
        if (blc_designed_for(c, block, why, why_len)) return BLC_REFUSED;
        if (blc_check_denominators(c, qd, kd, why, why_len)) return BLC_REFUSED;
        if (qn[0] != 0.0) {
            WHY("%s_0 = %s must be 0 (Q = GK/(1+GK) is strictly proper)", blc_name_at(c, qn), REPR(rb, qn[0]));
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
                WHY("%s_*: the RDOB filter is unstable (pole radius %.6g)", blc_name_at(c, p), radius);
                return BLC_REFUSED;
            }
        }
        /* RDOB._floats: the face refuses non-finite values; an inf that slipped through is refused here */
        for (k = 0; k < 4; k++) {
            const double *p = blc_rdob_poly(c, narrow, i, k);
            if (blc_check_finite_block(p, blc_trimmed(p, taps), blc_name_at(c, p), why, why_len)) return BLC_REFUSED;
        }
    }
    return BLC_OK;
}

/* robust.design_from_fmu (+ adaptive.design_from_fmu) and the checks of RobustController.__init__ (header only) */
int blc_robust_check(State *s, char *why, size_t why_len)
{
    const blc_Config *c = &s->cfg;
    if (blc_robust_validate(c, why, why_len)) return BLC_REFUSED;
    if (rdob_check(c, 0, why, why_len)) return BLC_REFUSED;
    if (c->preset != BLC_PRESET_ADAPTIVE) return BLC_OK;
    if (blc_adaptive_validate(c, why, why_len)) return BLC_REFUSED;
    return rdob_check(c, 1, why, why_len);
}

/* RobustController.__init__ (after robust_check) */
void blc_robust_init(State *s)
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
            const double *qn = blc_robust_poly(c, i, 0), *qd = blc_robust_poly(c, i, 1);
            const double *kn = blc_robust_poly(c, i, 2), *kd = blc_robust_poly(c, i, 3);
            blc_rdob_init(&ax->obs, kn, blc_trimmed(kn, BLC_ROBUST_TAPS), kd, blc_trimmed(kd, BLC_ROBUST_TAPS),
                      qn, blc_trimmed(qn, BLC_ROBUST_TAPS), qd, blc_trimmed(qd, BLC_ROBUST_TAPS));
        } else {
            ax->obs.kind = OBS_NONE;
        }
        for (k = 0; k < h; k++) {
            cw += ax->smith.a12 * pw;
            pw *= ax->smith.p;
        }
        nominal_init(&m0, K, tau, c->dt);
        for (k = 0; k < h; k++) blc_nominal_advance(&m0, 1.0);
        ax->gh = m0.theta;
        ax->free = cw;
        ax->uc = 0.0;
    }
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
int blc_robust_step(State *st, const blc_Inputs *in)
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
        blc_nominal_advance(r, uff);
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
        double uf = u_ff[i] + uc[i],
               dh = adaptive ? blc_adaptive_update(ax, &st->ra[1 - i], enc[i], st->m)
                               : blc_obs_update(&ax->obs, enc[i]);
        double u = uf - dh;
        if (adaptive) { /* InputDelayed(AdaptiveRejection).apply: both RDOBs get u(k - m) */
            blc_adaptive_apply(ax, tail, blc_fifo_shift(tail + ax->obs.fifo, st->m, u));
        } else {
            blc_obs_apply(&ax->obs, tail, st->m, u);
        }
        /* SmithPredictor.advance: model.advance(v); hist.pop(); hist.insert(0, theta) */
        blc_nominal_advance(&ax->smith, uf);
        memmove(hist + 1, hist, (size_t)d * sizeof *hist);
        hist[0] = ax->smith.theta;
        out[i][0] = u; out[i][1] = uf; out[i][2] = dh; out[i][3] = y_hat[i]; out[i][4] = s_now[i];
    }
    for (i = 0; i < 2; i++) st->ra[i].uc = uc[i];
    return blc_latch(st, out, bound);
}
