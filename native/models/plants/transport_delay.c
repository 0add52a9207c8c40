/* TransportDelay algorithm: the C twin of bilateral.plants.delay (delay_samples, TransportDelay)
 * and of the TransportDelay face's rules (plants/bilateral_transport_delay.py). The state block is
 * a header followed by the n samples of a ring buffer (head = the oldest). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bl_repr.h"
#include "transport_delay.h"

typedef struct {
    bld_Config cfg;
    long n;    /* delay in samples */
    long head; /* index of the oldest sample */
} DelayHeader;

/* doubles after the header, aligned */
#define BLD_BUF_OFFSET (((sizeof(DelayHeader) + sizeof(double) - 1) / sizeof(double)) * sizeof(double))

static double *buffer(void *state) { return (double *)((char *)state + BLD_BUF_OFFSET); }
static const double *cbuffer(const void *state) { return (const double *)((const char *)state + BLD_BUF_OFFSET); }

/* Python's round(): to the nearest integer, ties to even, whatever the FPU rounding mode. */
static double round_half_even(double x)
{
    const double f = floor(x), r = x - f;
    if (r > 0.5)
        return f + 1.0;
    if (r < 0.5)
        return f;
    return fmod(f, 2.0) == 0.0 ? f : f + 1.0;
}

int bld_samples(double D, double h, long *n, char *why, size_t why_len)
{
    char a[BL_REPR_LEN], b[BL_REPR_LEN];
    double x, k;
    if (!(isfinite(D) && isfinite(h))) {
        if (why && why_len)
            snprintf(why, why_len, "delay and step must be finite");
        return 1;
    }
    if (D < 0.0) {
        if (why && why_len)
            snprintf(why, why_len, "delay must be >= 0, got %s", bl_repr(a, sizeof a, D));
        return 1;
    }
    if (h <= 0.0) {
        if (why && why_len)
            snprintf(why, why_len, "step must be > 0, got %s", bl_repr(a, sizeof a, h));
        return 1;
    }
    x = D / h;
    if (!(x < 1e9)) { /* Python would try to allocate the buffer: refuse it with a reason */
        if (why && why_len)
            snprintf(why, why_len, "delay %s s is too many steps of %s s", bl_repr(a, sizeof a, D),
                     bl_repr(b, sizeof b, h));
        return 1;
    }
    k = round_half_even(x);
    if (fabs(k * h - D) > 1e-9 * (D > 1.0 ? D : 1.0)) {
        if (why && why_len)
            snprintf(why, why_len, "delay %s s is not a multiple of the step %s s", bl_repr(a, sizeof a, D),
                     bl_repr(b, sizeof b, h));
        return 1;
    }
    *n = (long)k;
    return 0;
}

int bld_check_fmu(double D, double h, char *why, size_t why_len)
{
    char a[BL_REPR_LEN], b[BL_REPR_LEN], inner[200];
    long n = 0;
    if (D <= 0.0) { /* check_parameters */
        if (why && why_len)
            snprintf(why, why_len,
                     "D = %s s: the delay must be at least one communication step (D = 0 would be direct "
                     "feedthrough, which this FMU does not declare; connect u directly instead)",
                     bl_repr(a, sizeof a, D));
        return 1;
    }
    if (h == 0.0)
        return 0; /* before the first doStep: only the rule above */
    if (bld_samples(D, h, &n, inner, sizeof inner)) { /* check_step */
        if (why && why_len)
            snprintf(why, why_len, "D = %s s is not a whole number of communication steps h = %s s (%s)",
                     bl_repr(a, sizeof a, D), bl_repr(b, sizeof b, h), inner);
        return 1;
    }
    if (n < 1) {
        if (why && why_len)
            snprintf(why, why_len, "D = %s s is shorter than one communication step h = %s s",
                     bl_repr(a, sizeof a, D), bl_repr(b, sizeof b, h));
        return 1;
    }
    return 0;
}

size_t bld_state_size(const bld_Config *cfg)
{
    long n = 0;
    if (bld_samples(cfg->D, cfg->h, &n, NULL, 0))
        return 0;
    return BLD_BUF_OFFSET + (size_t)n * sizeof(double);
}

int bld_init(void *state, const bld_Config *cfg, char *why, size_t why_len)
{
    DelayHeader *d = (DelayHeader *)state;
    double *buf;
    long n = 0, i;
    if (bld_samples(cfg->D, cfg->h, &n, why, why_len))
        return 1;
    if (!isfinite(cfg->initial)) {
        if (why && why_len)
            snprintf(why, why_len, "initial must be finite");
        return 1;
    }
    memset(state, 0, BLD_BUF_OFFSET);
    memcpy(&d->cfg, cfg, sizeof *cfg);
    d->n = n;
    d->head = 0;
    buf = buffer(state);
    for (i = 0; i < n; ++i)
        buf[i] = cfg->initial;
    return 0;
}

int bld_step(void *state, const bld_Inputs *in, bld_Outputs *out, char *why, size_t why_len)
{
    DelayHeader *d = (DelayHeader *)state;
    double *buf = buffer(state);
    (void)why;
    (void)why_len;
    if (d->n == 0) { /* pass-through */
        out->out = in->u;
        out->y = NAN;
        return 0;
    }
    out->out = buf[d->head];
    buf[d->head] = in->u;
    d->head = d->head + 1 == d->n ? 0 : d->head + 1;
    out->y = buf[d->head];
    return 0;
}

double bld_peek(const void *state)
{
    const DelayHeader *d = (const DelayHeader *)state;
    return d->n ? cbuffer(state)[d->head] : NAN;
}

long bld_n(const void *state) { return ((const DelayHeader *)state)->n; }

int bld_state_check(const void *state, size_t size, double D, double h, char *why, size_t why_len)
{
    const DelayHeader *d = (const DelayHeader *)state;
    long n = 0;
    if (bld_samples(D, h, &n, why, why_len))
        return 1;
    if (!state || size != BLD_BUF_OFFSET + (size_t)n * sizeof(double)) {
        if (why && why_len)
            snprintf(why, why_len, "its size is not that of %ld samples", n);
        return 1;
    }
    if (d->n != n || d->head < 0 || (n > 0 && d->head >= n) || (n == 0 && d->head != 0)) {
        if (why && why_len)
            snprintf(why, why_len, "its sample count or ring-buffer head is out of range (n = %ld, head = %ld, "
                     "%ld samples expected)", d->n, d->head, n);
        return 1;
    }
    if (!(d->cfg.D == D && d->cfg.h == h)) {
        if (why && why_len)
            snprintf(why, why_len, "its delay or step is not the instance's");
        return 1;
    }
    return 0;
}
