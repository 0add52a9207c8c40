"""Seeded white measurement noise, the same numbers in Python and in C (docs/noise.md).

The generator is specified bit for bit so that the pythonfmu and the native
MotorPlant FMUs draw identical noise on every platform:

- seeding: the four 64-bit words of the state are four successive SplitMix64
  outputs started from ``x = seed``;
- stream: xoshiro256** (period 2^256 - 1);
- uniform: ``(next >> 11) * 2**-53``, a double in [0, 1);
- Gaussian: Marsaglia's polar method, each accepted pair returned as two
  successive deviates, with :func:`log` (below: only +, -, *, / and frexp)
  and ``math.sqrt`` (correctly rounded IEEE 754), so no libm function whose
  last bit may differ between platforms is involved.

The C twin is native/models/plants/noise.c.
"""

from __future__ import annotations

import math

MASK64 = (1 << 64) - 1
GOLDEN_GAMMA = 0x9E3779B97F4A7C15
TWO_M53 = 2.0 ** -53

# fdlibm's e_log.c: log(1 + f) = f - hfsq + s (hfsq + R(z)), s = f / (2 + f), z = s^2
_LN2_HI = float.fromhex("0x1.62e42fee00000p-1")
_LN2_LO = float.fromhex("0x1.a39ef35793c76p-33")
_LG1 = float.fromhex("0x1.5555555555593p-1")
_LG2 = float.fromhex("0x1.999999997fa04p-2")
_LG3 = float.fromhex("0x1.2492494229359p-2")
_LG4 = float.fromhex("0x1.c71c51d8e78afp-3")
_LG5 = float.fromhex("0x1.7466496cb03dep-3")
_LG6 = float.fromhex("0x1.39a09d078c69fp-3")
_LG7 = float.fromhex("0x1.2f112df3e5244p-3")
_SQRT_HALF = float.fromhex("0x1.6a09e667f3bcdp-1")


def splitmix64(x: int) -> tuple[int, int]:
    """One SplitMix64 step: ``(new counter, output)``."""
    x = (x + GOLDEN_GAMMA) & MASK64
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return x, z ^ (z >> 31)


def seed_state(seed: int) -> list[int]:
    """The xoshiro256** state of stream ``seed``: four SplitMix64 outputs from ``seed``."""
    x, s = seed, []
    for _ in range(4):
        x, z = splitmix64(x)
        s.append(z)
    return s


def log(x: float) -> float:
    """Natural logarithm of a finite ``x > 0`` from +, -, *, / and frexp only (< 1 ulp).

    fdlibm's argument reduction ``x = 2^e (1 + f)``, ``1 + f`` in [sqrt(1/2), sqrt(2)),
    and its minimax polynomial; every operation is exact or correctly rounded IEEE
    arithmetic, so the result has the same bits wherever it runs.

    .. math:: \\log x = e \\ln 2 + f - \\tfrac{f^2}{2} + s\\,(\\tfrac{f^2}{2} + R(s^2)),
              \\quad s = \\frac{f}{2 + f}
    """
    if not x > 0.0 or x == math.inf:
        return -math.inf if x == 0.0 else (x if x > 0.0 else math.nan)
    m, e = math.frexp(x)
    if m < _SQRT_HALF:
        m = m * 2.0
        e = e - 1
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    r = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7))) + w * (_LG2 + w * (_LG4 + w * _LG6))
    hfsq = 0.5 * f * f
    dk = float(e)
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)


class GaussianNoise:
    """Zero-mean white Gaussian noise of standard deviation ``std`` from stream ``seed``.

    ``std == 0`` returns exact zeros and draws nothing, so a noise-free run is
    bit-for-bit independent of the seed.  The state is a JSON-able dict.
    """

    __slots__ = ("std", "seed", "_s0", "_s1", "_s2", "_s3", "_spare")

    def __init__(self, std: float = 0.0, seed: int = 0):
        std = float(std)
        if not math.isfinite(std) or std < 0.0:
            raise ValueError(f"noise std must be finite and >= 0, got {std}")
        if isinstance(seed, bool) or int(seed) != seed or not 0 <= seed <= MASK64:
            raise ValueError(f"noise seed must be an integer in [0, 2**64), got {seed!r}")
        self.std = std
        self.seed = int(seed)
        self._s0, self._s1, self._s2, self._s3 = seed_state(self.seed)
        self._spare = None

    def next_u64(self) -> int:
        """The next xoshiro256** output."""
        s0, s1, s2, s3 = self._s0, self._s1, self._s2, self._s3
        r = (s1 * 5) & MASK64
        r = ((((r << 7) | (r >> 57)) & MASK64) * 9) & MASK64
        t = (s1 << 17) & MASK64
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        self._s0, self._s1, self._s2, self._s3 = s0, s1, s2, ((s3 << 45) | (s3 >> 19)) & MASK64
        return r

    def uniform(self) -> float:
        """A double in [0, 1) from the top 53 bits of the next output."""
        return (self.next_u64() >> 11) * TWO_M53

    def standard_normal(self) -> float:
        """The next N(0, 1) deviate (polar method, pairs returned in order)."""
        spare = self._spare
        if spare is not None:
            self._spare = None
            return spare
        s0, s1, s2, s3 = self._s0, self._s1, self._s2, self._s3
        while True:
            # next_u64() and uniform() twice, inlined (this is the plant's hot path)
            r = (s1 * 5) & MASK64
            r = ((((r << 7) | (r >> 57)) & MASK64) * 9) & MASK64
            t = (s1 << 17) & MASK64
            s2 ^= s0
            s3 ^= s1
            s1 ^= s2
            s0 ^= s3
            s2 ^= t
            s3 = ((s3 << 45) | (s3 >> 19)) & MASK64
            u = 2.0 * ((r >> 11) * TWO_M53) - 1.0
            r = (s1 * 5) & MASK64
            r = ((((r << 7) | (r >> 57)) & MASK64) * 9) & MASK64
            t = (s1 << 17) & MASK64
            s2 ^= s0
            s3 ^= s1
            s1 ^= s2
            s0 ^= s3
            s2 ^= t
            s3 = ((s3 << 45) | (s3 >> 19)) & MASK64
            v = 2.0 * ((r >> 11) * TWO_M53) - 1.0
            s = u * u + v * v
            if s < 1.0 and s > 0.0:
                break
        self._s0, self._s1, self._s2, self._s3 = s0, s1, s2, s3
        f = math.sqrt(-2.0 * log(s) / s)
        self._spare = v * f
        return u * f

    def sample(self) -> float:
        if self.std == 0.0:
            return 0.0
        return self.std * self.standard_normal()

    def get_state(self) -> dict:
        return {"xoshiro256**": [self._s0, self._s1, self._s2, self._s3], "spare": self._spare}

    def set_state(self, state: dict) -> None:
        s = [int(x) for x in state["xoshiro256**"]]
        if len(s) != 4 or not all(0 <= x <= MASK64 for x in s) or not any(s):
            raise ValueError("noise state: xoshiro256** needs four 64-bit words, not all zero")
        spare = state["spare"]
        self._s0, self._s1, self._s2, self._s3 = s
        self._spare = None if spare is None else float(spare)
