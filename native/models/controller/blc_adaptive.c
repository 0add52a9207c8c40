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
    REL(adaptive_peak_window, nearbyint(c->adaptive_peak_window / c->dt) <= BLC_PEAK_MAX_WINDOW, "<= %d %s",
        BLC_PEAK_MAX_WINDOW, NAME(dt))
    REL(adaptive_peak_f_low, c->adaptive_peak_f_low < c->adaptive_peak_f_high, "< %s", NAME(adaptive_peak_f_high))
    REL(adaptive_peak_f_high, c->adaptive_peak_f_high < nyq, "< 1/(2 %s)", NAME(dt))
    REL(adaptive_peak_f_high,
        c->adaptive_peak_f_high * nearbyint(c->adaptive_peak_window / c->dt) * c->dt + 4 <= BLC_PEAK_MAX_BINS,
        "<= %d / %s", BLC_PEAK_MAX_BINS - 4, NAME(adaptive_peak_window))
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

/* _band_pass: the band [bp_low_hz, bp_high_hz] the trackers, the line finder and the total gate see d^_w through */
static void band_pass(Filt *hp, Filt *lp, const blc_Config *c)
{
    first_order(hp, 0, c->adaptive_bp_low_hz, c->dt);
    first_order(lp, 1, c->adaptive_bp_high_hz, c->dt);
}

#define TWO_PI_DT(f, dt) (2 * 3.141592653589793 * (f) * (dt))

/* FrequencyTracker(f_init, f_min, f_max, rho_acquire, forget, p_max, power_tc, dt, rho_gate, shut_tc) */
static void tracker_init(Tracker *t, const blc_Config *c)
{
    double dt = c->dt;
    memset(t, 0, sizeof *t);
    t->rho = c->adaptive_rho_acquire;
    t->lam = c->adaptive_forget;
    t->p_max = c->adaptive_p_max;
    t->rho_gate = c->adaptive_rho_gate;
    t->a_lo = -2.0 * bl_cos(TWO_PI_DT(c->adaptive_f_min, dt));
    t->a_hi = -2.0 * bl_cos(TWO_PI_DT(c->adaptive_f_max, dt));
    t->a = -2.0 * bl_cos(TWO_PI_DT(c->adaptive_f_init, dt));
    t->P = c->adaptive_p_max;
    t->tbeta = -bl_expm1(-dt / c->adaptive_power_tc);
    t->tbeta_fast = -bl_expm1(-dt / c->adaptive_shut_tc);
}

/* AdaptiveRejection.__init__'s several-lines part and LineFinder.__init__ (A14)-(A17) */
static void lines_init(Adapt *ad, const blc_Config *c)
{
    double dt = c->dt;
    Finder *fd = &ad->fd;
    int k, W;
    ad->lines = c->adaptive_lines;
    ad->dt = dt;
    if (ad->lines <= 1) return;
    for (k = 0; k < ad->lines; k++) {
        Section *sec = &ad->sec[k];
        if (k) {
            tracker_init(&sec->tr, c);
            band_pass(&sec->hp, &sec->lp, c);
            sec->theta = bl_acos(-0.5 * sec->tr.a);
        }
    }
    ad->sec[0].active = 1;
    ad->f_lo_a = ad->tr.a_lo;
    ad->f_hi_a = ad->tr.a_hi;
    ad->f_min = c->adaptive_f_min;
    ad->f_max = c->adaptive_f_max;
    ad->peak_tol = c->adaptive_peak_tol;
    ad->peak_sep = c->adaptive_peak_sep;
    ad->reset_gate = c->adaptive_peak_reset_gate;
    ad->band = c->adaptive_multi_band;
    ad->stale = (int)nearbyint(c->adaptive_peak_stale / c->adaptive_peak_hop);
    if (ad->stale < 1) ad->stale = 1;
    ad->confirm = (int)nearbyint(c->adaptive_peak_confirm / c->adaptive_peak_hop);
    if (ad->confirm < 1) ad->confirm = 1;
    ad->steady = c->adaptive_peak_steady;
    ad->r_multi = bl_exp(-dt / c->adaptive_multi_line_tc);
    band_pass(&ad->t_hp, &ad->t_lp, c);
    W = (int)nearbyint(c->adaptive_peak_window / dt);
    fd->W = W;
    fd->H = (int)nearbyint(c->adaptive_peak_hop / dt);
    if (fd->H < 1) fd->H = 1;
    fd->df = 1.0 / (W * dt);
    fd->k_lo = (int)ceil(c->adaptive_peak_f_low * W * dt);
    if (fd->k_lo < 2) fd->k_lo = 2;
    fd->k_hi = (int)floor(c->adaptive_peak_f_high * W * dt);
    fd->nb = fd->k_hi + 4;
    for (k = 0; k < fd->nb; k++) {
        fd->cs[k] = bl_cos(2 * 3.141592653589793 * k / W);
        fd->sn[k] = bl_sin(2 * 3.141592653589793 * k / W);
    }
    band_pass(&fd->hp, &fd->lp, c);
    fd->floor = c->adaptive_peak_floor;
    fd->prom = c->adaptive_peak_prominence;
    fd->rel = c->adaptive_peak_rel;
    fd->sep = c->adaptive_peak_sep;
    fd->n_max = ad->lines;
}

/* EventDetector.__init__ (A18): the Smith predictor's nominal model from rest, the observer's poles at
 * exp(-dt / event_tc) */
static void event_init(Adapt *ad, const Nominal *smith, const blc_Config *c)
{
    double dt = c->dt, r = bl_exp(-dt / c->adaptive_event_tc);
    ad->ev = *smith;
    ad->ev.theta = ad->ev.omega = 0.0;
    ad->ev_l1 = 1.0 + ad->ev.p - 2.0 * r; /* A - L C has the characteristic polynomial (z - r)^2 */
    ad->ev_l2 = (r * r - (1.0 - ad->ev_l1) * ad->ev.p) / ad->ev.a12;
    first_order(&ad->ev_hp, 0, c->adaptive_event_hp_hz, dt);
    ad->ev_beta = -bl_expm1(-dt / c->adaptive_power_tc);
    ad->ev_thr2 = c->adaptive_event_threshold * c->adaptive_event_threshold;
    ad->ev_e = ad->ev_s2 = 0.0;
    ad->ev_alarm = 0;
}

/* EventDetector.test (A19): on the encoder sample, before the observers use it */
static void event_test(Adapt *ad, double y)
{
    double h, h2;
    ad->ev_e = y - ad->ev.theta;
    h = blc_filt_step(&ad->ev_hp, ad->ev_e);
    h2 = h * h;
    ad->ev_alarm = ad->ev_s2 > 0.0 && h2 > ad->ev_thr2 * ad->ev_s2;
    ad->ev_s2 += ad->ev_beta * (h2 - ad->ev_s2);
}

/* AdaptiveRejection.apply with u(k - m) (InputDelayed's FIFO is the caller's): both RDOBs, then
 * EventDetector.advance (A18), its model one sample on with v = u + d_c and the innovation of event_test */
void blc_adaptive_apply(RobustAxis *ax, double *tail, double u)
{
    Adapt *ad = &ax->ad;
    blc_obs_apply(&ax->obs, tail, 0, u);
    blc_obs_apply(&ad->narrow, tail, 0, u);
    blc_nominal_advance(&ad->ev, u + ad->d_c);
    ad->ev.theta += ad->ev_l1 * ad->ev_e;
    ad->ev.omega += ad->ev_l2 * ad->ev_e;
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
        tracker_init(&ad->tr, c);
        ad->rho_lock = c->adaptive_rho;
        ad->rho_acquire = c->adaptive_rho_acquire;
        ad->line_r = bl_exp(-dt / c->adaptive_line_tc);
        ad->line_r0 = bl_exp(-dt / c->adaptive_dc_tc);
        ad->line_r_lock = ad->line_r;
        ad->line_r_fast = bl_exp(-dt / c->adaptive_line_tc_fast);
        band_pass(&ad->hp, &ad->lp, c);
        ad->gate_on = c->adaptive_gate_on;
        ad->gate_off = c->adaptive_gate_off;
        ad->g_beta = -bl_expm1(-dt / c->adaptive_gate_tc);
        ad->g_shut = -bl_expm1(-dt / c->adaptive_shut_tc);
        ad->f_beta = -bl_expm1(-dt / c->adaptive_freq_tc);
        ad->theta = bl_acos(-0.5 * ad->tr.a);
        first_order(&ad->rl1, 1, c->adaptive_resid_low_hz, dt); /* the residual gate (A12)-(A13) */
        first_order(&ad->rl2, 1, c->adaptive_resid_low_hz, dt);
        first_order(&ad->rh, 0, c->adaptive_resid_high_hz, dt);
        ad->resid_on = c->adaptive_resid_on;
        ad->resid_off = c->adaptive_resid_off;
        ad->resid_max = c->adaptive_resid_max;
        ad->b_beta = -bl_expm1(-dt / c->adaptive_resid_tc);
        ad->qn0 = freq_at(ad->qn_num, ad->nqn_num, ad->qn_den, ad->nqn_den, s->m, cx(1.0, 0.0)).re;
        ad->qw0 = freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, s->m, cx(1.0, 0.0)).re;
        lines_init(ad, c);
        event_init(ad, &ax->smith, c);
    }
}

/* FrequencyTracker.update */
static void tracker_update(Tracker *t, double x)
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

/* AdaptiveRejection._residual_gate (A12)-(A13b) */
static double residual_gate(Adapt *ad, const RobustAxis *peer, double r_n, double r_w)
{
    double delta = r_w - r_n, lo, hi, rb, tb;
    lo = blc_filt_step(&ad->rl2, blc_filt_step(&ad->rl1, delta));
    hi = blc_filt_step(&ad->rh, delta);
    ad->p_lo += ad->tr.tbeta * (lo * lo - ad->p_lo);
    ad->p_hi += ad->tr.tbeta * (hi * hi - ad->p_hi);
    rb = ad->p_hi > 0.0 ? ad->p_lo / ad->p_hi : 0.0;
    tb = (rb - ad->resid_on) / (ad->resid_off - ad->resid_on);
    tb = tb < 0.0 ? 0.0 : tb > 1.0 ? ad->resid_max : ad->resid_max * tb;
    ad->b += ad->b_beta * (tb - ad->b); /* (A13) */
    return peer->ad.b > ad->b ? peer->ad.b : ad->b; /* one weight for both axes (A13b) */
}

/* adaptive._power_ratio (A9), (A10b) */
static double power_ratio(double px, double pe, double pf)
{
    return px > 0.0 ? (pe > pf ? pe : pf) / px : 1.0;
}

/* AdaptiveRejection._gate: a gate g one sample on from its power ratio r (A9)-(A10b); an event shuts it at
 * once (A19) */
static double gate_step(const Adapt *ad, double r, double g)
{
    double target;
    if (ad->ev_alarm) return 0.0;
    target = (ad->gate_off - r) / (ad->gate_off - ad->gate_on);
    target = target < 0.0 ? 0.0 : target > 1.0 ? 1.0 : target;
    return g + (target < g ? ad->g_shut : ad->g_beta) * (target - g); /* (A10), shuts fast (A10b) */
}

/* AdaptiveRejection._one_line: one line (A3)-(A13) */
static double one_line(Adapt *ad, const RobustAxis *peer, double dw, double dn, int m)
{
    double th, x1, x2, x0, hx_n, hx_w, r_n, r_w, b, g;
    Cx z, qn, qw;
    ad->tr.rho = ad->rho_acquire + (ad->rho_lock - ad->rho_acquire) * ad->g; /* (A5b) */
    tracker_update(&ad->tr, blc_filt_step(&ad->lp, blc_filt_step(&ad->hp, dw)));
    ad->theta += ad->f_beta * (bl_acos(-0.5 * ad->tr.a) - ad->theta); /* (A5c) */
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
    b = residual_gate(ad, peer, r_n, r_w);
    ad->g = gate_step(ad, power_ratio(ad->tr.px, ad->tr.pe, ad->tr.pf), ad->g);
    g = ad->g;
    ad->d_c = (1.0 - g) * dw + g * (x1 + x0 + (1.0 - b) * r_n + b * r_w); /* (A11) */
    return ad->d_c;
}

/* ---------------------------------------------------------- several lines (A14)-(A17) */

static Tracker *sec_tr(Adapt *ad, int k) { return k ? &ad->sec[k].tr : &ad->tr; }
static double sec_theta(const Adapt *ad, int k) { return k ? ad->sec[k].theta : ad->theta; }
static double sec_x1(const Adapt *ad, int k) { return k ? ad->sec[k].x1 : ad->x1; }
static double sec_x2(const Adapt *ad, int k) { return k ? ad->sec[k].x2 : ad->x2; }
static double own_gate(const Adapt *ad, int k) { return k == 0 && !ad->multi ? ad->g : ad->sec[k].g; }
static double sec_weight(const Adapt *ad, int k) { return ad->sec[k].hits >= ad->confirm ? 1.0 : own_gate(ad, k); }
static double sec_hz(const Adapt *ad, int k) { return sec_theta(ad, k) / (2 * 3.141592653589793 * ad->dt); }

static int active_list(const Adapt *ad, int *act)
{
    int k, n = 0;
    for (k = 0; k < ad->lines; k++)
        if (ad->sec[k].active) act[n++] = k;
    return n;
}

/* LineFinder.update (A14): returns the band-passed sample */
static double finder_update(Finder *fd, double dw)
{
    double x = blc_filt_step(&fd->lp, blc_filt_step(&fd->hp, dw)), d, r, q;
    int i = (int)(fd->n % fd->W), k;
    d = x - fd->buf[i];
    fd->buf[i] = x;
    fd->n++;
    for (k = 0; k < fd->nb; k++) {
        r = fd->re[k] + d;
        q = fd->im[k];
        fd->re[k] = fd->cs[k] * r - fd->sn[k] * q;
        fd->im[k] = fd->sn[k] * r + fd->cs[k] * q;
    }
    return x;
}

/* LineFinder.peaks (A15): the lines' frequencies, strongest first; returns how many */
static int finder_peaks(const Finder *fd, double *out)
{
    double P[BLC_PEAK_MAX_BINS], band[BLC_PEAK_MAX_BINS], floor_, hr, hi;
    int cand[BLC_PEAK_MAX_BINS], nc = 0, nbnd = 0, n = 0, k, i, j;
    for (k = 0; k < BLC_PEAK_MAX_BINS; k++) P[k] = 0.0;
    for (k = 1; k < fd->k_hi + 3; k++) {
        hr = 0.5 * fd->re[k] - 0.25 * (fd->re[k - 1] + fd->re[k + 1]);
        hi = 0.5 * fd->im[k] - 0.25 * (fd->im[k - 1] + fd->im[k + 1]);
        P[k] = hr * hr + hi * hi;
    }
    for (k = fd->k_lo; k <= fd->k_hi; k++) { /* sorted(P[lo:hi + 1]): insertion sort */
        double v = P[k];
        for (i = nbnd; i > 0 && band[i - 1] > v; i--) band[i] = band[i - 1];
        band[i] = v;
        nbnd++;
    }
    floor_ = fd->floor * band[nbnd / 10];
    for (k = fd->k_lo; k <= fd->k_hi; k++) {
        double side_l = P[k > 2 ? k - 2 : 1], side_r = P[k + 2];
        if (P[k] > P[k - 1] && P[k] >= P[k + 1] && P[k] > floor_ && P[k] > fd->prom * (side_r < side_l ? side_r : side_l)) {
            for (i = nc; i > 0 && P[cand[i - 1]] < P[k]; i--) cand[i] = cand[i - 1]; /* stable, largest first */
            cand[i] = k;
            nc++;
        }
    }
    for (j = 0; j < nc; j++) {
        double a, b, f;
        int ok = 1;
        k = cand[j];
        if (!(P[k] > fd->rel * P[cand[0]])) break;
        a = sqrt(P[k]);
        if (P[k + 1] >= P[k - 1]) {
            b = sqrt(P[k + 1]);
            f = (k + (2.0 * b - a) / (a + b)) * fd->df;
        } else {
            b = sqrt(P[k - 1]);
            f = (k - (2.0 * b - a) / (a + b)) * fd->df;
        }
        for (i = 0; i < n; i++)
            if (!(fabs(f - out[i]) >= fd->sep)) ok = 0;
        if (ok) {
            out[n++] = f;
            if (n == fd->n_max) break;
        }
    }
    return n;
}

/* AdaptiveRejection._total_gate (A17) */
static void total_gate(Adapt *ad, double x, double rest)
{
    double e = blc_filt_step(&ad->t_lp, blc_filt_step(&ad->t_hp, rest)), beta = ad->tr.tbeta;
    ad->t_px += beta * (x * x - ad->t_px);
    ad->t_pe += beta * (e * e - ad->t_pe);
    ad->t_pf += ad->tr.tbeta_fast * (e * e - ad->t_pf);
    ad->g_total = gate_step(ad, power_ratio(ad->t_px, ad->t_pe, ad->t_pf), ad->g_total);
}

/* adaptive.joint_gains (A17) */
static void joint_gains(int n, const double *cs, const double *sn, const double *rs, double r0, const double *h1s,
                        const double *h2s, double q0, double *l1s, double *l2s, double *wq)
{
    int k, i;
    double w;
    for (k = 0; k < n; k++) {
        double c = cs[k], s = sn[k], l2r = c * c - s * s, l2i = 2.0 * c * s, pr = c - r0, pi = s, dr = c - 1.0,
               di = s, t, dd, xr, xi, alpha, b, h1, h2, hh, v1, v2;
        for (i = 0; i < n; i++) {
            double br = l2r - 2.0 * rs[i] * cs[i] * c + rs[i] * rs[i], bi = l2i - 2.0 * rs[i] * cs[i] * s;
            t = pr * br - pi * bi;
            pi = pr * bi + pi * br;
            pr = t;
            if (i != k) {
                br = l2r - 2.0 * cs[i] * c + 1.0;
                bi = l2i - 2.0 * cs[i] * s;
                t = dr * br - di * bi;
                di = dr * bi + di * br;
                dr = t;
            }
        }
        dd = dr * dr + di * di;
        xr = (pr * dr + pi * di) / dd;
        xi = (pi * dr - pr * di) / dd;
        alpha = xi / s;
        b = xr / s;
        h1 = h1s[k];
        h2 = h2s[k];
        hh = h1 * h1 + h2 * h2;
        v1 = (h1 * alpha + h2 * b) / hh;
        v2 = (h2 * alpha - h1 * b) / hh;
        l1s[k] = c * v1 + s * v2;
        l2s[k] = -s * v1 + c * v2;
    }
    w = 1.0 - r0;
    for (i = 0; i < n; i++) w *= 1.0 - 2.0 * rs[i] * cs[i] + rs[i] * rs[i];
    for (i = 0; i < n; i++) w /= 2.0 * (1.0 - cs[i]);
    *wq = w / q0;
}

/* AdaptiveRejection._lines: several sections, the joint observer, the compensation (A17) */
static double lines_step(Adapt *ad, const RobustAxis *peer, double dw, double dn, const int *act, int na,
                         const double *hw, double tot, int m)
{
    double ws[BLC_MAX_LINES], gs[BLC_MAX_LINES], cs[BLC_MAX_LINES], sn[BLC_MAX_LINES], rs[BLC_MAX_LINES];
    double h1[BLC_MAX_LINES], h2[BLC_MAX_LINES], l1[BLC_MAX_LINES], l2[BLC_MAX_LINES];
    Cx qws[BLC_MAX_LINES], qns[BLC_MAX_LINES];
    double w, x0, eps, M, hx_n, hx_w, r_n, r_w, b, g;
    int j;
    for (j = 0; j < na; j++) ws[j] = sec_weight(ad, act[j]);
    for (j = 0; j < na; j++) {
        int k = act[j];
        Section *sec = &ad->sec[k];
        Tracker *tr = sec_tr(ad, k);
        Filt *hp = k ? &sec->hp : &ad->hp, *lp = k ? &sec->lp : &ad->lp;
        double th;
        tr->rho = ad->rho_acquire + (ad->rho_lock - ad->rho_acquire) * sec->g; /* (A5b) */
        tracker_update(tr, blc_filt_step(lp, blc_filt_step(hp, dw - (tot - hw[j]))));
        th = sec_theta(ad, k);
        th += ad->f_beta * (bl_acos(-0.5 * tr->a) - th); /* (A5c) */
        if (k == 0) ad->theta = th;
        else sec->theta = th;
        sec->g = gate_step(ad, power_ratio(tr->px, tr->pe, tr->pf), sec->g);
        cs[j] = bl_cos(th);
        sn[j] = bl_sin(th);
        gs[j] = sec->g;
    }
    for (j = 0; j < na; j++) {
        Cx z = cx(cs[j], sn[j]);
        qws[j] = freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, m, z);
        qns[j] = freq_at(ad->qn_num, ad->nqn_num, ad->qn_den, ad->nqn_den, m, z);
        rs[j] = ad->r_multi;
        h1[j] = qws[j].re;
        h2[j] = -qws[j].im;
    }
    joint_gains(na, cs, sn, rs, ad->line_r0, h1, h2, ad->qw0, l1, l2, &w);
    x0 = ad->x0;
    eps = dw - ad->qw0 * x0;
    for (j = 0; j < na; j++) eps -= qws[j].re * sec_x1(ad, act[j]) - qws[j].im * sec_x2(ad, act[j]);
    x0 += w * eps;
    M = x0;
    hx_n = ad->qn0 * x0;
    hx_w = ad->qw0 * x0;
    for (j = 0; j < na; j++) {
        int k = act[j];
        double x1 = sec_x1(ad, k) + l1[j] * eps, x2 = sec_x2(ad, k) + l2[j] * eps, wk = ws[j], y1, y2;
        M += wk * x1;
        hx_n += wk * (qns[j].re * x1 - qns[j].im * x2);
        hx_w += wk * (qws[j].re * x1 - qws[j].im * x2);
        y1 = cs[j] * x1 - sn[j] * x2; /* (A6) */
        y2 = sn[j] * x1 + cs[j] * x2;
        if (k == 0) {
            ad->x1 = y1;
            ad->x2 = y2;
        } else {
            ad->sec[k].x1 = y1;
            ad->sec[k].x2 = y2;
        }
    }
    ad->x0 = x0;
    r_n = dn - hx_n; /* (A12) */
    r_w = dw - hx_w;
    b = residual_gate(ad, peer, r_n, r_w);
    g = ad->g_total;
    for (j = 0; j < na; j++) g = gs[j] > g ? gs[j] : g;
    ad->g = g;
    ad->d_c = M + (1.0 - g) * r_w + g * ((1.0 - b) * r_n + b * r_w); /* (A17) */
    return ad->d_c;
}

static void retune(Adapt *ad, int k, double f)
{
    Tracker *tr = sec_tr(ad, k);
    tr->a = -2.0 * bl_cos(TWO_PI_DT(f, ad->dt));
    tr->P = tr->p_max;
    if (k == 0) ad->theta = bl_acos(-0.5 * tr->a);
    else ad->sec[k].theta = bl_acos(-0.5 * tr->a);
}

static void filt_zero(Filt *f) { memset(f->z, 0, sizeof f->z); }

/* AdaptiveRejection._assign (A16) */
static void assign(Adapt *ad, const double *peaks, int np)
{
    int act[BLC_MAX_LINES], na = active_list(ad, act), has[BLC_MAX_LINES] = {0}, i, j, k, nfree = 0, nnew = 0;
    double at[BLC_MAX_LINES], fr[BLC_MAX_LINES], nf[BLC_MAX_LINES], na_[BLC_MAX_LINES];
    int nh[BLC_MAX_LINES], multi, entering;
    double dt = ad->dt;
    for (i = 0; i < np; i++) {
        double f = peaks[i], tol = ad->peak_tol >= 0.05 * f ? ad->peak_tol : 0.05 * f, dist = 0.0;
        int best = -1;
        for (j = 0; j < na; j++) {
            double d;
            k = act[j];
            d = fabs(sec_hz(ad, k) - f);
            if (!has[k] && d <= tol && (best < 0 || d < dist)) {
                best = k;
                dist = d;
            }
        }
        if (best < 0) fr[nfree++] = f;
        else {
            has[best] = 1;
            at[best] = f;
        }
    }
    for (j = 0; j < na; j++) {
        Section *sec = &ad->sec[act[j]];
        k = act[j];
        sec->miss = has[k] ? 0 : sec->miss + 1;
        if (has[k]) {
            if (fabs(at[k] - sec->anchor) <= ad->steady) sec->hits++;
            else {
                sec->anchor = at[k];
                sec->hits = 0;
            }
        }
    }
    for (i = 0; i < nfree; i++) { /* the peaks no section has: candidates */
        double f = fr[i], dist = 0.0;
        int best = -1, near = 0;
        for (j = 0; j < na; j++)
            if (fabs(sec_hz(ad, act[j]) - f) < ad->peak_sep && own_gate(ad, act[j]) >= ad->reset_gate) near = 1;
        if (near) continue; /* a locked section is near */
        for (j = 0; j < ad->n_cands; j++) {
            double d = fabs(f - ad->cand_anchor[j]);
            if (d <= ad->steady && (best < 0 || d < dist)) {
                best = j;
                dist = d;
            }
        }
        nf[nnew] = f;
        if (best < 0) {
            na_[nnew] = f;
            nh[nnew] = 0;
        } else {
            na_[nnew] = ad->cand_anchor[best];
            nh[nnew] = ad->cand_hits[best] + 1;
            ad->cand_anchor[best] = INFINITY; /* taken */
            ad->cand_hits[best] = 0;
        }
        nnew++;
    }
    ad->n_cands = 0;
    for (i = 0; i < nnew; i++) {
        int target = -1;
        Section *sec;
        if (nh[i] < ad->confirm) {
            ad->cand_anchor[ad->n_cands] = na_[i];
            ad->cand_hits[ad->n_cands++] = nh[i];
            continue;
        }
        na = active_list(ad, act);
        for (j = 0; j < na && target < 0; j++)
            if (!has[act[j]] && own_gate(ad, act[j]) < ad->reset_gate) target = act[j];
        for (k = 0; k < ad->lines && target < 0; k++)
            if (!ad->sec[k].active) target = k;
        if (target < 0) {
            ad->cand_anchor[ad->n_cands] = na_[i];
            ad->cand_hits[ad->n_cands++] = nh[i];
            continue;
        }
        sec = &ad->sec[target];
        if (!sec->active) { /* a fresh section: nothing of its last line */
            double a = sec->tr.a, pm = sec->tr.p_max;
            sec->active = 1;
            sec->x1 = sec->x2 = sec->g = 0.0;
            sec->tr.a = a;
            sec->tr.P = pm;
            sec->tr.v1 = sec->tr.v2 = sec->tr.u1 = sec->tr.u2 = sec->tr.px = sec->tr.pe = sec->tr.pf = 0.0;
            filt_zero(&sec->hp);
            filt_zero(&sec->lp);
        }
        retune(ad, target, nf[i]);
        sec->miss = 0;
        sec->anchor = na_[i];
        sec->hits = nh[i];
        has[target] = 1;
        at[target] = nf[i];
    }
    na = active_list(ad, act);
    for (j = 1; j < na; j++) {
        Section *sec = &ad->sec[act[j]];
        int drop = sec->miss >= ad->stale;
        for (i = 0; i < j && !drop; i++)
            if (ad->sec[act[i]].active && fabs(sec_hz(ad, act[j]) - sec_hz(ad, act[i])) < ad->peak_sep) drop = 1;
        if (drop) {
            sec->active = 0;
            sec->x1 = sec->x2 = sec->g = 0.0;
            sec->hits = 0;
        }
    }
    na = active_list(ad, act);
    multi = na > 1;
    entering = multi && !ad->multi;
    if (entering) ad->sec[0].g = ad->g; /* section 0's own gate, the one-line mode's g */
    else if (ad->multi && !multi) ad->g = ad->sec[0].g;
    ad->multi = multi;
    for (j = 0; j < na; j++) {
        Tracker *tr;
        k = act[j];
        tr = sec_tr(ad, k);
        if (multi) {
            double f, lo, hi;
            if (has[k]) ad->sec[k].centre = at[k];
            else if (entering) ad->sec[k].centre = sec_hz(ad, k);
            f = ad->sec[k].centre;
            lo = f - ad->band > ad->f_min ? f - ad->band : ad->f_min;
            hi = f + ad->band < ad->f_max ? f + ad->band : ad->f_max;
            tr->a_lo = -2.0 * bl_cos(TWO_PI_DT(lo, dt));
            tr->a_hi = -2.0 * bl_cos(TWO_PI_DT(hi, dt));
            tr->a = tr->a < tr->a_lo ? tr->a_lo : tr->a > tr->a_hi ? tr->a_hi : tr->a;
        } else {
            tr->a_lo = ad->f_lo_a;
            tr->a_hi = ad->f_hi_a;
        }
    }
}

/* AdaptiveRejection.update -> d_c (A11, A17); peer: the other axis (its residual gate, A13b) */
double blc_adaptive_update(RobustAxis *ax, const RobustAxis *peer, double y, int m)
{
    Adapt *ad = &ax->ad;
    double dw, dn, hw[BLC_MAX_LINES], used = 0.0, tot = 0.0, d_c, peaks[BLC_MAX_LINES];
    int act[BLC_MAX_LINES], na, j;
    event_test(ad, y);
    dw = blc_obs_update(&ax->obs, y);
    dn = blc_obs_update(&ad->narrow, y);
    if (ad->lines <= 1) return one_line(ad, peer, dw, dn, m);
    na = active_list(ad, act);
    for (j = 0; j < na; j++) { /* each section's line in d^_w now (the prior) */
        int k = act[j];
        double th = sec_theta(ad, k);
        Cx q = freq_at(ad->qw_num, ad->nqw_num, ad->qw_den, ad->nqw_den, m, cx(bl_cos(th), bl_sin(th)));
        hw[j] = q.re * sec_x1(ad, k) - q.im * sec_x2(ad, k);
        used += sec_weight(ad, k) * hw[j];
    }
    for (j = 0; j < na; j++) tot += hw[j];
    total_gate(ad, finder_update(&ad->fd, dw), dw - used);
    d_c = ad->multi ? lines_step(ad, peer, dw, dn, act, na, hw, tot, m) : one_line(ad, peer, dw, dn, m);
    if (ad->fd.n >= ad->fd.W && ad->fd.n % ad->fd.H == 0) assign(ad, peaks, finder_peaks(&ad->fd, peaks));
    return d_c;
}
