/* BilateralController algorithm, C99: the private header of its files (see bilateral_controller.h and
 * README.md): the state layout, the shared constants and macros, and the functions one file gives the others.
 *
 * Every function mirrors one Python function (named in its comment) with the same
 * floating-point operations in the same order, so that the results are bit for bit
 * those of the Python edition (same libm).  Keep it that way: no reassociation, no
 * "simplifications", no fused multiply-add (bl_strict_fp.h; -ffp-contract=off for other compilers).
 * Every file of the algorithm includes this header first.
 */
#ifndef BLC_INTERNAL_H
#define BLC_INTERNAL_H

#include "bl_strict_fp.h" /* first: no FMA contraction (native/models/plants) */

#include "bilateral_controller.h"
#include "bl_math.h" /* the elementary functions, the same bits everywhere (native/models/plants) */
#include "bl_repr.h" /* Python's repr(float) for the reasons (native/models/plants) */
/* generated from the declarations: the declared ranges, the design blocks (bilateral.build.cgen) and the
 * field table BLC_FIELDS (bilateral.build.controller_config) with which the names in the messages and the
 * retune table are looked up -- no parameter name is written in the algorithm */
#include "BilateralController_ranges.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define MAXN 12 /* longest filter polynomial (robust.FMU_TAPS) */
#define NY 3    /* len(F_j) = deg A + 1 (gpc.DelayPredictor.n_y) */
#define MAGIC 0x424c4331u /* "BLC1" */
#define MAX_DELAY (1 << 24) /* samples; keeps every index computation inside int */

#define WHY(...) ((why && why_len) ? (void)snprintf(why, why_len, __VA_ARGS__) : (void)0)

/* repr(x) into a local buffer `buf` (a char array), as an expression */
#define REPR(buf, x) bl_repr(buf, sizeof buf, (x))

#define NAME(f) blc_field_name(offsetof(blc_Config, f))
#define AXIS_NAME(c, f, axis) blc_name_at(c, &BLC_AXIS_FIELD(c, f, axis))

/* ------------------------------------------------------------------ state */

/* bilateral.control.filters.Filter: B/A in direct form II transposed. */
typedef struct {
    double b[MAXN], a[MAXN], z[MAXN];
    int n; /* order = len - 1 */
} Filt;

/* filters.SharedDenominatorFilter: (B1 u1 + B2 u2)/A in one DF-II-T state. */
typedef struct {
    double b1[MAXN], b2[MAXN], a[MAXN], z[MAXN];
    int n;
    double u1, y;
} Shared;

enum { OBS_NONE = 0, OBS_RDOB = 1, OBS_DOB = 2 };

/* observers.NoObserver / RDOB / DOB, wrapped in InputDelayed when encoder_delay > 0. */
typedef struct {
    int kind, fused;
    Filt f1, f2;   /* RDOB: KS, Q (unfused); DOB: A/B, Q_S */
    Shared sh;     /* RDOB fused */
    double u_prev; /* DOB: u(k-1) */
    size_t fifo;   /* offset (in doubles) of InputDelayed's FIFO in the tail */
} Obs;

/* Paper preset, one axis: nsmp._Axis with its predictor and observer. */
typedef struct {
    int gpc;                  /* 1: gpc.DelayPredictor, 0: gpc.OneStepModel */
    size_t c_now, c_next, hist; /* DelayPredictor arrays (offsets in the tail), NY + d + 1 each */
    double g0;
    double os_a1, os_a2, os_b0, os_b1, os_y0, os_y1, os_u_prev; /* OneStepModel */
    double c, inv_c, tk1, tk2, tk3, alpha1, alpha2, rho;        /* gains, ReachingLaw */
    int w_now_none;
    double w_now_pow, w_next_pow;
    double ym_prev, uf;
    Obs obs;
} PaperAxis;

/* smith.NominalModel */
typedef struct {
    double K, tau, dt, p, q, a12, b1, b2, theta, omega;
} Nominal;

/* adaptive.FrequencyTracker */
typedef struct {
    double rho, rho_gate, lam, p_max, a_lo, a_hi, a, P, v1, v2, u1, u2, px, pe, pf, tbeta, tbeta_fast;
} Tracker;

#define BLC_MAX_LINES 5        /* the adaptive_lines range's maximum */
#define BLC_PEAK_MAX_WINDOW 2048 /* adaptive.PEAK_MAX_WINDOW */
#define BLC_PEAK_MAX_BINS 256  /* adaptive.PEAK_MAX_BINS */

/* adaptive._Section: one line section (A16); section 0's tracker, band-pass, frequency and phasor are Adapt's */
typedef struct {
    Tracker tr;
    Filt hp, lp;
    double theta, x1, x2, g, centre, anchor;
    int active, miss, hits;
} Section;

/* adaptive.LineFinder (A14)-(A15) */
typedef struct {
    int W, H, k_lo, k_hi, nb, n_max;
    long long n;
    double df, floor, prom, rel, sep;
    double cs[BLC_PEAK_MAX_BINS], sn[BLC_PEAK_MAX_BINS], re[BLC_PEAK_MAX_BINS], im[BLC_PEAK_MAX_BINS];
    double buf[BLC_PEAK_MAX_WINDOW];
    Filt hp, lp;
} Finder;

/* Adaptive preset, one axis: adaptive.AdaptiveRejection (its wide RDOB is RobustAxis.obs). */
typedef struct {
    Obs narrow;   /* the low-noise RDOB Q_n */
    Filt hp, lp;  /* band-pass in front of the tracker */
    Tracker tr;   /* FrequencyTracker */
    double rho_lock, rho_acquire;
    double line_r, line_r0, x1, x2, x0; /* LineObserver: phasor x1, x2 and constant x0 */
    double line_r_lock, line_r_fast; /* its radius with the gate open / shut (A8c) */
    double qn0, qw0; /* DC gains of z^-m Q_n, z^-m Q_w (A7) */
    double gate_on, gate_off, g_beta, g_shut, f_beta, theta, g, d_c;
    Filt rl1, rl2, rh; /* the residual gate's two low-passes and high-pass (A12) */
    double resid_on, resid_off, resid_max, b_beta, p_lo, p_hi, b; /* the residual gate (A13) */
    /* Q_n and Q_w for the complex gains (the z^-m of the encoder delay is the exponent offset m) */
    double qn_num[MAXN], qn_den[MAXN], qw_num[MAXN], qw_den[MAXN];
    int nqn_num, nqn_den, nqw_num, nqw_den;
    /* several lines (A14)-(A17); lines = 1: none of it runs */
    int lines, multi, stale, confirm, n_cands;
    double dt;
    Section sec[BLC_MAX_LINES];
    Finder fd;
    double f_lo_a, f_hi_a, f_min, f_max, peak_tol, peak_sep, reset_gate, band, steady, r_multi;
    Filt t_hp, t_lp; /* the total gate's band-pass (A17) */
    double t_px, t_pe, t_pf, g_total;
    double cand_anchor[BLC_MAX_LINES];
    int cand_hits[BLC_MAX_LINES];
    /* adaptive.EventDetector (A18)-(A19): a nominal-plant observer, its innovation's high-pass and power */
    Nominal ev;
    Filt ev_hp;
    double ev_l1, ev_l2, ev_beta, ev_thr2, ev_e, ev_s2;
    int ev_alarm;
} Adapt;

/* Robust preset, one axis: SmithPredictor, ReferenceModel, observer, h-step constants. */
typedef struct {
    Nominal smith, ref;
    double pole, mismatch;
    size_t hist; /* y_M(k) .. y_M(k-d), d + 1 doubles in the tail */
    double gh, free;
    double uc;
    Obs obs;
    Adapt ad; /* adaptive preset only */
} RobustAxis;

typedef struct {
    uint32_t magic;
    int status; /* 0 ok, 1 diverged (latched) */
    blc_Config cfg;
    int d, m;       /* delay, encoder_delay */
    size_t n_tail;  /* doubles after the header */
    double beta;    /* paper: ControllerConfig.coupling; robust: RobustController.beta */
    blc_Outputs out;
    double tripped[2][2]; /* u and s per axis of the sample that diverged, as computed (the message) */
    PaperAxis pa[2];
    RobustAxis ra[2];
} State;

/* one axis' gains (BLC_AXIS_GAINS: bilateral.parameters.paper.AXIS_GAINS) */
typedef struct {
#define GAIN(g) double g;
    BLC_AXIS_GAINS(GAIN)
#undef GAIN
} Gains;

/* a complex number (blc_robust.c's root radius, blc_adaptive.c's Python-exact complex gains) */
typedef struct { double re, im; } Cx;
static inline Cx cx(double re, double im) { Cx z; z.re = re; z.im = im; return z; }

static inline double *tail_of(State *s) { return (double *)(void *)((char *)s + sizeof(State)); }

/* -------------- blc_checks.c: messages, the RDOB blocks, configuration checks, design fingerprints, the latch */

const char *blc_field_name(size_t offset);
const char *blc_name_at(const blc_Config *c, const void *field);
int blc_check_finite_block(const double *c, int n, const char *name, char *why, size_t why_len);
int blc_check_denominators(const blc_Config *c, const double *qd, const double *kd, char *why, size_t why_len);
int blc_check_enum(int v, int n, const char *name, const char *items, char *why, size_t why_len);
int blc_designed_for(const blc_Config *c, int block, char *why, size_t why_len);
int blc_designs_check(const blc_Config *c, char *why, size_t why_len);
const double *blc_rdob_poly(const blc_Config *c, int narrow, int axis, int poly);
const double *blc_robust_poly(const blc_Config *c, int axis, int poly);
int blc_latch(State *s, double out[2][5], double bound);

/* ------------------------------------------------------ blc_filters.c: filters and observers */

void blc_filt_init(Filt *f, const double *num, int nn, const double *den, int nd);
double blc_filt_step(Filt *f, double u);
double blc_obs_update(Obs *o, double y);
double blc_fifo_shift(double *q, int m, double u);
void blc_obs_apply(Obs *o, double *tail, int m, double u);
int blc_trimmed(const double *c, int n);
void blc_rdob_init(Obs *o, const double *ksn, int nksn, const double *ksd, int nksd,
                   const double *qn, int nqn, const double *qd, int nqd);

/* ---------------------------------------------------------- blc_paper.c: the paper preset */

Gains blc_gains_of(const blc_Config *c, int axis);
int blc_gains_validate(const blc_Config *c, int axis, char *why, size_t why_len);
void blc_paper_set_gains(PaperAxis *ax, const Gains *g, const blc_Config *cfg);
double blc_coupling(const blc_Config *c);
int blc_paper_ranges(const blc_Config *c, char *why, size_t why_len);
int blc_paper_validate(State *s, char *why, size_t why_len);
void blc_paper_init(State *s);
int blc_paper_step(State *s, const blc_Inputs *in);

/* --------------------------------------------------------- blc_robust.c: the robust preset */

int blc_robust_validate(const blc_Config *c, char *why, size_t why_len);
int blc_robust_check(State *s, char *why, size_t why_len);
void blc_robust_init(State *s);
int blc_robust_step(State *st, const blc_Inputs *in);
void blc_nominal_advance(Nominal *m, double v);

/* ----------------------------------------------------- blc_adaptive.c: the adaptive preset */

int blc_adaptive_validate(const blc_Config *c, char *why, size_t why_len);
void blc_adaptive_init(State *s);
double blc_adaptive_update(RobustAxis *ax, const RobustAxis *peer, double y, int m);
void blc_adaptive_apply(RobustAxis *ax, double *tail, double u);


#endif
