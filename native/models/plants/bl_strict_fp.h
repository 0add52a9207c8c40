/* Included first by every plant algorithm: IEEE double arithmetic exactly as written, so
 * the results equal Python's operation for operation. gcc in ISO C mode (-std=c99) does
 * not contract a*b+c into an FMA; clang (zig cc) does unless told not to. Build with
 * -ffp-contract=off as well when using another compiler. */
#ifndef BILATERAL_STRICT_FP_H
#define BILATERAL_STRICT_FP_H
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif
#endif
