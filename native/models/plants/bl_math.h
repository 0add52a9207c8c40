/* The elementary functions of the native models, written in the project's C from + - * / and sqrt
 * (plus exact frexp/ldexp/fabs and bit operations), so that they give the same bits on every
 * platform and equal their Python twins in src/bilateral/plants/fpmath.py (docs/fpmath.md).
 * The algorithms are fdlibm's (Sun, 1993; as refined in musl); every result is within 1 ulp.
 * C99 Annex F special cases. Compile with -ffp-contract=off (bl_strict_fp.h). */
#ifndef BILATERAL_MATH_H
#define BILATERAL_MATH_H

double bl_sin(double x);
double bl_cos(double x);
double bl_tan(double x);
double bl_atan(double x);
double bl_atan2(double y, double x);
double bl_acos(double x);
double bl_exp(double x);
double bl_expm1(double x);
double bl_pow(double x, double y);
double bl_hypot(double x, double y);

/* x = y0 + y1 - n pi/2 with |y0 + y1| <= pi/4 (about): returns n (the quadrant, any integer). */
int bl_rem_pio2(double x, double *y0, double *y1);

#endif
