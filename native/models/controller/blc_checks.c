/* BilateralController algorithm: the FMU names in the messages, the configuration's RDOB blocks and the
 * checks shared by the presets (the design fingerprints, controller.fingerprints.check_designs; the divergence
 * latch every preset's step ends with).  See blc_internal.h. */
#include "blc_internal.h"
#include "bl_fnv1a.h"

/* The FMU name of the config field at byte `offset` (BLC_FIELDS, generated from the declarations:
 * no parameter name is written here) */
const char *blc_field_name(size_t offset)
{
    int i;
    for (i = 0; i < BLC_NFIELDS; i++)
        if (BLC_FIELDS[i].offset == offset) return BLC_FIELDS[i].name;
    return "?";
}

/* the name of the field (or block) `field` points to in *c */
const char *blc_name_at(const blc_Config *c, const void *field)
{
    return blc_field_name((size_t)((const char *)field - (const char *)c));
}

int blc_check_finite_block(const double *c, int n, const char *name, char *why, size_t why_len)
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
int blc_check_denominators(const blc_Config *c, const double *qd, const double *kd, char *why, size_t why_len)
{
    const double *den[2];
    int k;
    den[0] = qd;
    den[1] = kd;
    for (k = 0; k < 2; k++)
        if (den[k][0] == 0.0) {
            WHY("%s_0 must be non-zero (the RDOB filter denominator)", blc_name_at(c, den[k]));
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

/* controller.fingerprints.fingerprint: 64-bit FNV-1a over the bits of each covered value, 8 bytes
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

/* controller.fingerprints.check_designed_for: the block's run-time inputs equal, bit for bit, what it was designed for */
int blc_designed_for(const blc_Config *c, int block, char *why, size_t why_len)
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

/* controller.fingerprints.check_designs: the last check of the set-up (docs/designs.md, no silent mismatch) */
int blc_designs_check(const blc_Config *c, char *why, size_t why_len)
{
    int used[6], n = 0, i;
    if (c->preset == BLC_PRESET_PAPER) {
        if (c->observer == BLC_OBSERVER_RDOB) { used[n++] = BLD_paper_s; used[n++] = BLD_paper_I; }
    } else if (c->robust_observer) {
        used[n++] = BLD_robust_s; used[n++] = BLD_robust_I;
        if (c->preset == BLC_PRESET_ADAPTIVE) { used[n++] = BLD_adaptive_s; used[n++] = BLD_adaptive_I; }
    }
    for (i = 0; i < n; i++)
        if (c->preset == BLC_PRESET_PAPER && blc_designed_for(c, used[i], why, why_len)) return BLC_REFUSED;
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

int blc_check_enum(int v, int n, const char *name, const char *items, char *why, size_t why_len)
{
    if (v >= 1 && v <= n) return BLC_OK;
    WHY("%s = %d must be one of %s", name, v, items);
    return BLC_REFUSED;
}

/* coefficient block `poly` (0 q_num, 1 q_den, 2 ks_num, 3 ks_den) of one axis' RDOB: the robust preset's (Q_w)
 * or (narrow) the adaptive Q_n */
const double *blc_rdob_poly(const blc_Config *c, int narrow, int axis, int poly)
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

const double *blc_robust_poly(const blc_Config *c, int axis, int poly) { return blc_rdob_poly(c, 0, axis, poly); }

/* AxisController.step (bilateral.control.interface), after a preset's _step: the rows [u, uf, d_hat,
 * y_hat, s] per axis; diverged when u, uf, y_hat or s (CHECKED) is non-finite or beyond the bound,
 * then u and s as computed are kept for the message (tripped) and the outputs beyond the bound are 0.
 * Returns 1 (ok) or 0 (diverged). */
int blc_latch(State *s, double out[2][5], double bound)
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
