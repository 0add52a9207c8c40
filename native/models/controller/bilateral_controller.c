/* BilateralController algorithm, C99: the state and the entry points of bilateral_controller.h (init,
 * step, outputs, state check, retune); the presets, filters and checks are in the blc_*.c files
 * (README.md), their shared layout in blc_internal.h. */
#include "blc_internal.h"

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

/* the several-lines part of an adaptive axis (A14)-(A17): its indices and counts inside their arrays */
static int lines_valid(const Adapt *ad)
{
    const Finder *fd = &ad->fd;
    int k;
    if (ad->lines < 1 || ad->lines > BLC_MAX_LINES) return 0;
    if (ad->lines == 1) return 1;
    if (fd->W < 1 || fd->W > BLC_PEAK_MAX_WINDOW || fd->H < 1 || fd->n < 0 || fd->k_lo < 2 || fd->k_hi < fd->k_lo ||
        fd->nb != fd->k_hi + 4 || fd->nb > BLC_PEAK_MAX_BINS || fd->n_max != ad->lines || fd->hp.n != 1 ||
        fd->lp.n != 1 || ad->t_hp.n != 1 || ad->t_lp.n != 1 || ad->n_cands < 0 || ad->n_cands > ad->lines ||
        !ad->sec[0].active)
        return 0;
    for (k = 1; k < ad->lines; k++)
        if (ad->sec[k].hp.n != 1 || ad->sec[k].lp.n != 1) return 0;
    return 1;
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
    rc = cfg->preset == BLC_PRESET_PAPER ? blc_paper_validate(s, why, why_len) : blc_robust_check(s, why, why_len);
    if (rc == BLC_OK) rc = blc_designs_check(cfg, why, why_len);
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
    if (cfg->preset == BLC_PRESET_PAPER) blc_paper_init(s);
    else blc_robust_init(s);
    if (cfg->preset == BLC_PRESET_ADAPTIVE) blc_adaptive_init(s);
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
    ok = s->cfg.preset == BLC_PRESET_PAPER ? blc_paper_step(s, in) : blc_robust_step(s, in);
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
                (!obs_valid(&ax->ad.narrow, n, 0) || ax->ad.hp.n != 1 || ax->ad.lp.n != 1 || ax->ad.rl1.n != 1 ||
                 ax->ad.rl2.n != 1 || ax->ad.rh.n != 1 || ax->ad.ev_hp.n != 1 || ax->ad.nqn_num < 1 ||
                 ax->ad.nqn_num > MAXN || ax->ad.nqn_den < 1 || ax->ad.nqn_den > MAXN || ax->ad.nqw_num < 1 ||
                 ax->ad.nqw_num > MAXN || ax->ad.nqw_den < 1 || ax->ad.nqw_den > MAXN || !lines_valid(&ax->ad)))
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
        rc = f->gain_axis < 0 ? blc_paper_ranges(c, why, why_len) : blc_gains_validate(c, f->gain_axis, why, why_len);
    else
        rc = blc_robust_validate(c, why, why_len);
    if (rc) { *field = old; return BLC_REFUSED; }
    if (c->preset != BLC_PRESET_PAPER) {
        s->beta = c->beta;
    } else if (f->gain_axis < 0) {
        s->beta = blc_coupling(c);
    } else {
        Gains g = blc_gains_of(c, f->gain_axis);
        blc_paper_set_gains(&s->pa[f->gain_axis], &g, c);
    }
    return BLC_OK;
}
