/* Included first by every plant algorithm: IEEE double arithmetic exactly as written, so the
 * results equal Python's operation for operation. gcc in ISO C mode (-std=c99) does not contract
 * a*b+c into an FMA. clang's default (-ffp-contract=on) honours the pragma below, but zig cc
 * does not (measured with zig 0.17.1 for aarch64: the pragma changed nothing, while
 * -ffp-contract=off made aarch64 equal x86-64 bit for bit): BUILD WITH -ffp-contract=off. */
#ifndef BILATERAL_STRICT_FP_H
#define BILATERAL_STRICT_FP_H
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif
#endif
