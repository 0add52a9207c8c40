"""The models' elementary functions (docs/fpmath.md): the C (native/models/plants/bl_math.c) equals its
Python twin (bilateral.plants.fpmath) bit for bit on tens of thousands of arguments per function, special
values included; both are within 1 ulp of this machine's libm; the exact reduction mod pi/2 is right on the
hardest double; the constants are declared alike in both languages; and no native model calls the C
library's transcendental functions (sources and the built binaries)."""

from __future__ import annotations

import ctypes
import math
import random
import re
import shutil
import struct
import subprocess
from fractions import Fraction
from pathlib import Path

import pytest
from native_host import compile_library

from bilateral.plants import fpmath as F

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "native" / "models" / "plants"
UNARY = ("sin", "cos", "tan", "atan", "acos", "exp", "expm1")
BINARY = ("atan2", "pow", "hypot")
#: the C library's elementary functions no model may call (their last bit differs between platforms)
FORBIDDEN = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
             "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "pow", "hypot", "cbrt", "erf", "erfc", "lgamma",
             "tgamma", "sincos", "cexp", "cpow", "cabs", "carg", "clog", "csin", "ccos")
HARDEST = 6381956970095103 * 2.0 ** 797  # the double closest to a multiple of pi/2 (Muller, Elementary Functions)


def _bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def _double(u: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", u))[0]


def ulps(a: float, b: float) -> float:
    """Distance in units in the last place (0 for equal bits or two NaNs, inf for a NaN against a number)."""
    if _bits(a) == _bits(b) or (a != a and b != b):
        return 0
    if a != a or b != b:
        return math.inf
    ia, ib = _bits(a), _bits(b)
    ia = ia if ia >> 63 == 0 else -(ia & ((1 << 63) - 1))
    ib = ib if ib >> 63 == 0 else -(ib & ((1 << 63) - 1))
    return abs(ia - ib)


SPECIAL = (0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2250738585072014e-308, -2.2250738585072014e-308,
           2.2250738585072009e-308, 1.0, -1.0, 0.5, -0.5, 2.0, -2.0, 1.5, 3.0, 1e-300, 1e300, -1e300,
           1.7976931348623157e308, -1.7976931348623157e308, math.pi, -math.pi, math.pi / 2, math.pi / 4, 2 ** -26,
           2 ** -27, 2 ** -28, 2 ** -54, 2 ** -55, 0.4375, 0.6875, 1.1875, 2.4375, 0.6744, 2 ** 20 * math.pi / 2,
           2 ** 20 * 1.5707963267948966 * (1 + 2 ** -52), 1e22, HARDEST, -HARDEST, 709.782712893383973096,
           709.7827128933841, -708.39641853226410622, -745.13321910194110842, -745.1332191019412, 38.816242111356935,
           0.34657359027997264, 1.0397207708399179, 1 - 2 ** -53, 1 + 2 ** -52)


def unary_arguments(name: str, n: int = 20000) -> list[float]:
    """Special values, random bit patterns (every exponent), the function's working range, and its hard spots."""
    rng = random.Random(f"fpmath-{name}")
    args = list(SPECIAL)
    args += [_double(rng.getrandbits(64)) for _ in range(n // 4)]
    if name in ("sin", "cos", "tan"):
        args += [rng.uniform(-10.0, 10.0) for _ in range(n // 4)]
        args += [k * (math.pi / 2) * (1 + rng.uniform(-4e-16, 4e-16)) for k in range(-n // 8, n // 8)]
        args += [rng.choice((-1, 1)) * math.ldexp(rng.random() + 1.0, rng.randint(20, 1023)) for _ in range(n // 4)]
    elif name == "acos":
        args += [rng.uniform(-1.0, 1.0) for _ in range(n // 2)]
        args += [rng.choice((-1, 1)) * (1 - math.ldexp(rng.random(), -rng.randint(1, 53))) for _ in range(n // 4)]
    elif name in ("exp", "expm1"):
        args += [rng.uniform(-746.0, 710.0) for _ in range(n // 4)]
        args += [rng.uniform(-2.0, 2.0) for _ in range(n // 4)]
        args += [rng.choice((-1, 1)) * math.ldexp(rng.random() + 1.0, -rng.randint(1, 60)) for _ in range(n // 4)]
    else:  # atan
        args += [rng.choice((-1, 1)) * math.exp(rng.uniform(-70.0, 70.0)) for _ in range(n // 2)]
        args += [rng.uniform(-3.0, 3.0) for _ in range(n // 4)]
    return args


def binary_arguments(name: str, n: int = 20000) -> list[tuple[float, float]]:
    rng = random.Random(f"fpmath-{name}")
    args = [(x, y) for x in SPECIAL[:30] for y in SPECIAL[:30]]
    args += [(_double(rng.getrandbits(64)), _double(rng.getrandbits(64))) for _ in range(n // 4)]
    if name == "pow":
        args += [(rng.uniform(0.0, 4.0), rng.uniform(-40.0, 40.0)) for _ in range(n // 4)]
        args += [(rng.uniform(0.0, 1.0), rng.uniform(0.0, 3.0)) for _ in range(n // 8)]  # the reaching laws' |s|^a
        args += [(rng.uniform(-3.0, 3.0), float(rng.randint(-300, 300))) for _ in range(n // 8)]  # integer y, x < 0
        args += [(rng.uniform(0.0, 3.0), rng.randint(-300, 300) + 0.5) for _ in range(n // 8)]  # half-integers
        args += [(1 + rng.uniform(-1e-9, 1e-9), rng.choice((-1, 1)) * math.ldexp(1.0, rng.randint(30, 70)))
                 for _ in range(n // 16)]  # |y| > 2^31, x near 1
        args += [(2.0, 1024 + rng.uniform(-1.0, 1.0)) for _ in range(n // 32)]  # overflow boundary
        args += [(2.0, -1074 + rng.uniform(-2.0, 30.0)) for _ in range(n // 32)]  # subnormal results, underflow
        args += [(_double(rng.getrandbits(52)), rng.uniform(-2.0, 2.0)) for _ in range(n // 32)]  # subnormal x
    else:
        args += [(rng.gauss(0.0, 1.0), rng.gauss(0.0, 1.0)) for _ in range(n // 2)]
        args += [(math.ldexp(rng.uniform(-1.0, 1.0), rng.randint(-1074, 1024)),
                  math.ldexp(rng.uniform(-1.0, 1.0), rng.randint(-1074, 1024))) for _ in range(n // 4)]
    return args


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    L = compile_library([PLANTS / "bl_math.c"], tmp_path_factory.mktemp("fpmath") / "libblmath.so")
    for name in UNARY:
        f = getattr(L, f"bl_{name}")
        f.argtypes, f.restype = [ctypes.c_double], ctypes.c_double
    for name in BINARY:
        f = getattr(L, f"bl_{name}")
        f.argtypes, f.restype = [ctypes.c_double, ctypes.c_double], ctypes.c_double
    L.bl_rem_pio2.argtypes = [ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double)]
    L.bl_rem_pio2.restype = ctypes.c_int
    return L


def _libm(name: str, *a: float) -> float:
    """CPython's math (this machine's libm) with C's answers where math raises."""
    try:
        return getattr(math, name)(*a)
    except (ValueError, ZeroDivisionError):
        return getattr(F, name)(*a)  # domain errors and poles: compared with Annex F in test_special_values
    except OverflowError:  # +-inf, the sign as C gives it
        return math.copysign(math.inf, getattr(F, name)(*a))


@pytest.mark.parametrize("name", UNARY)
def test_c_equals_python_bit_for_bit_unary(lib, name):
    c, py = getattr(lib, f"bl_{name}"), getattr(F, name)
    args = unary_arguments(name)
    assert len(args) > 20000
    bad = [(x.hex(), py(x), c(x)) for x in args if ulps(py(x), c(x)) != 0]
    assert not bad, bad[:5]


@pytest.mark.parametrize("name", BINARY)
def test_c_equals_python_bit_for_bit_binary(lib, name):
    c, py = getattr(lib, f"bl_{name}"), getattr(F, name)
    args = binary_arguments(name)
    assert len(args) > 20000
    bad = [(x.hex(), y.hex(), py(x, y), c(x, y)) for x, y in args if ulps(py(x, y), c(x, y)) != 0]
    assert not bad, bad[:5]


def test_pow_pair_is_two_pows():
    """The reaching laws' pow_pair(x, a, b) gives pow(x, a), pow(x, b) bit for bit."""
    rng = random.Random(3)
    args = binary_arguments("pow")
    for x, y in args:
        b = rng.choice((0.5, 0.8, 1.5, y, -y, 2.0, 1.0))
        assert [_bits(v) for v in F.pow_pair(x, y, b)] == [_bits(F.pow(x, y)), _bits(F.pow(x, b))], (x, y, b)


def test_rem_pio2_c_equals_python(lib):
    y0, y1 = ctypes.c_double(), ctypes.c_double()
    for x in unary_arguments("sin"):
        if math.isfinite(x):
            n = lib.bl_rem_pio2(x, ctypes.byref(y0), ctypes.byref(y1))
            m, z0, z1 = F.rem_pio2(x)
            assert (n & 3, _bits(y0.value), _bits(y1.value)) == (m & 3, _bits(z0), _bits(z1)), x.hex()


def _pi(bits: int = 1300) -> Fraction:
    """pi to about 2^-bits by Machin's formula in integers (independent of the table under test)."""
    one = 1 << (bits + 32)

    def atan_inv(k):
        s = t = one // k
        i, sign = 1, -1
        while t:
            t //= k * k
            i += 2
            s += sign * (t // i)
            sign = -sign
        return s

    return Fraction(16 * atan_inv(5) - 4 * atan_inv(239), one)


def test_two_over_pi_table_is_2_over_pi_in_both_languages():
    P = 64 * (len(F.TWO_OVER_PI) - 1)
    table = 0
    for w in F.TWO_OVER_PI[1:]:
        table = (table << 64) | w
    exact = Fraction(2) / _pi(P + 64)
    assert F.TWO_OVER_PI[0] == 0 and abs(Fraction(table, 1 << P) - exact) < Fraction(1, 1 << (P - 2))
    c_words = re.findall(r"UINT64_C\((0x[0-9a-f]{16})\)",
                         (PLANTS / "bl_math.c").read_text().split("TWO_OVER_PI[22] = {")[1].split("};")[0])
    assert [0, *map(lambda w: int(w, 16), c_words)] == list(F.TWO_OVER_PI)


@pytest.mark.parametrize("x", [HARDEST, -HARDEST, 1e22, 1e300, 2.0 ** 1023, 1.7976931348623157e308, 2 ** 20 * 1.6,
                               5.0e15, 1.5707963267948966e10])
def test_reduction_is_exact(x):
    """y0 + y1 = x - k pi/2 to 2^-100 relative (k the nearest integer to x 2/pi, n = k mod 4), checked in
    rational arithmetic with an independent pi."""
    n, y0, y1 = F.rem_pio2(x)
    pi = _pi()
    k = round(Fraction(x) / (pi / 2))
    exact = Fraction(x) - k * pi / 2
    assert (k - n) % 4 == 0
    assert abs(Fraction(y0) + Fraction(y1) - exact) <= abs(exact) * Fraction(1, 1 << 100)


#: measured on the project machine (glibc 2.36): the largest distance from libm, in ulp
def _accuracy(name: str, args) -> tuple[float, float]:
    f = getattr(F, name)
    worst, differ = 0, 0
    for a in args:
        a = a if isinstance(a, tuple) else (a,)
        if name in ("sin", "cos", "tan") and abs(a[0]) == HARDEST:
            continue  # glibc is 8 ulp (cos) and 14 ulp (tan) off there; see test_hardest_argument_is_right
        d = ulps(f(*a), _libm(name, *a))
        worst, differ = max(worst, d), differ + (d != 0)
    return worst, differ / len(args)


@pytest.mark.parametrize("name", UNARY + BINARY)
def test_within_one_ulp_of_libm(name):
    args = unary_arguments(name) if name in UNARY else binary_arguments(name)
    worst, frac = _accuracy(name, args)
    assert worst <= 1, (name, worst)
    assert frac < 0.2, (name, frac)  # ulp-level differences only, as in docs/fpmath.md's table


def test_hardest_argument_is_right():
    """cos and tan of the double nearest a multiple of pi/2 (x mod pi/2 = 4.687165924254627611e-19): the
    correctly rounded values, from the exact remainder; glibc 2.36 misses them by 8 and 14 ulp."""
    r = Fraction(HARDEST) - Fraction(round(Fraction(HARDEST) / (_pi() / 2))) * _pi() / 2
    assert float(r) == 4.687165924254628e-19
    n = round(Fraction(HARDEST) / (_pi() / 2)) % 4
    assert n == 1  # cos(x) = -sin(r), tan(x) = -1/tan(r)
    assert ulps(F.cos(HARDEST), -float(r)) == 0
    assert ulps(F.sin(HARDEST), 1.0) == 0
    assert ulps(F.tan(HARDEST), float(-1 / r)) <= 1


def test_special_values():
    """C99 Annex F, as both editions return them (no exceptions in Python)."""
    nan, inf = math.nan, math.inf
    for f in (F.sin, F.cos, F.tan):
        assert math.isnan(f(inf)) and math.isnan(f(-inf)) and math.isnan(f(nan))
    assert str(F.sin(-0.0)) == "-0.0" and str(F.tan(-0.0)) == "-0.0" and F.cos(-0.0) == 1.0
    assert str(F.atan(-0.0)) == "-0.0" and F.atan(inf) == math.pi / 2 and F.atan(-inf) == -math.pi / 2
    assert F.acos(1.0) == 0.0 and F.acos(-1.0) == math.pi and math.isnan(F.acos(1.0 + 2 ** -52))
    assert math.isnan(F.acos(nan)) and math.isnan(F.acos(inf))
    assert F.exp(-inf) == 0.0 and F.exp(inf) == inf and F.exp(710.0) == inf and F.exp(-746.0) == 0.0
    assert F.exp(-745.0) == 5e-324 and str(F.expm1(-0.0)) == "-0.0" and F.expm1(-inf) == -1.0
    assert F.expm1(inf) == inf and F.expm1(710.0) == inf and math.isnan(F.exp(nan)) and math.isnan(F.expm1(nan))
    assert F.pow(nan, 0.0) == 1.0 and F.pow(1.0, nan) == 1.0 and math.isnan(F.pow(-2.0, 0.5))
    assert F.pow(0.0, -1.0) == inf and F.pow(-0.0, -1.0) == -inf and F.pow(-0.0, -2.0) == inf
    assert str(F.pow(-0.0, 3.0)) == "-0.0" and F.pow(-1.0, inf) == 1.0 and F.pow(0.5, inf) == 0.0
    assert F.pow(2.0, inf) == inf and F.pow(2.0, -inf) == 0.0 and F.pow(-inf, 3.0) == -inf and F.pow(-inf, -3.0) == 0
    assert F.pow(2.0, 1024.0) == inf and F.pow(2.0, -1074.0) == 5e-324 and F.pow(2.0, -1076.0) == 0.0
    assert F.pow(-2.0, 3.0) == -8.0 and F.pow(-2.0, -1.0) == -0.5 and F.pow(4.0, 0.5) == 2.0
    assert F.hypot(inf, nan) == inf and F.hypot(nan, -inf) == inf and math.isnan(F.hypot(nan, 1.0))
    assert F.hypot(3.0, 4.0) == 5.0 and F.hypot(1e308, 1e308) == math.hypot(1e308, 1e308)
    assert F.hypot(5e-324, 5e-324) == math.hypot(5e-324, 5e-324)
    assert F.atan2(0.0, -0.0) == math.pi and F.atan2(-0.0, -0.0) == -math.pi and str(F.atan2(-0.0, 0.0)) == "-0.0"
    assert F.atan2(inf, inf) == math.pi / 4 and F.atan2(inf, -inf) == 3 * math.pi / 4
    assert F.atan2(-inf, -inf) == -3 * math.pi / 4 and F.atan2(1.0, -inf) == math.pi and F.atan2(1.0, 0.0) == math.pi / 2


def test_complex_power_and_exp_match_cpython():
    """cexpi and cpow_int are the complex operations the adaptive preset's run time uses; below n = 101
    CPython computes z ** n without libm, so they agree bit for bit there; beyond, within n ulp of the phase."""
    import cmath

    rng = random.Random(5)
    for _ in range(2000):
        th = rng.uniform(-4.0, 4.0)
        z = cmath.exp(1j * th)
        w = F.cexpi(th)
        assert ulps(z.real, w.real) <= 1 and ulps(z.imag, w.imag) <= 1
        zi = 1.0 / w
        for n in (0, 1, 2, 7, 100):
            assert F.cpow_int(zi, n) == zi ** n
        for n in (101, 150):
            assert abs(F.cpow_int(zi, n) - zi ** n) <= 1e-12  # n ulp of the phase


def test_constants_are_declared_alike():
    """Every hexadecimal constant of bl_math.c is in fpmath.py and the other way round (one list per language),
    but for the thresholds and powers of two of Python's bit-free path of pow (the C tests the bits instead)."""
    hexfloat = r"-?0x[0-9a-fA-F]\.?[0-9a-fA-F]*p[-+]?\d+"
    c = {float.fromhex(h) for h in re.findall(hexfloat, (PLANTS / "bl_math.c").read_text())}
    py = {float.fromhex(h) for h in re.findall(hexfloat, Path(F.__file__).read_text())}
    python_only = {float.fromhex(h) for h in ("0x1.00001p31", "0x1.00001p-1", "0x1p-19", "0x1p-20")}
    assert c - py == set() and py - c == python_only, (sorted(c - py), sorted(py - c))


def _c_sources(*folders: str):
    for folder in folders:
        yield from sorted((ROOT / "native" / folder).rglob("*.[ch]"))


def test_no_model_calls_the_c_librarys_elementary_functions():
    """The models, their faces, the system engine, the core and its FMI faces call bl_sin & co., never
    libm's sin & co."""
    call = re.compile(r"(?<![\w.>])(" + "|".join(FORBIDDEN) + r")[fl]?\s*\(")
    found = []
    for path in _c_sources("models", "faces", "system", "core", "fmi2", "fmi3"):
        text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)  # comments may name them
        text = re.sub(r'"(\\.|[^"\\])*"', '""', text)  # and strings
        found += [f"{path.relative_to(ROOT)}: {m.group(0)}" for m in call.finditer(text)]
    assert not found, found


def test_native_binaries_import_no_elementary_function(built_fmus, tmp_path):
    """The linux64 binaries of the native FMUs import nothing of libm's transcendental functions (readelf)."""
    import zipfile

    if shutil.which("readelf") is None:
        pytest.skip("needs binutils' readelf")
    fmus = sorted((built_fmus / "native").glob("*.fmu"))
    assert fmus
    for fmu in fmus:
        with zipfile.ZipFile(fmu) as zf:
            names = [n for n in zf.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
            assert names, fmu
            data = zf.read(names[0])
        so = tmp_path / f"{fmu.stem}.so"
        so.write_bytes(data)
        out = subprocess.run(["readelf", "--dyn-syms", "-W", str(so)], capture_output=True, text=True,
                             check=True).stdout
        undefined = {p[7].split("@")[0] for p in (line.split() for line in out.splitlines())
                     if len(p) >= 8 and p[6] == "UND"}
        bad = {s for s in undefined if s.rstrip("fl") in FORBIDDEN or s in FORBIDDEN}
        assert not bad, (fmu.name, sorted(bad))
