"""The noise generator of docs/noise.md: Python (bilateral.plants.noise) == C (native/models/plants/noise.c)
bit for bit, published reference values, state save/restore, and the statistics of the deviates."""

import ctypes
import json
import math
import random
from pathlib import Path

import pytest
from native_host import compile_library

from bilateral.plants import noise as N
from bilateral.plants.noise import GaussianNoise

PLANTS = Path(__file__).resolve().parents[1] / "native" / "models" / "plants"
SEEDS = (0, 1, 2, 1001, 1002, 2**31 - 1, 2**63, 2**64 - 1)


class Noise(ctypes.Structure):  # bln_Noise
    _fields_ = [("s", ctypes.c_uint64 * 4), ("std", ctypes.c_double), ("spare", ctypes.c_double),
                ("has_spare", ctypes.c_uint32), ("reserved", ctypes.c_uint32)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    L = compile_library([PLANTS / "noise.c"], tmp_path_factory.mktemp("noise") / "libnoise.so")
    P = ctypes.POINTER(Noise)
    L.bln_seed.argtypes = [P, ctypes.c_uint64, ctypes.c_double]
    L.bln_seed.restype = None
    for name, res in (("bln_next_u64", ctypes.c_uint64), ("bln_uniform", ctypes.c_double),
                      ("bln_standard_normal", ctypes.c_double), ("bln_sample", ctypes.c_double)):
        getattr(L, name).argtypes = [P]
        getattr(L, name).restype = res
    L.bln_log.argtypes = [ctypes.c_double]
    L.bln_log.restype = ctypes.c_double
    L.bln_splitmix64.argtypes = [ctypes.POINTER(ctypes.c_uint64)]
    L.bln_splitmix64.restype = ctypes.c_uint64
    return L


def c_stream(lib, seed, std=1.0):
    g = Noise()
    lib.bln_seed(ctypes.byref(g), seed, std)
    return g


def test_splitmix64_and_xoshiro_match_the_published_generators(lib):
    # SplitMix64 from 0 (Steele, Lea & Flood 2014; Vigna's splitmix64.c)
    x, outs = 0, []
    for _ in range(3):
        x, z = N.splitmix64(x)
        outs.append(z)
    assert outs == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]
    cx = ctypes.c_uint64(0)
    assert [lib.bln_splitmix64(ctypes.byref(cx)) for _ in range(3)] == outs
    # xoshiro256** from the state (1, 2, 3, 4): rotl(2 * 5, 7) * 9 = 11520 first
    g = GaussianNoise()
    g._s0, g._s1, g._s2, g._s3 = 1, 2, 3, 4
    assert [g.next_u64() for _ in range(2)] == [11520, 0]
    c = Noise()
    c.s[:] = [1, 2, 3, 4]
    assert [lib.bln_next_u64(ctypes.byref(c)) for _ in range(2)] == [11520, 0]


@pytest.mark.parametrize("seed", SEEDS)
def test_c_stream_equals_python_stream_bit_for_bit(lib, seed):
    py, c = GaussianNoise(1.0, seed), c_stream(lib, seed)
    assert N.seed_state(seed) == [py._s0, py._s1, py._s2, py._s3] == list(c.s)
    assert [py.next_u64() for _ in range(50)] == [lib.bln_next_u64(ctypes.byref(c)) for _ in range(50)]
    assert [py.uniform() for _ in range(50)] == [lib.bln_uniform(ctypes.byref(c)) for _ in range(50)]
    n = 4001  # odd: ends on the first half of a polar pair
    a = [py.standard_normal() for _ in range(n)]
    b = [lib.bln_standard_normal(ctypes.byref(c)) for _ in range(n)]
    assert a == b
    assert py._spare == c.spare and c.has_spare == 1


@pytest.mark.parametrize("std", (0.01, 1e-300, 3.5))
def test_scaled_samples_bit_for_bit(lib, std):
    py, c = GaussianNoise(std, 7), c_stream(lib, 7, std)
    assert [py.sample() for _ in range(1000)] == [lib.bln_sample(ctypes.byref(c)) for _ in range(1000)]


def test_log_is_the_same_in_c_and_python_and_within_one_ulp_of_libm(lib):
    rng = random.Random(12)
    xs = [rng.random() for _ in range(20000)] + [rng.uniform(0.7, 1.42) for _ in range(20000)]
    xs += [math.ldexp(rng.random() + 0.5, rng.randint(-1074, 1023)) for _ in range(20000)]
    xs += [2.0**-104, 2.0**-52, 1.0 - 2.0**-53, 1.0, 1.0 + 2.0**-52, 0.5, 2.0, 5e-324, 1.7976931348623157e308]
    for x in xs:
        if x == 0.0:
            continue
        a = N.log(x)
        assert a == lib.bln_log(x), x
        ref = math.log(x)
        assert abs(a - ref) <= math.ulp(ref), x
    assert N.log(1.0) == 0.0 and N.log(0.0) == -math.inf and math.isnan(N.log(-1.0)) and N.log(math.inf) == math.inf
    assert lib.bln_log(0.0) == -math.inf and math.isnan(lib.bln_log(-1.0)) and lib.bln_log(math.inf) == math.inf


def test_zero_std_draws_nothing(lib):
    g = GaussianNoise(0.0, 5)
    before = g.get_state()
    assert [g.sample() for _ in range(10)] == [0.0] * 10
    assert g.get_state() == before
    c = c_stream(lib, 5, 0.0)
    words = list(c.s)
    assert [lib.bln_sample(ctypes.byref(c)) for _ in range(10)] == [0.0] * 10
    assert list(c.s) == words


@pytest.mark.parametrize("cut", (0, 1, 2, 7))
def test_state_round_trip_resumes_exactly(cut):
    g = GaussianNoise(0.01, 42)
    for _ in range(cut):
        g.sample()
    saved = json.loads(json.dumps(g.get_state()))  # the pythonfmu face stores it as JSON
    ahead = [g.sample() for _ in range(25)]
    h = GaussianNoise(0.01, 999)
    h.set_state(saved)
    assert [h.sample() for _ in range(25)] == ahead


def test_bad_seed_std_and_state_are_refused():
    for seed in (-1, 2**64, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            GaussianNoise(0.01, seed)
    for std in (-0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match="std"):
            GaussianNoise(std, 1)
    with pytest.raises(ValueError, match="not all zero"):
        GaussianNoise(0.01, 1).set_state({"xoshiro256**": [0, 0, 0, 0], "spare": None})


def test_statistics_of_1e5_deviates():
    n = 100_000
    g = GaussianNoise(1.0, 1001)
    x = [g.standard_normal() for _ in range(n)]
    mean = math.fsum(x) / n
    var = math.fsum((v - mean) ** 2 for v in x) / (n - 1)
    assert abs(mean) < 5.0 / math.sqrt(n)
    assert abs(var - 1.0) < 5.0 * math.sqrt(2.0 / n)
    # shape: the fractions inside 1, 2 and 3 sigma, each within 5 binomial standard errors
    for k, p in ((1, 0.6826894921370859), (2, 0.9544997361036416), (3, 0.9973002039367398)):
        frac = sum(abs(v) < k for v in x) / n
        assert abs(frac - p) < 5.0 * math.sqrt(p * (1 - p) / n), k
    # whiteness (lag 1, including across the two halves of a polar pair) and neighbour streams
    lag1 = math.fsum((x[i] - mean) * (x[i + 1] - mean) for i in range(n - 1)) / ((n - 1) * var)
    assert abs(lag1) < 5.0 / math.sqrt(n)
    h = GaussianNoise(1.0, 1002)
    y = [h.standard_normal() for _ in range(n)]
    cross = math.fsum(a * b for a, b in zip(x, y)) / n
    assert abs(cross) < 5.0 / math.sqrt(n)
