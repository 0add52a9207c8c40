"""The run-time models' elementary functions, the same bits on every platform (docs/fpmath.md).

CPython's :mod:`math` calls the platform's C library, whose last bit differs between glibc,
the Windows UCRT and macOS; these functions use only correctly rounded ``+ - * /`` and
``math.sqrt``, the exact ``math.frexp``/``math.ldexp``/``math.fabs`` and integer operations on
the IEEE bits, so they give the same double wherever they run.  They are the twins of
native/models/plants/bl_math.c (``bl_sin`` ...): the same operations in the same order with the
same hexadecimal constants, so the pythonfmu and the native FMUs compute the same numbers.

Algorithms: fdlibm 5.3 (k_sin, k_cos, k_tan, e_rem_pio2, s_atan, e_atan2, e_acos, e_exp,
s_expm1, e_pow) in the form musl gives them; hypot from Dekker-squared parts; for
``|x| >= 2^20 pi/2`` an exact Payne-Hanek reduction with 256 bits of 2/pi.  Each result is
within 1 ulp (``python -m bilateral.plants.fpmath`` measures it against this machine's libm).
C99 Annex F special values; nothing raises (``sin(inf)`` is NaN, ``exp(1000)`` is inf).
"""

from __future__ import annotations

import math
import struct

__all__ = ["sin", "cos", "tan", "atan", "atan2", "acos", "exp", "expm1", "pow", "pow_pair", "hypot", "rem_pio2", "cexpi",
           "cpow_int"]

_D = struct.Struct("<d")
_Q = struct.Struct("<Q")
_d2q = _D.pack
_q2d = _Q.pack
_unq = _Q.unpack
_und = _D.unpack
_fabs = math.fabs
_sqrt = math.sqrt
_frexp = math.frexp
_ldexp = math.ldexp
_h = float.fromhex
INF = math.inf
NAN = math.nan


def _bits(x: float) -> int:
    return _unq(_d2q(x))[0]


def _from_bits(u: int) -> float:
    return _und(_q2d(u))[0]


def _trunc32(x: float) -> float:
    """fdlibm's SET_LOW_WORD(x, 0): the top 21 mantissa bits."""
    return _und(_q2d(_unq(_d2q(x))[0] & 0xFFFFFFFF00000000))[0]


def _with_high(x: float, hi: int) -> float:
    return _from_bits(((hi & 0xFFFFFFFF) << 32) | (_bits(x) & 0xFFFFFFFF))


def _high(x: float) -> int:
    """The signed high 32-bit word."""
    h = _unq(_d2q(x))[0] >> 32
    return h - 0x100000000 if h & 0x80000000 else h


def _scale2(y: float, k: int) -> float:
    """``y 2^k`` rounded once (y about [1/2, 2], k in [-1075, 1024])."""
    if k > 1023:
        return (y * 2.0) * _P1023
    if k < -1021:
        return (y * _ldexp(1.0, k + 1000)) * _M1000
    return y * _ldexp(1.0, k)


_P1023 = _h("0x1p1023")
_M1000 = _h("0x1p-1000")
_MAXD = _h("0x1.fffffffffffffp1023")

# ------------------------------------------------------------------ sin, cos, tan
_S1, _S2, _S3, _S4, _S5, _S6 = map(_h, ("-0x1.5555555555549p-3", "0x1.111111110f8a6p-7", "-0x1.a01a019c161d5p-13",
                                        "0x1.71de357b1fe7dp-19", "-0x1.ae5e68a2b9cebp-26", "0x1.5d93a5acfd57cp-33"))
_C1, _C2, _C3, _C4, _C5, _C6 = map(_h, ("0x1.555555555554cp-5", "-0x1.6c16c16c15177p-10", "0x1.a01a019cb1590p-16",
                                        "-0x1.27e4f809c52adp-22", "0x1.1ee9ebdb4b1c4p-29", "-0x1.8fae9be8838d4p-37"))
_T = tuple(map(_h, ("0x1.5555555555563p-2", "0x1.111111110fe7ap-3", "0x1.ba1ba1bb341fep-5", "0x1.664f48406d637p-6",
                    "0x1.226e3e96e8493p-7", "0x1.d6d22c9560328p-9", "0x1.7dbc8fee08315p-10", "0x1.344d8f2f26501p-11",
                    "0x1.026f71a8d1068p-12", "0x1.47e88a03792a6p-14", "0x1.2b80f32f0a7e9p-14",
                    "-0x1.375cbdb605373p-16", "0x1.b2a7074bf7ad4p-16")))
_PIO4 = _h("0x1.921fb54442d18p-1")
_PIO4LO = _h("0x1.1a62633145c07p-55")
_TAN_BIG = _h("0x1.59428p-1")
_NO_REDUCE = _h("0x1.921fcp-1")
_MEDIUM = _h("0x1.921fcp+20")
_TINY26 = _h("0x1p-26")
_TINY27 = _h("0x1p-27")


def _k_sin(x: float, y: float, iy: int) -> float:
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if iy == 0:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


def _k_cos(x: float, y: float) -> float:
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def _k_tan(x: float, y: float, odd: int) -> float:
    T = _T
    big = _fabs(x) >= _TAN_BIG
    neg = False
    if big:
        neg = x < 0.0
        if neg:
            x = -x
            y = -y
        x = (_PIO4 - x) + (_PIO4LO - y)
        y = 0.0
    z = x * x
    w = z * z
    r = T[1] + w * (T[3] + w * (T[5] + w * (T[7] + w * (T[9] + w * T[11]))))
    v = z * (T[2] + w * (T[4] + w * (T[6] + w * (T[8] + w * (T[10] + w * T[12])))))
    s = z * x
    r = y + z * (s * (r + v) + y) + s * T[0]
    w = x + r
    if big:
        s = float(1 - 2 * odd)
        v = s - 2.0 * (x + (r - w * w / (w + s)))
        return -v if neg else v
    if not odd:
        return w
    w0 = _trunc32(w)
    v = r - (w0 - x)
    a = -1.0 / w
    a0 = _trunc32(a)
    return a0 + a * (1.0 + a0 * w0 + a0 * v)


# ------------------------------------------------------------------ reduction mod pi/2
_INVPIO2 = _h("0x1.45f306dc9c883p-1")
_TOINT = _h("0x1.8p52")
_PIO2_1, _PIO2_1T, _PIO2_2, _PIO2_2T, _PIO2_3, _PIO2_3T = map(_h, (
    "0x1.921fb54400000p+0", "0x1.0b4611a626331p-34", "0x1.0b4611a600000p-34", "0x1.3198a2e037073p-69",
    "0x1.3198a2e000000p-69", "0x1.b839a252049c1p-104"))
_PIO2_HI = _h("0x1.921fb54442d18p+0")
_PIO2_LO = _h("0x1.1a62633145c07p-54")
_SPLIT = _h("0x1.0000002p27")
#: 2/pi in 64-bit words, word k holding the bits of weight 2^(63 - 64 k) ... 2^(-64 k); word 0 is zero
TWO_OVER_PI = (0, 0xA2F9836E4E441529, 0xFC2757D1F534DDC0, 0xDB6295993C439041, 0xFE5163ABDEBBC561,
               0xB7246E3A424DD2E0, 0x06492EEA09D1921C, 0xFE1DEB1CB129A73E, 0xE88235F52EBB4484, 0xE99C7026B45F7E41,
               0x3991D639835339F4, 0x9C845F8BBDF9283B, 0x1FF897FFDE05980F, 0xEF2F118B5A0A6D1F, 0x6D367ECF27CB09B7,
               0x4F463F669E5FEA2D, 0x7527BAC7EBE5F17B, 0x3D0739F78A5292EA, 0x6BFB5FB11F8D5D08, 0x56033046FC7B6BAB,
               0xF0CFBC209AF4361D, 0xA9E391615EE61B08)
_TWO_OVER_PI_INT = 0
for _w in TWO_OVER_PI:
    _TWO_OVER_PI_INT = (_TWO_OVER_PI_INT << 64) | _w
_TOP = 64 * len(TWO_OVER_PI)
_M192 = (1 << 192) - 1
_M256 = (1 << 256) - 1
_M53 = (1 << 53) - 1


def _two_prod(a: float, b: float) -> tuple[float, float]:
    c = _SPLIT * a
    ah = c - (c - a)
    al = a - ah
    d = _SPLIT * b
    bh = d - (d - b)
    bl = b - bh
    p = a * b
    return p, (((ah * bh - p) + ah * bl) + al * bh) + al * bl


def _rem_pio2_large(ax: float) -> tuple[int, float, float]:
    """Payne-Hanek for finite ``ax >= 2^20 pi/2`` (the C's 32-bit limb product, as one integer product)."""
    u = _bits(ax)
    m = (u & ((1 << 52) - 1)) | (1 << 52)
    e = (u >> 52) - 1075
    g = e + 62  # the window's top bit: global bit g of the table (bit 0 the top bit of word 0)
    p = m * ((_TWO_OVER_PI_INT >> (_TOP - g - 256)) & _M256)  # x 2/pi = p 2^-254
    q = (p >> 254) & 3
    f = (p >> 62) & _M192  # the fraction's top 192 bits
    neg = False
    if f >> 191:
        q += 1
        neg = True
        f = ((1 << 192) - f) & _M192
    if f == 0:
        return q, 0.0, 0.0
    lz = 192 - f.bit_length()
    f <<= lz
    fh = _ldexp(float(f >> 139), -53 - lz)
    fl = _ldexp(float((f >> 86) & _M53), -106 - lz)
    ph, pe = _two_prod(fh, _PIO2_HI)
    s = pe + (fh * _PIO2_LO + fl * _PIO2_HI)
    y0 = ph + s
    y1 = s - (y0 - ph)
    if neg:
        return q, -y0, -y1
    return q, y0, y1


def rem_pio2(x: float) -> tuple[int, float, float]:
    """``(n, y0, y1)`` with ``x = y0 + y1 + n pi/2``, ``|y0 + y1| <~ pi/4`` (bl_rem_pio2)."""
    ax = _fabs(x)
    if ax < _MEDIUM:
        fn = (x * _INVPIO2 + _TOINT) - _TOINT
        n = int(fn)
        r = x - fn * _PIO2_1
        w = fn * _PIO2_1T
        y0 = r - w
        ex = _frexp(x)[1]
        if ex - _frexp(y0)[1] > 16:
            t = r
            w = fn * _PIO2_2
            r = t - w
            w = fn * _PIO2_2T - ((t - r) - w)
            y0 = r - w
            if ex - _frexp(y0)[1] > 49:
                t = r
                w = fn * _PIO2_3
                r = t - w
                w = fn * _PIO2_3T - ((t - r) - w)
                y0 = r - w
        return n, y0, (r - y0) - w
    n, y0, y1 = _rem_pio2_large(ax)
    if x < 0.0:
        return -n, -y0, -y1
    return n, y0, y1


def sin(x: float) -> float:
    ax = _fabs(x)
    if ax < _NO_REDUCE:
        return x if ax < _TINY26 else _k_sin(x, 0.0, 0)
    if not ax <= _MAXD:
        return x - x
    n, y0, y1 = rem_pio2(x)
    n &= 3
    if n == 0:
        return _k_sin(y0, y1, 1)
    if n == 1:
        return _k_cos(y0, y1)
    if n == 2:
        return -_k_sin(y0, y1, 1)
    return -_k_cos(y0, y1)


def cos(x: float) -> float:
    ax = _fabs(x)
    if ax < _NO_REDUCE:
        return 1.0 if ax < _TINY27 else _k_cos(x, 0.0)
    if not ax <= _MAXD:
        return x - x
    n, y0, y1 = rem_pio2(x)
    n &= 3
    if n == 0:
        return _k_cos(y0, y1)
    if n == 1:
        return -_k_sin(y0, y1, 1)
    if n == 2:
        return -_k_cos(y0, y1)
    return _k_sin(y0, y1, 1)


def tan(x: float) -> float:
    ax = _fabs(x)
    if ax < _NO_REDUCE:
        return x if ax < _TINY27 else _k_tan(x, 0.0, 0)
    if not ax <= _MAXD:
        return x - x
    n, y0, y1 = rem_pio2(x)
    return _k_tan(y0, y1, n & 1)


def cexpi(th: float) -> complex:
    """``cmath.exp(1j * th)`` for finite ``th`` (cmath gives ``exp(0) (cos th + j sin th)``, exactly this)."""
    return complex(cos(th), sin(th))


# ------------------------------------------------------------------ atan, atan2, acos
_ATANHI = tuple(map(_h, ("0x1.dac670561bb4fp-2", "0x1.921fb54442d18p-1", "0x1.f730bd281f69bp-1",
                         "0x1.921fb54442d18p+0")))
_ATANLO = tuple(map(_h, ("0x1.a2b7f222f65e2p-56", "0x1.1a62633145c07p-55", "0x1.007887af0cbbdp-56",
                         "0x1.1a62633145c07p-54")))
_AT = tuple(map(_h, ("0x1.555555555550dp-2", "-0x1.999999998ebc4p-3", "0x1.24924920083ffp-3", "-0x1.c71c6fe231671p-4",
                     "0x1.745cdc54c206ep-4", "-0x1.3b0f2af749a6dp-4", "0x1.10d66a0d03d51p-4", "-0x1.dde2d52defd9ap-5",
                     "0x1.97b4b24760debp-5", "-0x1.2b4442c6a6c2fp-5", "0x1.0ad3ae322da11p-6")))
_ATAN_HUGE = _h("0x1p66")
_A0, _A1, _A2, _A3 = map(_h, ("0x1.cp-2", "0x1.3p+0", "0x1.6p-1", "0x1.38p+1"))


def atan(x: float) -> float:
    ax = _fabs(x)
    if not ax < _ATAN_HUGE:
        if ax != ax:
            return x + x
        return -_ATANHI[3] - _ATANLO[3] if x < 0.0 else _ATANHI[3] + _ATANLO[3]
    if ax < _A0:
        if ax < _TINY27:
            return x
        idx = -1
    elif ax < _A1:
        if ax < _A2:
            idx = 0
            ax = (2.0 * ax - 1.0) / (2.0 + ax)
        else:
            idx = 1
            ax = (ax - 1.0) / (ax + 1.0)
    elif ax < _A3:
        idx = 2
        ax = (ax - 1.5) / (1.0 + 1.5 * ax)
    else:
        idx = 3
        ax = -1.0 / ax
    if idx < 0:
        ax = x
    AT = _AT
    z = ax * ax
    w = z * z
    s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))))
    s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))))
    if idx < 0:
        return ax - ax * (s1 + s2)
    z = _ATANHI[idx] - ((ax * (s1 + s2) - _ATANLO[idx]) - ax)
    return -z if x < 0.0 else z


_PI = _h("0x1.921fb54442d18p+1")
_PI_LO = _h("0x1.1a62633145c07p-53")
_ATAN2_INF = tuple(map(_h, ("0x1.921fb54442d18p-1", "-0x1.921fb54442d18p-1", "0x1.2d97c7f3321d2p+1",
                            "-0x1.2d97c7f3321d2p+1")))


def atan2(y: float, x: float) -> float:
    ux, uy = _bits(x), _bits(y)
    ex, ey = (ux >> 52) & 0x7FF, (uy >> 52) & 0x7FF
    m = (uy >> 63) | ((ux >> 62) & 2)
    if x != x or y != y:
        return x + y
    if x == 1.0:
        return atan(y)
    if y == 0.0:
        return y if m < 2 else (_PI if m == 2 else -_PI)
    if x == 0.0:
        return -_PIO2_HI if m & 1 else _PIO2_HI
    if ex == 0x7FF:
        if ey == 0x7FF:
            return _ATAN2_INF[m]
        return (0.0, -0.0, _PI, -_PI)[m]
    if ex + 64 < ey or ey == 0x7FF:
        return -_PIO2_HI if m & 1 else _PIO2_HI
    if (m & 2) and ey + 64 < ex:
        z = 0.0
    else:
        z = atan(_fabs(y / x))
    if m == 0:
        return z
    if m == 1:
        return -z
    if m == 2:
        return _PI - (z - _PI_LO)
    return (z - _PI_LO) - _PI


_PS0, _PS1, _PS2, _PS3, _PS4, _PS5 = map(_h, ("0x1.5555555555555p-3", "-0x1.4d61203eb6f7dp-2", "0x1.9c1550e884455p-3",
                                              "-0x1.48228b5688f3bp-5", "0x1.9efe07501b288p-11",
                                              "0x1.23de10dfdf709p-15"))
_QS1, _QS2, _QS3, _QS4 = map(_h, ("-0x1.33a271c8a2d4bp+1", "0x1.02ae59c598ac8p+1", "-0x1.6066c1b8d0159p-1",
                                  "0x1.3b8c5b12e9282p-4"))


def _acos_r(z: float) -> float:
    p = z * (_PS0 + z * (_PS1 + z * (_PS2 + z * (_PS3 + z * (_PS4 + z * _PS5)))))
    q = 1.0 + z * (_QS1 + z * (_QS2 + z * (_QS3 + z * _QS4)))
    return p / q


def acos(x: float) -> float:
    ax = _fabs(x)
    if not ax < 1.0:
        if ax == 1.0:
            return 0.0 if x > 0.0 else 2.0 * _PIO2_HI
        return NAN
    if ax < 0.5:
        return _PIO2_HI - (x - (_PIO2_LO - x * _acos_r(x * x)))
    if x < 0.0:
        z = (1.0 + x) * 0.5
        s = _sqrt(z)
        w = _acos_r(z) * s - _PIO2_LO
        return 2.0 * (_PIO2_HI - (s + w))
    z = (1.0 - x) * 0.5
    s = _sqrt(z)
    df = _trunc32(s)
    c = (z - df * df) / (s + df)
    w = _acos_r(z) * s + c
    return 2.0 * (df + w)


# ------------------------------------------------------------------ exp, expm1
_LN2HI = _h("0x1.62e42fee00000p-1")
_LN2LO = _h("0x1.a39ef35793c76p-33")
_INVLN2 = _h("0x1.71547652b82fep+0")
_P1, _P2, _P3, _P4, _P5 = map(_h, ("0x1.555555555553ep-3", "-0x1.6c16c16bebd93p-9", "0x1.1566aaf25de2cp-14",
                                   "-0x1.bbd41c5d26bf1p-20", "0x1.6376972bea4d0p-25"))
_EXP_BIG = _h("0x1.6232bp+9")
_EXP_OVER = _h("0x1.62e42fefa39efp+9")
_EXP_UNDER = _h("-0x1.74910d52d3051p+9")
_HALF_LN2 = _h("0x1.62e43p-2")
_THREE_HALF_LN2 = _h("0x1.0a2b2p+0")
_EXP_TINY = _h("0x1.00001p-28")


def exp(x: float) -> float:
    ax = _fabs(x)
    hi, lo, k = x, 0.0, 0
    if ax >= _EXP_BIG:
        if x != x:
            return x
        if x > _EXP_OVER:
            return INF
        if x < _EXP_UNDER:
            return 0.0
    if ax >= _HALF_LN2:
        if ax >= _THREE_HALF_LN2:
            k = int(_INVLN2 * x + (-0.5 if x < 0.0 else 0.5))
        else:
            k = -1 if x < 0.0 else 1
        hi = x - k * _LN2HI
        lo = k * _LN2LO
        x = hi - lo
    elif not ax >= _EXP_TINY:
        return 1.0 + x
    xx = x * x
    c = x - xx * (_P1 + xx * (_P2 + xx * (_P3 + xx * (_P4 + xx * _P5))))
    y = 1.0 + (x * c / (2.0 - c) - lo + hi)
    return y if k == 0 else _scale2(y, k)


_Q1, _Q2, _Q3, _Q4, _Q5 = map(_h, ("-0x1.11111111110f4p-5", "0x1.a01a019fe5585p-10", "-0x1.4ce199eaadbb7p-14",
                                   "0x1.0cfca86e65239p-18", "-0x1.afdb76e09c32dp-23"))
_EXPM1_BIG = _h("0x1.3687ap+5")
_TINY54 = _h("0x1p-54")


def expm1(x: float) -> float:
    ax = _fabs(x)
    neg = x < 0.0
    c, k = 0.0, 0
    if ax >= _EXPM1_BIG:
        if x != x:
            return x
        if neg:
            return -1.0
        if x > _EXP_OVER:
            return INF
    if ax >= _HALF_LN2:
        if ax < _THREE_HALF_LN2:
            if neg:
                hi, lo, k = x + _LN2HI, -_LN2LO, -1
            else:
                hi, lo, k = x - _LN2HI, _LN2LO, 1
        else:
            k = int(_INVLN2 * x + (-0.5 if neg else 0.5))
            t = float(k)
            hi = x - t * _LN2HI
            lo = t * _LN2LO
        x = hi - lo
        c = (hi - x) - lo
    elif ax < _TINY54:
        return x
    hfx = 0.5 * x
    hxs = x * hfx
    r1 = 1.0 + hxs * (_Q1 + hxs * (_Q2 + hxs * (_Q3 + hxs * (_Q4 + hxs * _Q5))))
    t = 3.0 - r1 * hfx
    e = hxs * ((r1 - t) / (6.0 - x * t))
    if k == 0:
        return x - (x * e - hxs)
    e = x * (e - c) - c
    e -= hxs
    if k == -1:
        return 0.5 * (x - e) - 0.5
    if k == 1:
        return -2.0 * (e - (x + 0.5)) if x < -0.25 else 1.0 + 2.0 * (x - e)
    if k < 0 or k > 56:
        y = x - e + 1.0
        y = y * 2.0 * _P1023 if k == 1024 else y * _ldexp(1.0, k)
        return y - 1.0
    twopk = _ldexp(1.0, k)
    if k < 20:
        return (x - e + (1.0 - _ldexp(1.0, -k))) * twopk
    return (x - (e + _ldexp(1.0, -k)) + 1.0) * twopk


# ------------------------------------------------------------------ pow
_BP = (1.0, 1.5)
_DP_H = (0.0, _h("0x1.2b80340000000p-1"))
_DP_L = (0.0, _h("0x1.cfdeb43cfd006p-27"))
_L1, _L2, _L3, _L4, _L5, _L6 = map(_h, ("0x1.3333333333303p-1", "0x1.b6db6db6fabffp-2", "0x1.55555518f264dp-2",
                                        "0x1.17460a91d4101p-2", "0x1.d864a93c9db65p-3", "0x1.a7e284a454eefp-3"))
_LG2 = _h("0x1.62e42fefa39efp-1")
_LG2_H = _h("0x1.62e4300000000p-1")
_LG2_L = _h("-0x1.05c610ca86c39p-29")
_OVT = _h("0x1.71547652b82fep-54")
_CP = _h("0x1.ec709dc3a03fdp-1")
_CP_H = _h("0x1.ec709e0000000p-1")
_CP_L = _h("-0x1.e2fe0145b01f5p-28")
_IVLN2 = _h("0x1.71547652b82fep+0")
_IVLN2_H = _h("0x1.7154760000000p+0")
_IVLN2_L = _h("0x1.4ae0bf85ddf44p-26")
_THIRD = _h("0x1.5555555555555p-2")
_HUGE = 1.0e300
_TINYP = 1.0e-300
_TWO53 = _h("0x1p53")


_Y_FAST = _h("0x1.00001p31")  # |y| below: no |y| > 2^31 branch (fdlibm: iy <= 0x41e00000)
_HALF_UP = _h("0x1.00001p-1")  # |z| from here: n = nearest integer (fdlibm: i > 0x3fe00000)
_TWO_M19 = _h("0x1p-19")
_TWO_M20 = _h("0x1p-20")
_Z_MAX = 1024.0
_Z_MIN = -1075.0
_fmod = math.fmod
_POW2_21 = [_ldexp(1.0, e - 21) for e in range(-1100, 1045)]  # 2^(e-21) at e + 1100


def _tr(v: float) -> float:
    """:func:`_trunc32` without the bit round trip: v less v mod 2^(e-21) (exact) for 2^(e-1) <= |v| < 2^e."""
    if v == 0.0:
        return v
    e = _frexp(v)[1]
    if e > -1000:
        return v - _fmod(v, _POW2_21[e + 1100])
    return _trunc32(v)


def _log2_fast(x: float) -> tuple[float, float]:
    """log2(x) = t1 + t2 of :func:`pow` for finite x > 0, x != 1: the same values as the bit operations of the
    general path (and of bl_pow), from exact float operations."""
    m, e = _frexp(x)  # x = 2^n f, f in [1, 2), subnormals included (C: x 2^53 first)
    f = 2.0 * m
    n = e - 1
    j = int((f - 1.0) * 1048576.0)  # the high word's 20 mantissa bits
    if j <= 0x3988E:
        k = 0
        t_h = 2.0 + (j >> 1) * _TWO_M19  # SET_HIGH_WORD(t_h, ((ix >> 1) | 0x20000000) + 0x00080000 + (k << 18))
    elif j < 0xBB67A:
        k = 1
        t_h = 2.5 + (j >> 1) * _TWO_M19
    else:
        k = 0
        n += 1
        f *= 0.5
        t_h = 1.5 + (j >> 1) * _TWO_M20
    bp = _BP[k]
    u = f - bp
    v = 1.0 / (f + bp)
    ss = u * v
    s_h = ss - _fmod(ss, _POW2_21[_frexp(ss)[1] + 1100])  # _tr inline: ss is +0 or normal
    t_l = f - (t_h - bp)
    s_l = v * ((u - s_h * t_h) - s_h * t_l)
    s2 = ss * ss
    r = s2 * s2 * (_L1 + s2 * (_L2 + s2 * (_L3 + s2 * (_L4 + s2 * (_L5 + s2 * _L6)))))
    r += s_l * (s_h + ss)
    s2 = s_h * s_h
    t_h = 3.0 + s2 + r
    t_h -= _fmod(t_h, _TWO_M19)  # in [2, 4)
    t_l = r - ((t_h - 3.0) - s2)
    u = s_h * t_h
    v = s_l * t_h + t_l * ss
    p_h = u + v
    p_h -= _fmod(p_h, _POW2_21[_frexp(p_h)[1] + 1100])  # +0 or normal
    p_l = v - (p_h - u)
    z_h = _CP_H * p_h
    z_l = _CP_L * p_h + p_l * _CP + _DP_L[k]
    t = float(n)
    t1 = ((z_h + z_l) + _DP_H[k]) + t
    t1 -= _fmod(t1, _POW2_21[_frexp(t1)[1] + 1100])  # normal: x != 1
    t2 = z_l - (((t1 - t) - _DP_H[k]) - z_h)
    return t1, t2


def _exp2_fast(y: float, t1: float, t2: float) -> float:
    """2^(y (t1 + t2)) of :func:`pow` for finite |y| < 2^31 off the special exponents (bit-free, as above)."""
    y1 = _tr(y)
    p_l = (y - y1) * t1 + y * t2
    p_h = y1 * t1
    z = p_l + p_h
    if z >= _Z_MAX:
        if z != _Z_MAX or p_l + _OVT > z - p_h:
            return INF
    elif z <= _Z_MIN:
        if z != _Z_MIN or p_l <= z - p_h:
            return 0.0
    n = 0
    az = _fabs(z)
    if az >= _HALF_UP:  # n = floor(|z| + 1/2) with the sign of z (exact: |z| < 2048)
        n = int(az + 0.5)
        if z < 0.0:
            n = -n
        p_h -= n
    t = _tr(p_l + p_h)
    u = t * _LG2_H
    v = (p_l - (t - p_h)) * _LG2 + t * _LG2_L
    z = u + v
    w = v - (z - u)
    t = z * z
    t1 = z - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    r = (z * t1) / (t1 - 2.0) - (w + z * w)
    z = 1.0 - (r - z)
    if _frexp(z)[1] + 1022 + n <= 0:
        return _scale2(z, n)
    return _ldexp(z, n)


def _pow_fast(x: float, y: float) -> float:
    """:func:`pow` for finite x > 0, x != 1 and finite |y| < 2^31 off the special exponents."""
    t1, t2 = _log2_fast(x)
    return _exp2_fast(y, t1, t2)


def pow_pair(x: float, a: float, b: float) -> tuple[float, float]:
    """``(pow(x, a), pow(x, b))``, the same bits, with log2(x) computed once (the reaching laws' two powers)."""
    if 0.0 < x < INF and x != 1.0 and _fast_y(a) and _fast_y(b):
        t1, t2 = _log2_fast(x)
        return _exp2_fast(a, t1, t2), _exp2_fast(b, t1, t2)
    return pow(x, a), pow(x, b)


def _fast_y(y: float) -> bool:
    return -_Y_FAST < y < _Y_FAST and y != 0.0 and y != 1.0 and y != -1.0 and y != 2.0 and y != 0.5


def pow(x: float, y: float) -> float:  # noqa: A001 - the C name
    if 0.0 < x < INF and x != 1.0 and -_Y_FAST < y < _Y_FAST and y != 0.0 and y != 1.0 and y != -1.0 \
            and y != 2.0 and y != 0.5:
        return _pow_fast(x, y)
    ux, uy = _bits(x), _bits(y)
    hx, hy = ux >> 32, uy >> 32
    if hx & 0x80000000:
        hx -= 0x100000000
    if hy & 0x80000000:
        hy -= 0x100000000
    lx, ly = ux & 0xFFFFFFFF, uy & 0xFFFFFFFF
    ix, iy = hx & 0x7FFFFFFF, hy & 0x7FFFFFFF
    yisint = 0
    if (iy | ly) == 0:
        return 1.0
    if hx == 0x3FF00000 and lx == 0:
        return 1.0
    if ix > 0x7FF00000 or (ix == 0x7FF00000 and lx != 0) or iy > 0x7FF00000 or (iy == 0x7FF00000 and ly != 0):
        return x + y
    if hx < 0:
        if iy >= 0x43400000:
            yisint = 2
        elif iy >= 0x3FF00000:
            k = (iy >> 20) - 0x3FF
            if k > 20:
                jj = ly >> (52 - k)
                if ((jj << (52 - k)) & 0xFFFFFFFF) == ly:
                    yisint = 2 - (jj & 1)
            elif ly == 0:
                j = iy >> (20 - k)
                if (j << (20 - k)) == iy:
                    yisint = 2 - (j & 1)
    if ly == 0:
        if iy == 0x7FF00000:
            if ((ix - 0x3FF00000) | lx) == 0:
                return 1.0
            if ix >= 0x3FF00000:
                return y if hy >= 0 else 0.0
            return 0.0 if hy >= 0 else -y
        if iy == 0x3FF00000:
            return x if hy >= 0 else 1.0 / x if x != 0.0 else (INF if hx >= 0 else -INF)
        if hy == 0x40000000:
            return x * x
        if hy == 0x3FE00000 and hx >= 0:
            return _sqrt(x)
    ax = _fabs(x)
    if lx == 0 and (ix == 0x7FF00000 or ix == 0 or ix == 0x3FF00000):
        z = ax
        if hy < 0:
            z = 1.0 / z if z != 0.0 else INF
        if hx < 0:
            if ((ix - 0x3FF00000) | yisint) == 0:
                z = NAN
            elif yisint == 1:
                z = -z
        return z
    s = 1.0
    if hx < 0:
        if yisint == 0:
            return NAN
        if yisint == 1:
            s = -1.0
    if iy > 0x41E00000:
        if iy > 0x43F00000:
            if ix <= 0x3FEFFFFF:
                return INF if hy < 0 else 0.0
            return INF if hy > 0 else 0.0
        if ix < 0x3FEFFFFF:
            return s * INF if hy < 0 else s * 0.0
        if ix > 0x3FF00000:
            return s * INF if hy > 0 else s * 0.0
        t = ax - 1.0
        w = (t * t) * (0.5 - t * (_THIRD - t * 0.25))
        u = _IVLN2_H * t
        v = t * _IVLN2_L - w * _IVLN2
        t1 = _trunc32(u + v)
        t2 = v - (t1 - u)
    else:
        n = 0
        if ix < 0x00100000:
            ax *= _TWO53
            n -= 53
            ix = _bits(ax) >> 32
        n += (ix >> 20) - 0x3FF
        j = ix & 0x000FFFFF
        ix = j | 0x3FF00000
        if j <= 0x3988E:
            k = 0
        elif j < 0xBB67A:
            k = 1
        else:
            k = 0
            n += 1
            ix -= 0x00100000
        ax = _with_high(ax, ix)
        bp = _BP[k]
        u = ax - bp
        v = 1.0 / (ax + bp)
        ss = u * v
        s_h = _trunc32(ss)
        t_h = _from_bits(((((ix >> 1) | 0x20000000) + 0x00080000 + (k << 18)) & 0xFFFFFFFF) << 32)
        t_l = ax - (t_h - bp)
        s_l = v * ((u - s_h * t_h) - s_h * t_l)
        s2 = ss * ss
        r = s2 * s2 * (_L1 + s2 * (_L2 + s2 * (_L3 + s2 * (_L4 + s2 * (_L5 + s2 * _L6)))))
        r += s_l * (s_h + ss)
        s2 = s_h * s_h
        t_h = _trunc32(3.0 + s2 + r)
        t_l = r - ((t_h - 3.0) - s2)
        u = s_h * t_h
        v = s_l * t_h + t_l * ss
        p_h = _trunc32(u + v)
        p_l = v - (p_h - u)
        z_h = _CP_H * p_h
        z_l = _CP_L * p_h + p_l * _CP + _DP_L[k]
        t = float(n)
        t1 = _trunc32(((z_h + z_l) + _DP_H[k]) + t)
        t2 = z_l - (((t1 - t) - _DP_H[k]) - z_h)
    y1 = _trunc32(y)
    p_l = (y - y1) * t1 + y * t2
    p_h = y1 * t1
    z = p_l + p_h
    uz = _bits(z)
    j = uz >> 32
    if j & 0x80000000:
        j -= 0x100000000
    i = uz & 0xFFFFFFFF
    if j >= 0x40900000:
        if ((j - 0x40900000) | i) != 0:
            return s * INF
        if p_l + _OVT > z - p_h:
            return s * INF
    elif (j & 0x7FFFFFFF) >= 0x4090CC00:
        if ((j - (0xC090CC00 - 0x100000000)) | i) != 0:
            return s * 0.0
        if p_l <= z - p_h:
            return s * 0.0
    i = j & 0x7FFFFFFF
    k = (i >> 20) - 0x3FF
    n = 0
    if i > 0x3FE00000:
        n = j + (0x00100000 >> (k + 1))
        k = ((n & 0x7FFFFFFF) >> 20) - 0x3FF
        t = _from_bits(((n & ~(0x000FFFFF >> k)) & 0xFFFFFFFF) << 32)
        n = ((n & 0x000FFFFF) | 0x00100000) >> (20 - k)
        if j < 0:
            n = -n
        p_h -= t
    t = _trunc32(p_l + p_h)
    u = t * _LG2_H
    v = (p_l - (t - p_h)) * _LG2 + t * _LG2_L
    z = u + v
    w = v - (z - u)
    t = z * z
    t1 = z - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    r = (z * t1) / (t1 - 2.0) - (w + z * w)
    z = 1.0 - (r - z)
    j = (_bits(z) >> 32) + n * 0x100000
    if (j >> 20) <= 0:
        z = _scale2(z, n)
    else:
        z = _with_high(z, j)
    return s * z


# ------------------------------------------------------------------ hypot
_M63 = (1 << 63) - 1
_P700 = _h("0x1p700")
_M700 = _h("0x1p-700")


def _sq(x: float) -> tuple[float, float]:
    xc = x * _SPLIT
    xh = x - xc + xc
    xl = x - xh
    hi = x * x
    return hi, xh * xh - hi + 2 * xh * xl + xl * xl


def hypot(x: float, y: float) -> float:
    ux, uy = _bits(x) & _M63, _bits(y) & _M63
    if ux < uy:
        ux, uy = uy, ux
    ex, ey = ux >> 52, uy >> 52
    x, y = _from_bits(ux), _from_bits(uy)
    if ey == 0x7FF:
        return y
    if ex == 0x7FF or uy == 0:
        return x
    if ex - ey > 64:
        return x + y
    z = 1.0
    if ex > 0x3FF + 510:
        z, x, y = _P700, x * _M700, y * _M700
    elif ey < 0x3FF - 450:
        z, x, y = _M700, x * _P700, y * _P700
    hx, lx = _sq(x)
    hy, ly = _sq(y)
    return z * _sqrt(ly + lx + hy + hx)


# ------------------------------------------------------------------ complex ** int, as CPython 3.11 computes it
def _cprod(a: complex, b: complex) -> complex:
    return complex(a.real * b.real - a.imag * b.imag, a.real * b.imag + a.imag * b.real)


def cpow_int(z: complex, n: int) -> complex:
    """``z ** n`` for an int ``n >= 0`` with CPython's algorithm (Objects/complexobject.c: binary powering for
    n <= 100, else polar form) and this module's hypot/pow/atan2/cos/sin (the C's py_powi)."""
    if n <= 100:
        r, p, mask = 1 + 0j, z, 1
        while mask > 0 and n >= mask:
            if n & mask:
                r = _cprod(r, p)
            mask <<= 1
            p = _cprod(p, p)
        return r
    if z.real == 0.0 and z.imag == 0.0:
        return 0j
    vabs = hypot(z.real, z.imag)
    length = pow(vabs, float(n))
    phase = atan2(z.imag, z.real) * n
    return complex(length * cos(phase), length * sin(phase))


def _report(n: int = 20000) -> str:  # pragma: no cover - exercised by python -m
    """Each function against this machine's libm (CPython's math): max |ulp| and how often the bits differ."""
    import random

    def ulps(a: float, b: float) -> int:
        if a == b or (a != a and b != b):
            return 0
        if math.isinf(a) or math.isinf(b) or a != a or b != b:
            return 1 << 62
        ia, ib = _bits(a), _bits(b)
        ia = ia if ia >> 63 == 0 else -(ia & _M63)
        ib = ib if ib >> 63 == 0 else -(ib & _M63)
        return abs(ia - ib)

    rng = random.Random(1)

    def spread(lo, hi):
        return [rng.choice((-1, 1)) * math.exp(rng.uniform(lo, hi)) for _ in range(n)]

    cases = {
        "sin": (sin, math.sin, spread(-30, 30)),
        "cos": (cos, math.cos, spread(-30, 30)),
        "tan": (tan, math.tan, spread(-30, 30)),
        "atan": (atan, math.atan, spread(-30, 30)),
        "acos": (acos, math.acos, [rng.uniform(-1, 1) for _ in range(n)]),
        "exp": (exp, math.exp, [rng.uniform(-745, 709) for _ in range(n)]),
        "expm1": (expm1, math.expm1, [rng.uniform(-40, 40) * 10 ** rng.uniform(-8, 0) for _ in range(n)]),
        "atan2": (atan2, math.atan2, [(rng.gauss(0, 1), rng.gauss(0, 1)) for _ in range(n)]),
        "hypot": (hypot, math.hypot, [(rng.gauss(0, 1), rng.gauss(0, 1)) for _ in range(n)]),
        "pow": (pow, math.pow, [(rng.uniform(0, 10), rng.uniform(-20, 20)) for _ in range(n)]),
    }
    lines = [f"{'function':8} {'arguments':>9} {'max ulp':>7} {'differ':>7}"]
    for name, (f, ref, args) in cases.items():
        worst = differ = 0
        for a in args:
            mine, theirs = (f(*a), ref(*a)) if isinstance(a, tuple) else (f(a), ref(a))
            d = ulps(mine, theirs)
            worst, differ = max(worst, d), differ + (d != 0)
        lines.append(f"{name:8} {len(args):9d} {worst:7d} {differ / len(args):7.2%}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(_report())
