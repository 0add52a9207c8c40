/* BilateralController algorithm: the adaptive preset's AdaptiveRejection (bilateral.control.adaptive): its
 * checks, CPython's complex arithmetic for the gains, the frequency tracker, the line observer and the
 * gate.  See blc_internal.h. */
#include "blc_internal.h"

/* adaptive.AdaptiveParameters.validate(names=FMU_NAMES), the adaptive fields (after the robust ones):
 * first each declared range in declaration order (BilateralController_ranges.h, from
 * bilateral.parameters.adaptive), then the relations between the fields, as the Python edition does */
int blc_adaptive_validate(const blc_Config *c, char *why, size_t why_len)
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
    REL(adaptive_resid_low_hz, c->adaptive_resid_low_hz < c->adaptive_resid_high_hz, "< %s",
        NAME(adaptive_resid_high_hz))
    REL(adaptive_resid_high_hz, c->adaptive_resid_high_hz < nyq, "< 1/(2 %s)", NAME(dt))
    REL(adaptive_resid_on, c->adaptive_resid_on < c->adaptive_resid_off, "< %s", NAME(adaptive_resid_off))
#undef REL
    return BLC_OK;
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
    blc_filt_init(f, num, 2, den, 2);
}

/* AdaptiveRejection.__init__ (+ FrequencyTracker, LineObserver), after robust_init built the wide RDOB */
void blc_adaptive_init(State *s)
{
    const blc_Config *c = &s->cfg;
    double dt = c->dt;
    int i;
    for (i = 0; i < 2; i++) {
        RobustAxis *ax = &s->ra[i];
        Adapt *ad = &ax->ad;
        const double *nqn = blc_rdob_poly(c, 1, i, 0), *nqd = blc_rdob_poly(c, 1, i, 1);
        const double *nkn = blc_rdob_poly(c, 1, i, 2), *nkd = blc_rdob_poly(c, 1, i, 3);
        const double *wqn = blc_robust_poly(c, i, 0), *wqd = blc_robust_poly(c, i, 1);
        int k;
        memset(ad, 0, sizeof *ad);
        if (ax->obs.kind != OBS_RDOB) { /* AdaptiveController builds the wide RDOB whatever robust_observer */
            const double *kn = blc_robust_poly(c, i, 2), *kd = blc_robust_poly(c, i, 3);
            blc_rdob_init(&ax->obs, kn, blc_trimmed(kn, BLC_ROBUST_TAPS), kd, blc_trimmed(kd, BLC_ROBUST_TAPS),
                      wqn, blc_trimmed(wqn, BLC_ROBUST_TAPS), wqd, blc_trimmed(wqd, BLC_ROBUST_TAPS));
        }
        blc_rdob_init(&ad->narrow, nkn, blc_trimmed(nkn, BLC_ADAPTIVE_TAPS), nkd, blc_trimmed(nkd, BLC_ADAPTIVE_TAPS),
                  nqn, blc_trimmed(nqn, BLC_ADAPTIVE_TAPS), nqd, blc_trimmed(nqd, BLC_ADAPTIVE_TAPS));
        ad->nqn_num = blc_trimmed(nqn, BLC_ADAPTIVE_TAPS);
        ad->nqn_den = blc_trimmed(nqd, BLC_ADAPTIVE_TAPS);
        ad->nqw_num = blc_trimmed(wqn, BLC_ROBUST_TAPS);
        ad->nqw_den = blc_trimmed(wqd, BLC_ROBUST_TAPS);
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
        first_order(&ad->rl1, 1, c->adaptive_resid_low_hz, dt); /* the residual gate (A12)-(A13) */
        first_order(&ad->rl2, 1, c->adaptive_resid_low_hz, dt);
        first_order(&ad->rh, 0, c->adaptive_resid_high_hz, dt);
        ad->resid_on = c->adaptive_resid_on;
        ad->resid_off = c->adaptive_resid_off;
        ad->resid_max = c->adaptive_resid_max;
        ad->b_beta = -bl_expm1(-dt / c->adaptive_resid_tc);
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

/* AdaptiveRejection.update -> d_c (eq. A11); peer: the other axis (its residual gate, A13b) */
double blc_adaptive_update(RobustAxis *ax, const RobustAxis *peer, double y, int m)
{
    Adapt *ad = &ax->ad;
    double dw = blc_obs_update(&ax->obs, y), dn = blc_obs_update(&ad->narrow, y), th, x1, x2, x0, hx_n, hx_w, r, target, g;
    double r_n, r_w, delta, lo, hi, rb, tb, b;
    Cx z, qn, qw;
    ad->rho = ad->rho_acquire + (ad->rho_lock - ad->rho_acquire) * ad->g; /* (A5b) */
    tracker_update(ad, blc_filt_step(&ad->lp, blc_filt_step(&ad->hp, dw)));
    ad->theta += ad->f_beta * (bl_acos(-0.5 * ad->a) - ad->theta); /* (A5c) */
    th = ad->theta;
    z = cx(bl_cos(th), bl_sin(th)); /* cmath.exp(1j * th) */
    qn = freq_at(ad->qn_num, ad->nqn_num, ad->qn_den, ad->nqn_den, m, z);
    ad->line_r = ad->line_r_fast + (ad->line_r_lock - ad->line_r_fast) * ad->g; /* (A8c) */
    qw = freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, m, z);
    line_update(ad, dw, th, qw, ad->qw0, &x1, &x2, &x0);
    hx_n = qn.re * x1 - qn.im * x2 + ad->qn0 * x0;
    hx_w = qw.re * x1 - qw.im * x2 + ad->qw0 * x0;
    r_n = dn - hx_n; /* the residuals (A12) */
    r_w = dw - hx_w;
    delta = r_w - r_n;
    lo = blc_filt_step(&ad->rl2, blc_filt_step(&ad->rl1, delta));
    hi = blc_filt_step(&ad->rh, delta);
    ad->p_lo += ad->tbeta * (lo * lo - ad->p_lo);
    ad->p_hi += ad->tbeta * (hi * hi - ad->p_hi);
    rb = ad->p_hi > 0.0 ? ad->p_lo / ad->p_hi : 0.0;
    tb = (rb - ad->resid_on) / (ad->resid_off - ad->resid_on);
    tb = tb < 0.0 ? 0.0 : tb > 1.0 ? ad->resid_max : ad->resid_max * tb;
    ad->b += ad->b_beta * (tb - ad->b); /* (A13) */
    b = peer->ad.b > ad->b ? peer->ad.b : ad->b; /* one weight for both axes (A13b) */
    r = ad->px > 0.0 ? (ad->pe > ad->pf ? ad->pe : ad->pf) / ad->px : 1.0; /* (A9), (A10b) */
    target = (ad->gate_off - r) / (ad->gate_off - ad->gate_on);
    target = target < 0.0 ? 0.0 : target > 1.0 ? 1.0 : target;
    ad->g += (target < ad->g ? ad->g_shut : ad->g_beta) * (target - ad->g); /* (A10), shuts fast (A10b) */
    g = ad->g;
    ad->d_c = (1.0 - g) * dw + g * (x1 + x0 + (1.0 - b) * r_n + b * r_w); /* (A11) */
    return ad->d_c;
}
