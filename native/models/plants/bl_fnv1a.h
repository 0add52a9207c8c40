/* 64-bit FNV-1a, one byte at a time: the core's state checksum (native/core/bl_core.c) and the
 * controller's design fingerprints (bilateral.fmi.controller.fingerprints.fingerprint) take it from here. */
#ifndef BL_FNV1A_H
#define BL_FNV1A_H

#include <stdint.h>

#define BL_FNV1A_OFFSET 14695981039346656037u

static inline uint64_t bl_fnv1a(uint64_t h, unsigned char byte) { return (h ^ byte) * 1099511628211u; }

#endif
