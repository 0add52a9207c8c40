/* The models' elementary functions, the same bits on every platform (docs/fpmath.md); the Python
 * twin src/bilateral/plants/fpmath.py performs the same operations in the same order with the same
 * hexadecimal constants. Algorithms: fdlibm 5.3 (k_sin, k_cos, k_tan, e_rem_pio2, s_atan, e_atan2,
 * e_acos, e_exp, s_expm1, e_pow) in the form musl gives them, e_hypot as musl's Dekker-squared sum,
 * and for |x| >= 2^20 pi/2 an exact Payne-Hanek reduction with a 256-bit window of 2/pi. Only
 * correctly rounded + - * / sqrt, exact frexp/ldexp/fabs and integer operations on the IEEE bits. */
#include "bl_strict_fp.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "bl_math.h"

static uint64_t bits(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static double from_bits(uint64_t u)
{
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* fdlibm's SET_LOW_WORD(x, 0): the top 21 mantissa bits, so that products with it are exact */
static double trunc32(double x) { return from_bits(bits(x) & UINT64_C(0xffffffff00000000)); }

static double with_high(double x, uint32_t hi) { return from_bits(((uint64_t)hi << 32) | (bits(x) & 0xffffffffu)); }

/* y 2^k for y in about [1/2, 2], k in [-1075, 1024], rounded once (scalbn without double rounding) */
static double scale2(double y, int k)
{
    if (k > 1023) return (y * 2.0) * 0x1p1023;
    if (k < -1021) return (y * ldexp(1.0, k + 1000)) * 0x1p-1000; /* exact, then the one rounding */
    return y * ldexp(1.0, k);
}

/* ------------------------------------------------------------------ sin, cos, tan (k_sin, k_cos, k_tan) */

static const double S1 = -0x1.5555555555549p-3, S2 = 0x1.111111110f8a6p-7, S3 = -0x1.a01a019c161d5p-13,
                    S4 = 0x1.71de357b1fe7dp-19, S5 = -0x1.ae5e68a2b9cebp-26, S6 = 0x1.5d93a5acfd57cp-33;
static const double C1 = 0x1.555555555554cp-5, C2 = -0x1.6c16c16c15177p-10, C3 = 0x1.a01a019cb1590p-16,
                    C4 = -0x1.27e4f809c52adp-22, C5 = 0x1.1ee9ebdb4b1c4p-29, C6 = -0x1.8fae9be8838d4p-37;
static const double T[13] = {0x1.5555555555563p-2, 0x1.111111110fe7ap-3, 0x1.ba1ba1bb341fep-5, 0x1.664f48406d637p-6,
                             0x1.226e3e96e8493p-7, 0x1.d6d22c9560328p-9, 0x1.7dbc8fee08315p-10, 0x1.344d8f2f26501p-11,
                             0x1.026f71a8d1068p-12, 0x1.47e88a03792a6p-14, 0x1.2b80f32f0a7e9p-14, -0x1.375cbdb605373p-16,
                             0x1.b2a7074bf7ad4p-16};
static const double PIO4 = 0x1.921fb54442d18p-1, PIO4LO = 0x1.1a62633145c07p-55;

/* sin(x + y) on [-pi/4, pi/4], y the tail of x (iy = 0: y is 0) */
static double k_sin(double x, double y, int iy)
{
    double z = x * x, w = z * z, r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6), v = z * x;
    if (iy == 0) return x + v * (S1 + z * r);
    return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

/* cos(x + y) on [-pi/4, pi/4]: 1 - z/2 with its rounding error carried */
static double k_cos(double x, double y)
{
    double z = x * x, w = z * z, r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    double hz = 0.5 * z;
    w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + (z * r - x * y));
}

/* tan(x + y) (odd = 0) or -1/tan(x + y) (odd = 1) on [-pi/4, pi/4]; near pi/4 by tan(pi/4 - x) */
static double k_tan(double x, double y, int odd)
{
    double z, r, v, w, s, a, w0, a0;
    int big = fabs(x) >= 0x1.59428p-1, neg = 0; /* |x| >= 0.6744 */
    if (big) {
        neg = x < 0.0;
        if (neg) {
            x = -x;
            y = -y;
        }
        x = (PIO4 - x) + (PIO4LO - y);
        y = 0.0;
    }
    z = x * x;
    w = z * z;
    r = T[1] + w * (T[3] + w * (T[5] + w * (T[7] + w * (T[9] + w * T[11]))));
    v = z * (T[2] + w * (T[4] + w * (T[6] + w * (T[8] + w * (T[10] + w * T[12])))));
    s = z * x;
    r = y + z * (s * (r + v) + y) + s * T[0];
    w = x + r;
    if (big) {
        s = 1 - 2 * odd;
        v = s - 2.0 * (x + (r - w * w / (w + s)));
        return neg ? -v : v;
    }
    if (!odd) return w;
    w0 = trunc32(w); /* -1/(x + r) accurately: w0 + v = x + r, a0 ~ -1/w */
    v = r - (w0 - x);
    a = -1.0 / w;
    a0 = trunc32(a);
    return a0 + a * (1.0 + a0 * w0 + a0 * v);
}

/* ------------------------------------------------------------------ argument reduction mod pi/2 */

static const double INVPIO2 = 0x1.45f306dc9c883p-1, TOINT = 0x1.8p52;
static const double PIO2_1 = 0x1.921fb54400000p+0, PIO2_1T = 0x1.0b4611a626331p-34, PIO2_2 = 0x1.0b4611a600000p-34,
                    PIO2_2T = 0x1.3198a2e037073p-69, PIO2_3 = 0x1.3198a2e000000p-69, PIO2_3T = 0x1.b839a252049c1p-104;
static const double PIO2_HI = 0x1.921fb54442d18p+0, PIO2_LO = 0x1.1a62633145c07p-54;

/* 2/pi in 64-bit words: word k holds the bits of weight 2^(63 - 64 k) ... 2^(-64 k); word 0 is zero */
static const uint64_t TWO_OVER_PI[22] = {
    0, UINT64_C(0xa2f9836e4e441529), UINT64_C(0xfc2757d1f534ddc0), UINT64_C(0xdb6295993c439041),
    UINT64_C(0xfe5163abdebbc561), UINT64_C(0xb7246e3a424dd2e0), UINT64_C(0x06492eea09d1921c),
    UINT64_C(0xfe1deb1cb129a73e), UINT64_C(0xe88235f52ebb4484), UINT64_C(0xe99c7026b45f7e41),
    UINT64_C(0x3991d639835339f4), UINT64_C(0x9c845f8bbdf9283b), UINT64_C(0x1ff897ffde05980f),
    UINT64_C(0xef2f118b5a0a6d1f), UINT64_C(0x6d367ecf27cb09b7), UINT64_C(0x4f463f669e5fea2d),
    UINT64_C(0x7527bac7ebe5f17b), UINT64_C(0x3d0739f78a5292ea), UINT64_C(0x6bfb5fb11f8d5d08),
    UINT64_C(0x56033046fc7b6bab), UINT64_C(0xf0cfbc209af4361d), UINT64_C(0xa9e391615ee61b08)};

/* 64 bits of the integer in 32-bit limbs p[0..n-1] (least significant first), from bit lo up */
static uint64_t limbs64(const uint32_t *p, int n, int lo)
{
    int i = lo / 32, sh = lo % 32;
    uint64_t a = p[i] | (i + 1 < n ? (uint64_t)p[i + 1] << 32 : 0), b = i + 2 < n ? p[i + 2] : 0;
    return sh ? (a >> sh) | (b << (64 - sh)) : a;
}

/* exact product a b = p + e (Dekker: the 27-bit halves' products are exact) */
static void two_prod(double a, double b, double *p, double *e)
{
    double c = 0x1.0000002p27 * a, ah = c - (c - a), al = a - ah;
    double d = 0x1.0000002p27 * b, bh = d - (d - b), bl = b - bh;
    *p = a * b;
    *e = (((ah * bh - *p) + ah * bl) + al * bh) + al * bl;
}

/* Payne-Hanek for finite |x| >= 2^20 pi/2: x = m 2^e (m a 53-bit integer), x 2/pi mod 4 from the exact product
 * of m with the 256 bits of 2/pi of weights 2^(1-e) ... 2^(-254-e) (the earlier ones give multiples of 4); the
 * fraction's top 192 bits, normalised, give r = fraction pi/2 to about 2^-100 relative even for the hardest x */
static int rem_pio2_large(double ax, double *y0, double *y1)
{
    uint64_t u = bits(ax), m = (u & ((UINT64_C(1) << 52) - 1)) | (UINT64_C(1) << 52), w[4], f0, f1, f2, h, l;
    int e = (int)(u >> 52) - 1075, g = e + 62, k = g / 64, sh = g % 64, i, j, q, neg = 0, lz = 0;
    uint32_t wl[8], ml[2] = {(uint32_t)m, (uint32_t)(m >> 32)}, p[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    double fh, fl, ph, pe, s;
    for (i = 0; i < 4; i++)
        w[i] = sh ? (TWO_OVER_PI[k + i] << sh) | (TWO_OVER_PI[k + i + 1] >> (64 - sh)) : TWO_OVER_PI[k + i];
    for (i = 0; i < 4; i++) {
        wl[2 * i] = (uint32_t)w[3 - i];
        wl[2 * i + 1] = (uint32_t)(w[3 - i] >> 32);
    }
    for (j = 0; j < 2; j++) { /* schoolbook: P = m W, 309 bits */
        uint64_t carry = 0;
        for (i = 0; i < 8; i++) {
            uint64_t t = (uint64_t)wl[i] * ml[j] + p[i + j] + carry;
            p[i + j] = (uint32_t)t;
            carry = t >> 32;
        }
        p[8 + j] = (uint32_t)carry;
    }
    q = (int)(limbs64(p, 10, 254) & 3); /* x 2/pi = P 2^-254 */
    f2 = limbs64(p, 10, 190);          /* the fraction's top 192 bits */
    f1 = limbs64(p, 10, 126);
    f0 = limbs64(p, 10, 62);
    if (f2 >> 63) { /* fraction >= 1/2: one more quadrant, r = -(1 - fraction) pi/2 */
        q += 1;
        neg = 1;
        f0 = ~f0 + 1;
        f1 = ~f1 + (f0 == 0);
        f2 = ~f2 + (f0 == 0 && f1 == 0);
    }
    if (f2 == 0 && f1 == 0 && f0 == 0) {
        *y0 = *y1 = 0.0;
        return q;
    }
    while (!(f2 >> 63)) {
        f2 = (f2 << 1) | (f1 >> 63);
        f1 = (f1 << 1) | (f0 >> 63);
        f0 <<= 1;
        lz++;
    }
    h = f2 >> 11; /* fraction = h 2^(-53-lz) + l 2^(-106-lz) + (the rest, below 2^-106 relative) */
    l = ((f2 & 0x7ff) << 42) | (f1 >> 22);
    fh = ldexp((double)h, -53 - lz);
    fl = ldexp((double)l, -106 - lz);
    two_prod(fh, PIO2_HI, &ph, &pe);
    s = pe + (fh * PIO2_LO + fl * PIO2_HI);
    *y0 = ph + s;
    *y1 = s - (*y0 - ph);
    if (neg) {
        *y0 = -*y0;
        *y1 = -*y1;
    }
    return q;
}

int bl_rem_pio2(double x, double *y0, double *y1)
{
    double ax = fabs(x), fn, r, w, t;
    int n, ex, ey;
    if (ax < 0x1.921fcp+20) { /* medium: Cody-Waite with pi/2 in three 33-bit parts, as many as cancellation needs */
        fn = (x * INVPIO2 + TOINT) - TOINT;
        n = (int)fn;
        r = x - fn * PIO2_1;
        w = fn * PIO2_1T;
        *y0 = r - w;
        frexp(x, &ex);
        frexp(*y0, &ey);
        if (ex - ey > 16) {
            t = r;
            w = fn * PIO2_2;
            r = t - w;
            w = fn * PIO2_2T - ((t - r) - w);
            *y0 = r - w;
            frexp(*y0, &ey);
            if (ex - ey > 49) {
                t = r;
                w = fn * PIO2_3;
                r = t - w;
                w = fn * PIO2_3T - ((t - r) - w);
                *y0 = r - w;
            }
        }
        *y1 = (r - *y0) - w;
        return n;
    }
    n = rem_pio2_large(ax, y0, y1);
    if (x < 0.0) {
        *y0 = -*y0;
        *y1 = -*y1;
        return -n;
    }
    return n;
}

double bl_sin(double x)
{
    double y0, y1, ax = fabs(x);
    if (ax < 0x1.921fcp-1) return ax < 0x1p-26 ? x : k_sin(x, 0.0, 0);
    if (!(ax <= 0x1.fffffffffffffp1023)) return x - x; /* inf, NaN */
    switch (bl_rem_pio2(x, &y0, &y1) & 3) {
    case 0: return k_sin(y0, y1, 1);
    case 1: return k_cos(y0, y1);
    case 2: return -k_sin(y0, y1, 1);
    default: return -k_cos(y0, y1);
    }
}

double bl_cos(double x)
{
    double y0, y1, ax = fabs(x);
    if (ax < 0x1.921fcp-1) return ax < 0x1p-27 ? 1.0 : k_cos(x, 0.0);
    if (!(ax <= 0x1.fffffffffffffp1023)) return x - x;
    switch (bl_rem_pio2(x, &y0, &y1) & 3) {
    case 0: return k_cos(y0, y1);
    case 1: return -k_sin(y0, y1, 1);
    case 2: return -k_cos(y0, y1);
    default: return k_sin(y0, y1, 1);
    }
}

double bl_tan(double x)
{
    double y0, y1, ax = fabs(x);
    int n;
    if (ax < 0x1.921fcp-1) return ax < 0x1p-27 ? x : k_tan(x, 0.0, 0);
    if (!(ax <= 0x1.fffffffffffffp1023)) return x - x;
    n = bl_rem_pio2(x, &y0, &y1);
    return k_tan(y0, y1, n & 1);
}

/* ------------------------------------------------------------------ atan, atan2, acos */

static const double ATANHI[4] = {0x1.dac670561bb4fp-2, 0x1.921fb54442d18p-1, 0x1.f730bd281f69bp-1, 0x1.921fb54442d18p+0};
static const double ATANLO[4] = {0x1.a2b7f222f65e2p-56, 0x1.1a62633145c07p-55, 0x1.007887af0cbbdp-56, 0x1.1a62633145c07p-54};
static const double AT[11] = {0x1.555555555550dp-2,  -0x1.999999998ebc4p-3, 0x1.24924920083ffp-3, -0x1.c71c6fe231671p-4,
                              0x1.745cdc54c206ep-4,  -0x1.3b0f2af749a6dp-4, 0x1.10d66a0d03d51p-4, -0x1.dde2d52defd9ap-5,
                              0x1.97b4b24760debp-5,  -0x1.2b4442c6a6c2fp-5, 0x1.0ad3ae322da11p-6};

/* atan(x) = atan(c) + atan((x - c)/(1 + x c)) for c in {1/2, 1, 3/2, inf}, then an odd minimax polynomial */
double bl_atan(double x)
{
    double ax = fabs(x), z, w, s1, s2;
    int id;
    if (!(ax < 0x1p66)) {
        if (ax != ax) return x + x;
        return x < 0.0 ? -ATANHI[3] - ATANLO[3] : ATANHI[3] + ATANLO[3];
    }
    if (ax < 0x1.cp-2) { /* |x| < 0.4375 */
        if (ax < 0x1p-27) return x;
        id = -1;
    } else if (ax < 0x1.3p+0) { /* |x| < 1.1875 */
        if (ax < 0x1.6p-1) { /* |x| < 11/16 */
            id = 0;
            ax = (2.0 * ax - 1.0) / (2.0 + ax);
        } else {
            id = 1;
            ax = (ax - 1.0) / (ax + 1.0);
        }
    } else if (ax < 0x1.38p+1) { /* |x| < 39/16 */
        id = 2;
        ax = (ax - 1.5) / (1.0 + 1.5 * ax);
    } else {
        id = 3;
        ax = -1.0 / ax;
    }
    if (id < 0) ax = x;
    z = ax * ax;
    w = z * z;
    s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    if (id < 0) return ax - ax * (s1 + s2);
    z = ATANHI[id] - ((ax * (s1 + s2) - ATANLO[id]) - ax);
    return x < 0.0 ? -z : z;
}

static const double PI = 0x1.921fb54442d18p+1, PI_LO = 0x1.1a62633145c07p-53;

/* e_atan2: the quadrant from the signs, atan(|y/x|) inside it */
double bl_atan2(double y, double x)
{
    uint64_t ux = bits(x), uy = bits(y);
    int ex = (int)(ux >> 52 & 0x7ff), ey = (int)(uy >> 52 & 0x7ff), m = (int)(uy >> 63) | (int)(ux >> 62 & 2);
    double z;
    if (x != x || y != y) return x + y;
    if (x == 1.0) return bl_atan(y);
    if (y == 0.0) return m < 2 ? y : (m == 2 ? PI : -PI);
    if (x == 0.0) return m & 1 ? -PIO2_HI : PIO2_HI;
    if (ex == 0x7ff) {
        if (ey == 0x7ff) {
            static const double Q[4] = {0x1.921fb54442d18p-1, -0x1.921fb54442d18p-1, 0x1.2d97c7f3321d2p+1,
                                        -0x1.2d97c7f3321d2p+1}; /* +-pi/4, +-3pi/4 */
            return Q[m];
        }
        return m == 0 ? 0.0 : m == 1 ? -0.0 : m == 2 ? PI : -PI;
    }
    if (ex + 64 < ey || ey == 0x7ff) return m & 1 ? -PIO2_HI : PIO2_HI; /* |y/x| > 2^64 */
    if ((m & 2) && ey + 64 < ex) z = 0.0;                                  /* |y/x| < 2^-64, x < 0 */
    else z = bl_atan(fabs(y / x));
    switch (m) {
    case 0: return z;
    case 1: return -z;
    case 2: return PI - (z - PI_LO);
    default: return (z - PI_LO) - PI;
    }
}

static const double PS0 = 0x1.5555555555555p-3, PS1 = -0x1.4d61203eb6f7dp-2, PS2 = 0x1.9c1550e884455p-3,
                    PS3 = -0x1.48228b5688f3bp-5, PS4 = 0x1.9efe07501b288p-11, PS5 = 0x1.23de10dfdf709p-15,
                    QS1 = -0x1.33a271c8a2d4bp+1, QS2 = 0x1.02ae59c598ac8p+1, QS3 = -0x1.6066c1b8d0159p-1,
                    QS4 = 0x1.3b8c5b12e9282p-4;

/* asin(sqrt(z))/sqrt(z) - 1 = z R(z): a rational minimax approximation */
static double acos_r(double z)
{
    double p = z * (PS0 + z * (PS1 + z * (PS2 + z * (PS3 + z * (PS4 + z * PS5)))));
    double q = 1.0 + z * (QS1 + z * (QS2 + z * (QS3 + z * QS4)));
    return p / q;
}

/* e_acos: pi/2 - asin(x) near 0, 2 asin(sqrt((1 - |x|)/2)) towards +-1 */
double bl_acos(double x)
{
    double ax = fabs(x), z, s, w, df, c;
    if (!(ax < 1.0)) {
        if (ax == 1.0) return x > 0.0 ? 0.0 : 2.0 * PIO2_HI;
        return (x - x) / (x - x);
    }
    if (ax < 0.5) return PIO2_HI - (x - (PIO2_LO - x * acos_r(x * x)));
    if (x < 0.0) {
        z = (1.0 + x) * 0.5;
        s = sqrt(z);
        w = acos_r(z) * s - PIO2_LO;
        return 2.0 * (PIO2_HI - (s + w));
    }
    z = (1.0 - x) * 0.5;
    s = sqrt(z);
    df = trunc32(s);
    c = (z - df * df) / (s + df);
    w = acos_r(z) * s + c;
    return 2.0 * (df + w);
}

/* ------------------------------------------------------------------ exp, expm1 */

static const double LN2HI = 0x1.62e42fee00000p-1, LN2LO = 0x1.a39ef35793c76p-33, INVLN2 = 0x1.71547652b82fep+0;
static const double P1 = 0x1.555555555553ep-3, P2 = -0x1.6c16c16bebd93p-9, P3 = 0x1.1566aaf25de2cp-14,
                    P4 = -0x1.bbd41c5d26bf1p-20, P5 = 0x1.6376972bea4d0p-25;

/* e_exp: x = k ln2 + r, |r| <= ln2/2; exp(r) = 1 + r + r c/(2 - c) with c = r - r^2 P(r^2) (Remez) */
double bl_exp(double x)
{
    double ax = fabs(x), hi = x, lo = 0.0, xx, c, y;
    int k = 0;
    if (ax >= 0x1.6232bp+9) { /* |x| >= 708.39 */
        if (x != x) return x;
        if (x > 0x1.62e42fefa39efp+9) return x * 0x1p1023; /* overflow: +inf */
        if (x < -0x1.74910d52d3051p+9) return 0.0;          /* underflow */
    }
    if (ax >= 0x1.62e43p-2) { /* |x| > ln2/2 */
        if (ax >= 0x1.0a2b2p+0) k = (int)(INVLN2 * x + (x < 0.0 ? -0.5 : 0.5));
        else k = x < 0.0 ? -1 : 1;
        hi = x - k * LN2HI;
        lo = k * LN2LO;
        x = hi - lo;
    } else if (!(ax >= 0x1.00001p-28)) {
        return 1.0 + x;
    }
    xx = x * x;
    c = x - xx * (P1 + xx * (P2 + xx * (P3 + xx * (P4 + xx * P5))));
    y = 1.0 + (x * c / (2.0 - c) - lo + hi);
    return k == 0 ? y : scale2(y, k);
}

static const double Q1 = -0x1.11111111110f4p-5, Q2 = 0x1.a01a019fe5585p-10, Q3 = -0x1.4ce199eaadbb7p-14,
                    Q4 = 0x1.0cfca86e65239p-18, Q5 = -0x1.afdb76e09c32dp-23;

/* s_expm1: x = k ln2 + r (r = hi - lo, c its rounding error), expm1(r) by a rational approximation
 * of r/2 coth(r/2), then 2^k (expm1(r) + 1) - 1 arranged to lose nothing */
double bl_expm1(double x)
{
    double ax = fabs(x), hi, lo, c = 0.0, t, hfx, hxs, r1, e, y, twopk;
    int k = 0, neg = x < 0.0;
    if (ax >= 0x1.3687ap+5) { /* |x| >= 56 ln2 */
        if (x != x) return x;
        if (neg) return -1.0;
        if (x > 0x1.62e42fefa39efp+9) return x * 0x1p1023;
    }
    if (ax >= 0x1.62e43p-2) { /* |x| > ln2/2 */
        if (ax < 0x1.0a2b2p+0) {
            hi = neg ? x + LN2HI : x - LN2HI;
            lo = neg ? -LN2LO : LN2LO;
            k = neg ? -1 : 1;
        } else {
            k = (int)(INVLN2 * x + (neg ? -0.5 : 0.5));
            t = k;
            hi = x - t * LN2HI;
            lo = t * LN2LO;
        }
        x = hi - lo;
        c = (hi - x) - lo;
    } else if (ax < 0x1p-54) {
        return x;
    }
    hfx = 0.5 * x;
    hxs = x * hfx;
    r1 = 1.0 + hxs * (Q1 + hxs * (Q2 + hxs * (Q3 + hxs * (Q4 + hxs * Q5))));
    t = 3.0 - r1 * hfx;
    e = hxs * ((r1 - t) / (6.0 - x * t));
    if (k == 0) return x - (x * e - hxs);
    e = x * (e - c) - c;
    e -= hxs;
    if (k == -1) return 0.5 * (x - e) - 0.5;
    if (k == 1) return x < -0.25 ? -2.0 * (e - (x + 0.5)) : 1.0 + 2.0 * (x - e);
    if (k < 0 || k > 56) {
        y = x - e + 1.0;
        y = k == 1024 ? y * 2.0 * 0x1p1023 : y * ldexp(1.0, k);
        return y - 1.0;
    }
    twopk = ldexp(1.0, k);
    if (k < 20) return (x - e + (1.0 - ldexp(1.0, -k))) * twopk;
    return (x - (e + ldexp(1.0, -k)) + 1.0) * twopk;
}

/* ------------------------------------------------------------------ pow (e_pow) */

static const double BP[2] = {1.0, 1.5}, DP_H[2] = {0.0, 0x1.2b80340000000p-1}, DP_L[2] = {0.0, 0x1.cfdeb43cfd006p-27};
static const double L1 = 0x1.3333333333303p-1, L2 = 0x1.b6db6db6fabffp-2, L3 = 0x1.55555518f264dp-2,
                    L4 = 0x1.17460a91d4101p-2, L5 = 0x1.d864a93c9db65p-3, L6 = 0x1.a7e284a454eefp-3;
static const double LG2 = 0x1.62e42fefa39efp-1, LG2_H = 0x1.62e4300000000p-1, LG2_L = -0x1.05c610ca86c39p-29,
                    OVT = 0x1.71547652b82fep-54, CP = 0x1.ec709dc3a03fdp-1, CP_H = 0x1.ec709e0000000p-1,
                    CP_L = -0x1.e2fe0145b01f5p-28, IVLN2 = 0x1.71547652b82fep+0, IVLN2_H = 0x1.7154760000000p+0,
                    IVLN2_L = 0x1.4ae0bf85ddf44p-26;
static const double HUGE_ = 1.0e300, TINY = 1.0e-300;

/* pow(x, y) = 2^(y log2 x): log2 |x| in extra precision (t1 + t2, t1 with 21 mantissa bits so y1 t1 is
 * exact), times y split the same way, then 2^(integer + fraction) */
double bl_pow(double x, double y)
{
    uint64_t ux = bits(x), uy = bits(y);
    int32_t hx = (int32_t)(uint32_t)(ux >> 32), hy = (int32_t)(uint32_t)(uy >> 32), j, i, k, n;
    uint32_t lx = (uint32_t)ux, ly = (uint32_t)uy;
    int32_t ix = hx & 0x7fffffff, iy = hy & 0x7fffffff, yisint = 0;
    double ax, s, t, t1, t2, u, v, w, z, r, p_h, p_l, z_h, z_l, y1;
    if ((iy | ly) == 0) return 1.0; /* x^0 = 1, even for NaN */
    if (hx == 0x3ff00000 && lx == 0) return 1.0; /* 1^y = 1, even for NaN */
    if (ix > 0x7ff00000 || (ix == 0x7ff00000 && lx != 0) || iy > 0x7ff00000 || (iy == 0x7ff00000 && ly != 0))
        return x + y;
    if (hx < 0) { /* yisint: 0 y is not an integer, 1 odd, 2 even */
        if (iy >= 0x43400000) yisint = 2; /* |y| >= 2^53 */
        else if (iy >= 0x3ff00000) {
            k = (iy >> 20) - 0x3ff;
            if (k > 20) {
                uint32_t jj = ly >> (52 - k);
                if ((jj << (52 - k)) == ly) yisint = 2 - (int32_t)(jj & 1);
            } else if (ly == 0) {
                j = iy >> (20 - k);
                if ((j << (20 - k)) == iy) yisint = 2 - (j & 1);
            }
        }
    }
    if (ly == 0) {
        if (iy == 0x7ff00000) { /* y = +-inf */
            if (((ix - 0x3ff00000) | (int32_t)lx) == 0) return 1.0; /* (-1)^+-inf */
            if (ix >= 0x3ff00000) return hy >= 0 ? y : 0.0;
            return hy >= 0 ? 0.0 : -y;
        }
        if (iy == 0x3ff00000) return hy >= 0 ? x : 1.0 / x; /* y = +-1 */
        if (hy == 0x40000000) return x * x;                  /* y = 2 */
        if (hy == 0x3fe00000 && hx >= 0) return sqrt(x);     /* y = 1/2 */
    }
    ax = fabs(x);
    if (lx == 0 && (ix == 0x7ff00000 || ix == 0 || ix == 0x3ff00000)) { /* x = +-0, +-inf, +-1 */
        z = ax;
        if (hy < 0) z = 1.0 / z;
        if (hx < 0) {
            if (((ix - 0x3ff00000) | yisint) == 0) z = (z - z) / (z - z); /* (-1)^non-integer */
            else if (yisint == 1) z = -z;
        }
        return z;
    }
    s = 1.0;
    if (hx < 0) {
        if (yisint == 0) return (x - x) / (x - x);
        if (yisint == 1) s = -1.0;
    }
    if (iy > 0x41e00000) { /* |y| > 2^31 */
        if (iy > 0x43f00000) { /* |y| > 2^64: over- or underflows */
            if (ix <= 0x3fefffff) return hy < 0 ? HUGE_ * HUGE_ : TINY * TINY;
            return hy > 0 ? HUGE_ * HUGE_ : TINY * TINY;
        }
        if (ix < 0x3fefffff) return hy < 0 ? s * HUGE_ * HUGE_ : s * TINY * TINY;
        if (ix > 0x3ff00000) return hy > 0 ? s * HUGE_ * HUGE_ : s * TINY * TINY;
        /* |1 - x| <= 2^-20: log(x) by x - x^2/2 + x^3/3 - x^4/4 */
        t = ax - 1.0;
        w = (t * t) * (0.5 - t * (0x1.5555555555555p-2 - t * 0.25));
        u = IVLN2_H * t;
        v = t * IVLN2_L - w * IVLN2;
        t1 = trunc32(u + v);
        t2 = v - (t1 - u);
    } else {
        double ss, s2, s_h, s_l, t_h, t_l;
        n = 0;
        if (ix < 0x00100000) { /* subnormal x */
            ax *= 0x1p53;
            n -= 53;
            ix = (int32_t)(uint32_t)(bits(ax) >> 32);
        }
        n += (ix >> 20) - 0x3ff;
        j = ix & 0x000fffff;
        ix = j | 0x3ff00000; /* |x| = 2^n m, m in [1, 2) */
        if (j <= 0x3988E) k = 0; /* m < sqrt(3/2) */
        else if (j < 0xBB67A) k = 1; /* m < sqrt(3) */
        else {
            k = 0;
            n += 1;
            ix -= 0x00100000;
        }
        ax = with_high(ax, (uint32_t)ix);
        /* ss = s_h + s_l = (m - bp)/(m + bp) */
        u = ax - BP[k];
        v = 1.0 / (ax + BP[k]);
        ss = u * v;
        s_h = trunc32(ss);
        t_h = from_bits((uint64_t)(uint32_t)(((ix >> 1) | 0x20000000) + 0x00080000 + (k << 18)) << 32);
        t_l = ax - (t_h - BP[k]);
        s_l = v * ((u - s_h * t_h) - s_h * t_l);
        /* log(m) */
        s2 = ss * ss;
        r = s2 * s2 * (L1 + s2 * (L2 + s2 * (L3 + s2 * (L4 + s2 * (L5 + s2 * L6)))));
        r += s_l * (s_h + ss);
        s2 = s_h * s_h;
        t_h = trunc32(3.0 + s2 + r);
        t_l = r - ((t_h - 3.0) - s2);
        u = s_h * t_h;
        v = s_l * t_h + t_l * ss;
        /* 2/(3 log2) (ss + ...) */
        p_h = trunc32(u + v);
        p_l = v - (p_h - u);
        z_h = CP_H * p_h;
        z_l = CP_L * p_h + p_l * CP + DP_L[k];
        /* log2(|x|) = n + dp_h + z_h + z_l */
        t = (double)n;
        t1 = trunc32(((z_h + z_l) + DP_H[k]) + t);
        t2 = z_l - (((t1 - t) - DP_H[k]) - z_h);
    }
    /* (y1 + y2) (t1 + t2) */
    y1 = trunc32(y);
    p_l = (y - y1) * t1 + y * t2;
    p_h = y1 * t1;
    z = p_l + p_h;
    j = (int32_t)(uint32_t)(bits(z) >> 32);
    i = (int32_t)(uint32_t)bits(z);
    if (j >= 0x40900000) { /* z >= 1024 */
        if (((j - 0x40900000) | i) != 0) return s * HUGE_ * HUGE_;
        if (p_l + OVT > z - p_h) return s * HUGE_ * HUGE_;
    } else if ((j & 0x7fffffff) >= 0x4090cc00) { /* z <= -1075 */
        if (((j - (int32_t)0xc090cc00) | i) != 0) return s * TINY * TINY;
        if (p_l <= z - p_h) return s * TINY * TINY;
    }
    /* 2^(p_h + p_l) = 2^n 2^r, n the nearest integer */
    i = j & 0x7fffffff;
    k = (i >> 20) - 0x3ff;
    n = 0;
    if (i > 0x3fe00000) { /* |z| > 1/2 */
        n = j + (0x00100000 >> (k + 1));
        k = ((n & 0x7fffffff) >> 20) - 0x3ff;
        t = from_bits((uint64_t)(uint32_t)(n & ~(0x000fffff >> k)) << 32);
        n = ((n & 0x000fffff) | 0x00100000) >> (20 - k);
        if (j < 0) n = -n;
        p_h -= t;
    }
    t = trunc32(p_l + p_h);
    u = t * LG2_H;
    v = (p_l - (t - p_h)) * LG2 + t * LG2_L;
    z = u + v;
    w = v - (z - u);
    t = z * z;
    t1 = z - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
    r = (z * t1) / (t1 - 2.0) - (w + z * w);
    z = 1.0 - (r - z);
    j = (int32_t)(uint32_t)(bits(z) >> 32) + n * 0x100000;
    if ((j >> 20) <= 0) z = scale2(z, n); /* subnormal result */
    else z = with_high(z, (uint32_t)j);
    return s * z;
}

/* ------------------------------------------------------------------ hypot */

/* x^2 = hi + lo exactly (Dekker) */
static void sq(double *hi, double *lo, double x)
{
    double xc = x * 0x1.0000002p27, xh = x - xc + xc, xl = x - xh;
    *hi = x * x;
    *lo = xh * xh - *hi + 2 * xh * xl + xl * xl;
}

/* sqrt of the exactly squared sum, scaled away from over- and underflow */
double bl_hypot(double x, double y)
{
    uint64_t ux = bits(x) & (UINT64_C(-1) >> 1), uy = bits(y) & (UINT64_C(-1) >> 1), ut;
    int ex, ey;
    double hx, lx, hy, ly, z = 1.0;
    if (ux < uy) {
        ut = ux;
        ux = uy;
        uy = ut;
    }
    ex = (int)(ux >> 52);
    ey = (int)(uy >> 52);
    x = from_bits(ux);
    y = from_bits(uy);
    if (ey == 0x7ff) return y; /* both inf or NaN: inf wins (hypot(inf, NaN) = inf) */
    if (ex == 0x7ff || uy == 0) return x;
    if (ex - ey > 64) return x + y;
    if (ex > 0x3ff + 510) {
        z = 0x1p700;
        x *= 0x1p-700;
        y *= 0x1p-700;
    } else if (ey < 0x3ff - 450) {
        z = 0x1p-700;
        x *= 0x1p700;
        y *= 0x1p700;
    }
    sq(&hx, &lx, x);
    sq(&hy, &ly, y);
    return z * sqrt(ly + lx + hy + hx);
}
