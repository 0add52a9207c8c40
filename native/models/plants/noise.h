/* The project's seeded Gaussian measurement noise (docs/noise.md), bit for bit the same
 * numbers as bilateral.plants.noise in Python on every platform:
 *   SplitMix64 seeding -> xoshiro256** -> uniform doubles from the top 53 bits
 *   -> Marsaglia's polar method with the project's own log (bln_log: only +, -, *, /
 *   and frexp, no libm rounding) and sqrt (correctly rounded IEEE 754).
 * Compile without floating-point contraction (gcc -std=c99 does not contract; for
 * clang see bl_strict_fp.h) or an FMA would change the last bits. */
#ifndef BILATERAL_NOISE_H
#define BILATERAL_NOISE_H

#include <stdint.h>

/* One noise stream: plain values only, so a state block holding it is copied by bytes. */
typedef struct {
    uint64_t s[4];       /* xoshiro256** state (never all zero) */
    double std;          /* standard deviation; 0: bln_sample returns 0.0 and draws nothing */
    double spare;        /* second normal of the last polar pair, if has_spare */
    uint32_t has_spare;
    uint32_t reserved;   /* keeps the struct free of padding */
} bln_Noise;

/* Seed a stream: s[0..3] = four successive SplitMix64 outputs from x = seed. No draw. */
void bln_seed(bln_Noise *g, uint64_t seed, double std);

/* SplitMix64: advances *x by the golden gamma and returns the mixed value. */
uint64_t bln_splitmix64(uint64_t *x);

/* The next 64-bit output of xoshiro256**. */
uint64_t bln_next_u64(bln_Noise *g);

/* (next_u64 >> 11) * 2^-53: a double in [0, 1) on the 2^-53 grid. */
double bln_uniform(bln_Noise *g);

/* A standard normal deviate (polar method; the pair's second value is kept in spare). */
double bln_standard_normal(bln_Noise *g);

/* std * bln_standard_normal(g), or exactly 0.0 without a draw when std == 0. */
double bln_sample(bln_Noise *g);

/* Natural logarithm for finite x > 0 from +, -, *, / and frexp only (fdlibm's argument
 * reduction and minimax polynomial, < 1 ulp): the same bits on every platform. */
double bln_log(double x);

#endif
