/* benchmarks/fpmath_platforms.py: reads "name xbits ybits" lines (64-bit hex), prints bl_<name> and the
 * C library's <name> of the same arguments as bits, so two platforms' outputs can be compared line by line */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bl_math.h"
static double d(uint64_t u) { double x; memcpy(&x, &u, 8); return x; }
static void out(double x) { uint64_t u; memcpy(&u, &x, 8); printf(" %08x%08x", (unsigned)(u >> 32), (unsigned)u); }
int main(int argc, char **argv)
{
    char line[128], *p;
    FILE *f = fopen(argv[1], "r");
    (void)argc;
    while (fgets(line, sizeof line, f)) {
        char *name = strtok(line, " "), *xs = strtok(NULL, " "), *ys = strtok(NULL, " \n");
        double x, y, a = 0, b = 0;
        if (!name || !xs || !ys) break;
        x = d(strtoull(xs, &p, 16));
        y = d(strtoull(ys, &p, 16));
        if (!strcmp(name, "sin")) { a = bl_sin(x); b = sin(x); }
        else if (!strcmp(name, "cos")) { a = bl_cos(x); b = cos(x); }
        else if (!strcmp(name, "tan")) { a = bl_tan(x); b = tan(x); }
        else if (!strcmp(name, "atan")) { a = bl_atan(x); b = atan(x); }
        else if (!strcmp(name, "acos")) { a = bl_acos(x); b = acos(x); }
        else if (!strcmp(name, "exp")) { a = bl_exp(x); b = exp(x); }
        else if (!strcmp(name, "expm1")) { a = bl_expm1(x); b = expm1(x); }
        else if (!strcmp(name, "atan2")) { a = bl_atan2(x, y); b = atan2(x, y); }
        else if (!strcmp(name, "pow")) { a = bl_pow(x, y); b = pow(x, y); }
        else if (!strcmp(name, "hypot")) { a = bl_hypot(x, y); b = hypot(x, y); }
        printf("%s", name);
        out(a);
        out(b);
        printf("\n");
    }
    return 0;
}
