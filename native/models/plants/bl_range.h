/* A declared range checked as the Python edition checks it (bilateral.parameters: Param.check),
 * for the range tables that bilateral.build.cgen generates from the declarations into
 * <Model>_ranges.h.  Header only (static inline): every algorithm that includes it gets its copy. */
#ifndef BILATERAL_RANGE_H
#define BILATERAL_RANGE_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>

#include "bl_repr.h"

/* flags of a generated row: which bounds there are, which of them are excluded */
#define BLR_MIN 1u
#define BLR_MAX 2u
#define BLR_MIN_OPEN 4u
#define BLR_MAX_OPEN 8u

/* 0 when x is acceptable; else 1 and, in why, "<name> = <x> <reason>" worded as Param.check:
 * "must be finite", or "must be <range>" with the range as Range.__str__ prints it.  is_int:
 * x holds a C int (printed as repr(int) prints it). */
static inline int blr_refused(const char *name, double x, int is_int, unsigned flags, double lo, double hi,
                              const char *range, char *why, size_t why_len)
{
    int ok = isfinite(x);
    if (ok && (flags & BLR_MIN)) ok = (flags & BLR_MIN_OPEN) ? x > lo : x >= lo;
    if (ok && (flags & BLR_MAX)) ok = (flags & BLR_MAX_OPEN) ? x < hi : x <= hi;
    if (ok) return 0;
    if (why && why_len) {
        char v[BL_REPR_LEN];
        if (is_int) snprintf(v, sizeof v, "%d", (int)x);
        else bl_repr(v, sizeof v, x);
        snprintf(why, why_len, "%s = %s must be %s", name, v, isfinite(x) ? range : "finite");
    }
    return 1;
}

/* For a generated list BLR_<GROUP>(BLR_CHECK): refuse (return 1 from the enclosing function) at the
 * first field of `cfg` (a pointer to the algorithm's config struct) outside its declared range. */
#define BLR_CHECK(cfg, field, shown, is_int, flags, lo, hi, range) \
    if (blr_refused(shown, (double)(cfg)->field, is_int, flags, lo, hi, range, why, why_len)) return 1;

#endif
