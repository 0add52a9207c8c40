/* The generic engine of a system of models (see bl_system.h): initialization and Gauss-Seidel steps
 * of component instances through their model hooks.  No globals, no pointers in the state block. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "bl_system.h"

#define ALIGN 16u
#define STEP_TOLERANCE 1e-9 /* relative, as the FMI layer's time checks */
enum { KNOWN = 1, STALE = 2 }; /* a component's initialization flags */

/* The state block: this header, then per component its values offset, state offset and state size
 * (uint64 each), the values, the connected values of the last initialization round, scratch flags
 * and the components' state blocks (each ALIGN-aligned). */
typedef struct {
    uint64_t steps;  /* steps of the components' h taken since t0 */
    double t0;
    uint64_t begun;  /* the components' begin hooks have run (the first step) */
    uint64_t last;   /* offset of the connected values of the last initialization round */
    uint64_t flags;  /* offset of the scratch flags (max(max_nvars, ncomponents) bytes) */
} Head;

static size_t aligned(size_t n) { return (n + ALIGN - 1u) & ~(size_t)(ALIGN - 1u); }

static uint64_t *value_off(void *state) { return (uint64_t *)((Head *)state + 1); }
static uint64_t *state_off(const BLSystem *s, void *state) { return value_off(state) + s->ncomponents; }
static uint64_t *state_len(const BLSystem *s, void *state) { return value_off(state) + 2u * s->ncomponents; }

static double *values_of(void *state, unsigned i) { return (double *)((unsigned char *)state + value_off(state)[i]); }
static void *block_of(const BLSystem *s, void *state, unsigned i) {
    return (unsigned char *)state + state_off(s, state)[i];
}

static unsigned ninputs_total(const BLSystem *s) {
    unsigned n = 0;
    for (unsigned i = 0; i < s->ncomponents; i++) n += s->components[i].ninputs;
    return n;
}

/* bytes before the first component state block; the other offsets into *value_at etc. if not NULL */
static size_t fixed_part(const BLSystem *s, uint64_t *values_at, uint64_t *last_at, uint64_t *flags_at) {
    size_t off = sizeof(Head) + 3u * s->ncomponents * sizeof(uint64_t);
    unsigned nflags = s->max_nvars > s->ncomponents ? s->max_nvars : s->ncomponents;
    for (unsigned i = 0; i < s->ncomponents; i++) {
        if (values_at) values_at[i] = off;
        off += s->components[i].model->nvars * sizeof(double);
    }
    if (last_at) *last_at = off;
    off += ninputs_total(s) * sizeof(double);
    if (flags_at) *flags_at = off;
    return aligned(off + nflags);
}

/* component i's values from the system's: its declared starts, the system's start values, then the
 * system's parameters that are component i's */
static void fill_values(const BLSystem *s, unsigned i, const double *v, double *dst) {
    const BLComponent *c = &s->components[i];
    for (unsigned j = 0; j < c->model->nvars; j++) dst[j] = c->model->vars[j].start;
    for (unsigned j = 0; j < c->nstarts; j++) dst[c->start_vr[j]] = c->start_value[j];
    for (unsigned p = 0; p < s->nports; p++)
        if (s->ports[p].component == i && c->model->vars[s->ports[p].vr].causality == BL_PARAMETER)
            dst[s->ports[p].vr] = v[p];
}

/* the reason a component gives, as "<name>: <reason>" in why */
static char *prefixed(const BLComponent *c, char *why, size_t why_len, size_t *rest) {
    int n = snprintf(why, why_len, "%s: ", c->name);
    size_t k = n < 0 ? 0 : (size_t)n < why_len ? (size_t)n : why_len - 1;
    *rest = why_len - k;
    return why + k;
}

static BLInstance *sub(const BLSystem *s, BLInstance *inst, unsigned i) {
    return bl_sub_instance(inst, i, s->components[i].model, s->components[i].name);
}

int bl_system_check(const BLSystem *s, const double *v, double *scratch, char *why, size_t why_len) {
    char reason[256], shown[40];
    for (unsigned i = 0; i < s->ncomponents; i++) {
        const BLComponent *c = &s->components[i];
        size_t rest;
        char *text = prefixed(c, why, why_len, &rest);
        fill_values(s, i, v, scratch);
        for (unsigned j = 0; j < c->model->nvars; j++) {
            const BLVar *var = &c->model->vars[j];
            if (var->causality == BL_OUTPUT || !bl_check_value(var, scratch[j], reason, sizeof reason)) continue;
            snprintf(why, why_len, "%s.%s = %s refused: %s", c->name, var->name,
                     bl_value_text(var, scratch[j], shown, sizeof shown), reason);
            return 1;
        }
        if (c->model->check && c->model->check(scratch, text, rest) != 0) return 1;
    }
    return 0;
}

/* component i's state size for values w: after the first step with h, before it with 0 (as the FMI
 * layer asks a model whose state depends on h, i.e. that has a begin hook) */
static size_t component_size(const BLComponent *c, const double *w, double h) {
    return c->model->state_size(w, c->model->begin ? h : 0.0);
}

size_t bl_system_state_size(const BLSystem *s, const double *v, double h, double *scratch) {
    size_t total = fixed_part(s, NULL, NULL, NULL);
    for (unsigned i = 0; i < s->ncomponents; i++) {
        fill_values(s, i, v, scratch);
        total += aligned(component_size(&s->components[i], scratch, h > 0.0 ? s->step : 0.0));
    }
    return total;
}

/* setup of component i (its sample at t0) on a zeroed block, as the FMI layer builds a model */
static int build(const BLSystem *s, BLInstance *inst, void *state, unsigned i, double t0, char *why,
                 size_t why_len) {
    const BLComponent *c = &s->components[i];
    BLInstance *si = sub(s, inst, i);
    size_t rest;
    char *text = prefixed(c, why, why_len, &rest);
    if (!si) {
        snprintf(text, rest, "out of memory");
        return 1;
    }
    memset(block_of(s, state, i), 0, (size_t)state_len(s, state)[i]);
    return c->model->setup(si, block_of(s, state, i), values_of(state, i), t0, text, rest);
}

static double source_value(void *state, const BLConnection *k) {
    double x = values_of(state, k->src.component)[k->src.vr];
    return k->transformed ? x * k->factor + k->offset : x;
}

static void put_outputs(const BLSystem *s, void *state, double *v) {
    for (unsigned j = 0; j < s->noutputs; j++) {
        const BLPort *p = &s->ports[s->outputs[j]];
        v[s->outputs[j]] = values_of(state, p->component)[p->vr];
    }
}

int bl_system_setup(const BLSystem *s, BLInstance *inst, void *state, double *v, double t0, char *why,
                    size_t why_len) {
    Head *hd = (Head *)state;
    uint64_t last_at, flags_at;
    size_t off = fixed_part(s, value_off(state), &last_at, &flags_at);
    double *last;
    unsigned char *flags;
    hd->steps = 0;
    hd->t0 = t0;
    hd->begun = 0;
    hd->last = last_at;
    hd->flags = flags_at;
    for (unsigned i = 0; i < s->ncomponents; i++) {
        fill_values(s, i, v, values_of(state, i));
        state_off(s, state)[i] = off;
        state_len(s, state)[i] = component_size(&s->components[i], values_of(state, i), 0.0);
        off += aligned((size_t)state_len(s, state)[i]);
    }
    last = (double *)((unsigned char *)state + hd->last);
    flags = (unsigned char *)state + hd->flags; /* per component: KNOWN (built once), STALE (an input changed) */
    memset(flags, STALE, s->ncomponents);
    /* N rounds at most, until no connected value changes (the master's initialization).  A component
     * is built again only if one of its inputs changed: its setup is a function of its values, so
     * building it again from the same values (as the master does at each round and at
     * exitInitializationMode) gives the same bytes. */
    for (unsigned round = 0; round < s->ncomponents; round++) {
        int changed = 0;
        unsigned n = 0;
        for (unsigned k = 0; k < s->ncomponents; k++) {
            unsigned i = s->order[k];
            const BLComponent *c = &s->components[i];
            double *vi = values_of(state, i);
            for (unsigned j = 0; j < c->ninputs; j++)
                if (flags[c->inputs[j].src.component] & KNOWN) {
                    double x = source_value(state, &c->inputs[j]);
                    if (!(x == vi[c->inputs[j].dst_vr])) flags[i] |= STALE;
                    vi[c->inputs[j].dst_vr] = x;
                }
            if (flags[i] & STALE) {
                if (build(s, inst, state, i, t0, why, why_len) != 0) return 1;
                flags[i] = KNOWN;
            }
        }
        for (unsigned i = 0; i < s->ncomponents; i++)
            for (unsigned j = 0; j < s->components[i].ninputs; j++, n++) {
                const BLPort *src = &s->components[i].inputs[j].src;
                double x = values_of(state, src->component)[src->vr];
                if (round == 0 || !(x == last[n])) changed = 1;
                last[n] = x;
            }
        if (!changed) break;
    }
    put_outputs(s, state, v);
    return 0;
}

/* the number of the components' steps in a communication step h (a double: no overflow), or 0
 * and the reason if h is not a whole number of them, -1 if more than BL_SYSTEM_MAX_INNER_STEPS */
static long inner_steps(const BLSystem *s, double h, char *why, size_t why_len) {
    double m = floor(h / s->step + 0.5);
    if (!(m >= 1.0) || fabs(m * s->step - h) > STEP_TOLERANCE * h) {
        snprintf(why, why_len, "communication step %.17g s is not a whole multiple of the system's step %.17g s",
                 h, s->step);
        return 0;
    }
    if (!(m <= (double)BL_SYSTEM_MAX_INNER_STEPS)) {
        snprintf(why, why_len, "communication step %.17g s is %.17g steps of the system's step %.17g s; at most %ld "
                 "are taken in one doStep (%.17g s)", h, m, s->step, BL_SYSTEM_MAX_INNER_STEPS,
                 (double)BL_SYSTEM_MAX_INNER_STEPS * s->step);
        return -1;
    }
    return (long)m;
}

int bl_system_check_step(const BLSystem *s, BLInstance *inst, const double *v, double h, double *scratch,
                         char *why, size_t why_len) {
    long m = inner_steps(s, h, why, why_len);
    (void)inst, (void)v, (void)scratch;
    return m > 0 ? 0 : m < 0 ? BL_ERROR : 1;
}

/* the period component i must be stepped with, if it has one (the FMI layer's rule) */
static int fixed_period(const BLComponent *c, const double *w, double *period) {
    if (c->model->fixed_step) return c->model->fixed_step(w, period);
    if (c->model->step_vr >= 0) {
        *period = w[c->model->step_vr];
        return 1;
    }
    return 0;
}

int bl_system_begin(const BLSystem *s, BLInstance *inst, void *state, double *v, double h, double *scratch,
                    char *why, size_t why_len) {
    uint64_t *offs = state_off(s, state), *lens = state_len(s, state);
    size_t off = fixed_part(s, NULL, NULL, NULL);
    (void)h;
    for (unsigned i = 0; i < s->ncomponents; i++) {
        const BLComponent *c = &s->components[i];
        double period;
        size_t rest;
        char *text = prefixed(c, why, why_len, &rest);
        BLInstance *si = sub(s, inst, i);
        if (c->model->check_step && c->model->check_step(si, values_of(state, i), s->step, text, rest) != 0) return 1;
        if (fixed_period(c, values_of(state, i), &period) && fabs(s->step - period) > STEP_TOLERANCE * period) {
            snprintf(text, rest, "the system's step %.17g s differs from the fixed sample period %s = %.17g s",
                     s->step, c->model->step_vr >= 0 ? c->model->vars[c->model->step_vr].name : "of this model", period);
            return 1;
        }
    }
    /* the new layout: each block moved up to its new place (the last first), its new bytes zero;
     * a block's new place is the total less the blocks from it on (no table of offsets needed) */
    for (unsigned i = 0; i < s->ncomponents; i++) {
        size_t size = (size_t)lens[i];
        if (s->components[i].model->begin) {
            fill_values(s, i, v, scratch);
            size = component_size(&s->components[i], scratch, s->step);
        }
        if (size < lens[i]) {
            snprintf(why, why_len, "%s: its state would shrink at the first step", s->components[i].name);
            return 1;
        }
        off += aligned(size);
    }
    for (unsigned i = s->ncomponents; i-- > 0;) {
        unsigned char *base = (unsigned char *)state;
        size_t size = (size_t)lens[i];
        if (s->components[i].model->begin) {
            fill_values(s, i, v, scratch);
            size = component_size(&s->components[i], scratch, s->step);
        }
        off -= aligned(size);
        memmove(base + off, base + offs[i], (size_t)lens[i]);
        memset(base + off + lens[i], 0, size - (size_t)lens[i]);
        offs[i] = off;
        lens[i] = size;
    }
    for (unsigned i = 0; i < s->ncomponents; i++) {
        const BLComponent *c = &s->components[i];
        size_t rest;
        char *text = prefixed(c, why, why_len, &rest);
        if (c->model->begin && c->model->begin(sub(s, inst, i), block_of(s, state, i), values_of(state, i), s->step,
                                               text, rest) != 0)
            return 1;
    }
    ((Head *)state)->begun = 1;
    return 0;
}

int bl_system_step(const BLSystem *s, BLInstance *inst, void *state, double *v, double t, double h, char *why,
                   size_t why_len) {
    Head *hd = (Head *)state;
    unsigned char *base = (unsigned char *)state;
    const uint64_t *voff = value_off(state), *soff = state_off(s, state);
    long m = inner_steps(s, h, why, why_len); /* the layer keeps h the first step's (checked then) */
    (void)t;
    if (m <= 0) return 1;
    for (long j = 0; j < m; j++) {
        /* the counted grid t0 + k h, as the master passes it */
        double tk = hd->t0 + (double)hd->steps * s->step;
        for (unsigned k = 0; k < s->ncomponents; k++) {
            unsigned i = s->order[k];
            const BLComponent *c = &s->components[i];
            double *vi = (double *)(base + voff[i]);
            for (unsigned q = 0; q < c->ninputs; q++) {
                const BLConnection *x = &c->inputs[q];
                double y = ((const double *)(base + voff[x->src.component]))[x->src.vr];
                vi[x->dst_vr] = x->transformed ? y * x->factor + x->offset : y;
            }
            if (c->model->step(sub(s, inst, i), base + soff[i], vi, tk, s->step, why, why_len) != 0) {
                /* the component's reason, after its name: prefixed only on failure, so the step loop
                 * formats nothing (prefixed() would write the name before every step) */
                char text[512];
                snprintf(text, sizeof text, "%s", why);
                snprintf(why, why_len, "%s: %s", c->name, text);
                return 1;
            }
        }
        hd->steps++;
    }
    put_outputs(s, state, v);
    return 0;
}

#define REFUSE(...) do { snprintf(why, why_len, __VA_ARGS__); return 1; } while (0)

int bl_system_validate(const BLSystem *s, const double *v, const void *state, size_t size, double h, double *scratch,
                       char *why, size_t why_len) {
    uint64_t last_at, flags_at;
    size_t values_at = sizeof(Head) + 3u * s->ncomponents * sizeof(uint64_t); /* fixed_part's layout */
    const unsigned char *base = (const unsigned char *)state;
    const Head *hd = (const Head *)state;
    const uint64_t *voff, *soff, *lens;
    size_t off;
    off = fixed_part(s, NULL, &last_at, &flags_at);
    if (!state || size < off) REFUSE("its size is smaller than its fixed part");
    voff = (const uint64_t *)(hd + 1);
    soff = voff + s->ncomponents;
    lens = voff + 2u * s->ncomponents;
    if (hd->begun != (h > 0.0 ? 1u : 0u)) REFUSE("its first-step flag is not the instance's");
    if (hd->last != last_at || hd->flags != flags_at || !isfinite(hd->t0)) REFUSE("its header is out of range");
    for (unsigned i = 0; i < s->ncomponents; i++) {
        const BLComponent *c = &s->components[i];
        const double *w = (const double *)(const void *)(base + values_at);
        char reason[200];
        if (voff[i] != values_at) REFUSE("its offset table is out of range (values of %s)", c->name);
        values_at += c->model->nvars * sizeof(double);
        if (soff[i] != off || lens[i] > size - off || aligned((size_t)lens[i]) > size - off)
            REFUSE("its offset table is out of range (state of %s)", c->name);
        fill_values(s, i, v, scratch);
        for (unsigned j = 0; j < c->model->nvars; j++) {
            const BLVar *var = &c->model->vars[j];
            const double x = w[j];
            const char *bad;
            if (var->type != BL_REAL && !(x >= -2147483648.0 && x <= 2147483647.0 && x == floor(x)))
                REFUSE("%s.%s is not a valid integer", c->name, var->name);
            if (var->causality != BL_PARAMETER) continue;
            if ((bad = bl_check_value(var, x, reason, sizeof reason)) != NULL)
                REFUSE("%s.%s is refused: %s", c->name, var->name, bad);
            if (var->variability != BL_TUNABLE && !(x == scratch[j]))
                REFUSE("%s.%s is not the instance's", c->name, var->name);
        }
        if (lens[i] != component_size(c, w, hd->begun ? s->step : 0.0))
            REFUSE("the state size of %s is not that of its parameters", c->name);
        if (c->model->validate) {
            size_t rest;
            char *text = prefixed(c, why, why_len, &rest);
            if (c->model->validate(w, base + off, (size_t)lens[i], hd->begun ? s->step : 0.0, text, rest) != 0) return 1;
        } else if (lens[i] != 0) {
            REFUSE("%s holds a state block, but its model keeps none", c->name);
        }
        off += aligned((size_t)lens[i]);
    }
    if (off != size) REFUSE("its size is not the sum of its components'");
    return 0;
}
#undef REFUSE

int bl_system_retune(const BLSystem *s, BLInstance *inst, void *state, double *v, const unsigned char *changed,
                     char *why, size_t why_len) {
    unsigned char *flags = (unsigned char *)state + ((Head *)state)->flags;
    for (unsigned i = 0; i < s->ncomponents; i++) {
        const BLComponent *c = &s->components[i];
        int any = 0;
        size_t rest;
        char *text;
        memset(flags, 0, c->model->nvars);
        for (unsigned p = 0; p < s->nports; p++)
            if (changed[p] && s->ports[p].component == i) {
                values_of(state, i)[s->ports[p].vr] = v[p];
                flags[s->ports[p].vr] = 1;
                any = 1;
            }
        if (!any) continue;
        if (!c->model->retune) {
            snprintf(why, why_len, "%s: parameters cannot be changed while running", c->name);
            return 1;
        }
        text = prefixed(c, why, why_len, &rest);
        if (c->model->retune(sub(s, inst, i), block_of(s, state, i), values_of(state, i), flags, text, rest) != 0)
            return 1;
    }
    return 0;
}
