/* BilateralController algorithm: the filters (bilateral.control.filters) and the observers
 * (bilateral.control.observers: RDOB, DOB, none; InputDelayed's FIFO).  See blc_internal.h. */
#include "blc_internal.h"

/* Filter.__init__: pad num/den to the same length, divide by den[0] (caller checked != 0). */
void blc_filt_init(Filt *f, const double *num, int nn, const double *den, int nd)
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
double blc_filt_step(Filt *f, double u)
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

/* Observer.update -> d_hat */
double blc_obs_update(Obs *o, double y)
{
    switch (o->kind) {
    case OBS_RDOB:
        if (o->fused) return shared_output(&o->sh, y);
        return blc_filt_step(&o->f1, y) - filt_peek(&o->f2);
    case OBS_DOB:
        return blc_filt_step(&o->f2, blc_filt_step(&o->f1, y) - o->u_prev);
    default:
        return 0.0;
    }
}

/* InputDelayed.apply: fifo.append(u); return fifo.pop(0) */
double blc_fifo_shift(double *q, int m, double u)
{
    double out;
    if (!m) return u;
    out = q[0];
    memmove(q, q + 1, (size_t)(m - 1) * sizeof *q);
    q[m - 1] = u;
    return out;
}

/* InputDelayed.apply + Observer.apply */
void blc_obs_apply(Obs *o, double *tail, int m, double u)
{
    if (m) u = blc_fifo_shift(tail + o->fifo, m, u);
    switch (o->kind) {
    case OBS_RDOB:
        if (o->fused) shared_advance(&o->sh, u);
        else (void)blc_filt_step(&o->f2, u);
        break;
    case OBS_DOB:
        o->u_prev = u;
        break;
    default:
        break;
    }
}

/* length after fmu_src _poly / robust.design_from_fmu: trailing zeros dropped, >= 1 kept */
int blc_trimmed(const double *c, int n)
{
    while (n > 1 && c[n - 1] == 0.0) n--;
    return n;
}

/* RDOB.__init__ (after the face's trimming and denominator checks). */
void blc_rdob_init(Obs *o, const double *ksn, int nksn, const double *ksd, int nksd,
                      const double *qn, int nqn, const double *qd, int nqd)
{
    int i, same;
    o->kind = OBS_RDOB;
    blc_filt_init(&o->f1, ksn, nksn, ksd, nksd);
    blc_filt_init(&o->f2, qn, nqn, qd, nqd);
    same = o->f1.n == o->f2.n; /* self._ks.a == self._q.a (lists) */
    for (i = 0; same && i <= o->f1.n; i++) same = o->f1.a[i] == o->f2.a[i];
    o->fused = same;
    if (same) shared_init(&o->sh, &o->f1, &o->f2);
}
