/* Python's float repr: the shortest %.{p}e that reads back as x, laid out as Python does
 * (fixed notation for decimal exponents -4 <= X < 16, else d.ddde+XX). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bl_repr.h"

char *bl_repr(char *buf, size_t len, double x)
{
    char e[40], digits[20], out[48];
    int p, X = 0, nd = 0, neg, i, k = 0;
    const char *c;
    double back = 0.0;
    if (isnan(x))
        snprintf(out, sizeof out, "nan");
    else if (isinf(x))
        snprintf(out, sizeof out, x > 0 ? "inf" : "-inf");
    else {
        for (p = 1; p <= 17; ++p) {
            snprintf(e, sizeof e, "%.*e", p - 1, x);
            if (sscanf(e, "%lf", &back) == 1 && back == x)
                break;
        }
        neg = e[0] == '-';
        for (c = e + neg; *c && *c != 'e'; ++c)
            if (*c != '.')
                digits[nd++] = *c;
        digits[nd] = '\0';
        if (*c == 'e')
            sscanf(c + 1, "%d", &X);
        if (neg)
            out[k++] = '-';
        if (X >= 16 || X < -4) {
            out[k++] = digits[0];
            if (nd > 1) {
                out[k++] = '.';
                for (i = 1; i < nd; ++i)
                    out[k++] = digits[i];
            }
            snprintf(out + k, sizeof out - (size_t)k, "e%c%02d", X < 0 ? '-' : '+', X < 0 ? -X : X);
        } else if (X >= 0) {
            for (i = 0; i <= X; ++i)
                out[k++] = i < nd ? digits[i] : '0';
            out[k++] = '.';
            if (nd > X + 1)
                for (i = X + 1; i < nd; ++i)
                    out[k++] = digits[i];
            else
                out[k++] = '0';
            out[k] = '\0';
        } else {
            out[k++] = '0';
            out[k++] = '.';
            for (i = 0; i < -X - 1; ++i)
                out[k++] = '0';
            for (i = 0; i < nd; ++i)
                out[k++] = digits[i];
            out[k] = '\0';
        }
    }
    if (len > 0) {
        strncpy(buf, out, len - 1);
        buf[len - 1] = '\0';
    }
    return buf;
}
