/* The project's noise generator; specification in docs/noise.md, Python twin in
 * src/bilateral/plants/noise.py (same operations in the same order). */
#include "bl_strict_fp.h"

#include <math.h>

#include "noise.h"

uint64_t bln_splitmix64(uint64_t *x)
{
    uint64_t z = (*x += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}

void bln_seed(bln_Noise *g, uint64_t seed, double std)
{
    uint64_t x = seed;
    int i;
    for (i = 0; i < 4; ++i)
        g->s[i] = bln_splitmix64(&x); /* SplitMix64 is a bijection of a counter: never all zero */
    g->std = std;
    g->spare = 0.0;
    g->has_spare = 0;
    g->reserved = 0;
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

uint64_t bln_next_u64(bln_Noise *g)
{
    uint64_t *s = g->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double bln_uniform(bln_Noise *g) { return (double)(bln_next_u64(g) >> 11) * 0x1.0p-53; }

/* fdlibm's e_log.c coefficients: log(1+f) = f - f^2/2 + s (f^2/2 + R(s^2)), s = f / (2 + f). */
static const double LN2_HI = 0x1.62e42fee00000p-1, LN2_LO = 0x1.a39ef35793c76p-33;
static const double LG1 = 0x1.5555555555593p-1, LG2 = 0x1.999999997fa04p-2, LG3 = 0x1.2492494229359p-2,
                    LG4 = 0x1.c71c51d8e78afp-3, LG5 = 0x1.7466496cb03dep-3, LG6 = 0x1.39a09d078c69fp-3,
                    LG7 = 0x1.2f112df3e5244p-3;
static const double SQRT_HALF = 0x1.6a09e667f3bcdp-1;

double bln_log(double x)
{
    double m, f, s, z, w, r, hfsq, dk;
    int e;
    if (!(x > 0.0) || x == HUGE_VAL)
        return x == 0.0 ? -HUGE_VAL : (x > 0.0 ? x : NAN);
    m = frexp(x, &e); /* x = m 2^e, m in [1/2, 1): exact */
    if (m < SQRT_HALF) {
        m = m * 2.0; /* exact */
        e = e - 1;
    }
    f = m - 1.0; /* exact (Sterbenz): 1 + f in [sqrt(1/2), sqrt(2)) */
    s = f / (2.0 + f);
    z = s * s;
    w = z * z;
    r = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7))) + w * (LG2 + w * (LG4 + w * LG6));
    hfsq = 0.5 * f * f;
    dk = (double)e;
    return dk * LN2_HI - ((hfsq - (s * (hfsq + r) + dk * LN2_LO)) - f);
}

double bln_standard_normal(bln_Noise *g)
{
    double u, v, s, f;
    if (g->has_spare) {
        g->has_spare = 0;
        return g->spare;
    }
    do {
        u = 2.0 * bln_uniform(g) - 1.0;
        v = 2.0 * bln_uniform(g) - 1.0;
        s = u * u + v * v;
    } while (!(s < 1.0 && s > 0.0));
    f = sqrt(-2.0 * bln_log(s) / s);
    g->spare = v * f;
    g->has_spare = 1;
    return u * f;
}

double bln_sample(bln_Noise *g) { return g->std == 0.0 ? 0.0 : g->std * bln_standard_normal(g); }
