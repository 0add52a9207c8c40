/* SignalSource algorithm: the C twin of bilateral.plants.signals.Signal and of the SignalSource
 * face's counted clock (plants/bilateral_signal_source.py): y = value(t0 + n h), y_next =
 * value(t0 + (n + 1) h). */
#include "bl_strict_fp.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bl_math.h"
#include "bl_repr.h"
#include "SignalSource_ranges.h"
#include "signal_source.h"

static const double PI = 3.141592653589793; /* math.pi */

typedef struct {
    bls_Config cfg;
    double t0, h; /* start and step of the current run of equal steps */
    long n;       /* steps taken in this run */
    /* y_next of the last step, which is this step's y: the same expression, value(t0 + (n + 1) h),
     * with the same t0, h and n, so the same bits -- one sin a step instead of two */
    double next_y;
    long next_n;  /* the n it is y for; -1: none (a new run of steps, a retune) */
} Source;

int bls_validate(const bls_Config *c, char *why, size_t why_len)
{
    if (c->kind < BLS_CONSTANT || c->kind > BLS_RAMP) {
        if (why && why_len)
            snprintf(why, why_len, "signal kind must be one of 1 (constant), 2 (step), 3 (sine), 4 (ramp), got %d",
                     c->kind);
        return 1;
    }
    /* each field in declaration order (SignalSource_ranges.h, generated from bilateral.parameters.signal) */
    BLR_SIGNAL(BLR_CHECK, c)
    return 0;
}

double bls_value(const bls_Config *c, double t)
{
    double tau;
    if (c->kind == BLS_CONSTANT)
        return c->offset;
    /* a small tolerance so a step placed on a sample instant switches at that sample */
    if (t < c->start_time - 1e-12)
        return c->offset;
    if (c->kind == BLS_STEP)
        return c->offset + c->amplitude;
    tau = t - c->start_time;
    if (c->kind == BLS_SINE)
        return c->offset + c->amplitude * bl_sin(2.0 * PI * c->frequency * tau + c->phase);
    return c->offset + c->amplitude * tau;
}

size_t bls_state_size(const bls_Config *cfg)
{
    (void)cfg;
    return sizeof(Source);
}

int bls_init(void *state, const bls_Config *cfg, double t_start, char *why, size_t why_len)
{
    Source *s = (Source *)state;
    char a[BL_REPR_LEN];
    if (bls_validate(cfg, why, why_len))
        return 1;
    if (!(isfinite(cfg->preview_h) && cfg->preview_h > 0.0)) {
        if (why && why_len)
            snprintf(why, why_len, "preview step %s s must be > 0", bl_repr(a, sizeof a, cfg->preview_h));
        return 1;
    }
    if (!isfinite(t_start)) {
        if (why && why_len)
            snprintf(why, why_len, "start time must be finite");
        return 1;
    }
    memset(s, 0, sizeof *s);
    memcpy(&s->cfg, cfg, sizeof *cfg);
    s->t0 = t_start;
    s->h = cfg->preview_h;
    s->n = 0;
    s->next_n = -1;
    return 0;
}

void bls_outputs(const void *state, bls_Outputs *out)
{
    const Source *s = (const Source *)state;
    out->y = bls_value(&s->cfg, s->t0 + (double)s->n * s->h);
    out->y_next = bls_value(&s->cfg, s->t0 + (double)(s->n + 1) * s->h);
}

int bls_step(void *state, double t, double h, bls_Outputs *out, char *why, size_t why_len)
{
    Source *s = (Source *)state;
    char a[BL_REPR_LEN];
    if (!(isfinite(t) && isfinite(h) && h > 0.0)) {
        if (why && why_len)
            snprintf(why, why_len, "step h = %s s from a finite t must be > 0", bl_repr(a, sizeof a, h));
        return 1;
    }
    if (fabs(h - s->h) > 1e-12 * s->h) { /* a new run of steps */
        s->t0 = t;
        s->n = 0;
        s->h = h;
        s->next_n = -1;
    }
    s->n += 1;
    if (out) {
        out->y = s->next_n == s->n ? s->next_y : bls_value(&s->cfg, s->t0 + (double)s->n * s->h);
        out->y_next = bls_value(&s->cfg, s->t0 + (double)(s->n + 1) * s->h);
        s->next_y = out->y_next;
        s->next_n = s->n + 1;
    }
    return 0;
}

int bls_retune(void *state, bls_Param which, double value, char *why, size_t why_len)
{
    Source *s = (Source *)state;
    bls_Config c;
    char a[BL_REPR_LEN];
    memcpy(&c, &s->cfg, sizeof c); /* bytes, padding included */
    switch (which) {
    case BLS_KIND:
        if (!(value >= 1.0 && value <= 4.0 && value == floor(value))) {
            if (why && why_len)
                snprintf(why, why_len, "signal kind must be one of 1 (constant), 2 (step), 3 (sine), 4 (ramp), got %s",
                         bl_repr(a, sizeof a, value));
            return 1;
        }
        c.kind = (int)value;
        break;
    case BLS_AMPLITUDE: c.amplitude = value; break;
    case BLS_FREQUENCY: c.frequency = value; break;
    case BLS_PHASE: c.phase = value; break;
    case BLS_OFFSET: c.offset = value; break;
    case BLS_START_TIME: c.start_time = value; break;
    default:
        if (why && why_len)
            snprintf(why, why_len, "not a tunable SignalSource parameter");
        return 1;
    }
    if (bls_validate(&c, why, why_len))
        return 1;
    memcpy(&s->cfg, &c, sizeof c); /* the signal is a pure function of t: the clock is kept */
    s->next_n = -1;                 /* (but not the value computed with the old parameters) */
    return 0;
}

int bls_state_check(const void *state, size_t size, double preview_h, char *why, size_t why_len)
{
    const Source *s = (const Source *)state;
    if (!state || size != sizeof(Source)) {
        if (why && why_len)
            snprintf(why, why_len, "its size is not a signal source's");
        return 1;
    }
    if (bls_validate(&s->cfg, why, why_len))
        return 1;
    if (!(s->cfg.preview_h == preview_h && isfinite(s->t0) && isfinite(s->h) && s->n >= 0 && s->next_n >= -1)) {
        if (why && why_len)
            snprintf(why, why_len, "its preview step, clock or step count is out of range");
        return 1;
    }
    return 0;
}
