/* Python's repr() of a float, so that a C reason names a value exactly as the pythonfmu
 * edition's message does ('0.002', '1e+308', '-0.0', 'inf', 'nan'). */
#ifndef BILATERAL_REPR_H
#define BILATERAL_REPR_H

#include <stddef.h>

#define BL_REPR_LEN 32 /* enough for any double */

/* Writes repr(x) into buf (at most len bytes with the NUL); returns buf. */
char *bl_repr(char *buf, size_t len, double x);

#endif
