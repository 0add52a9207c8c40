"""Disturbance signals beyond the standard ones (:class:`bilateral.plants.signals.Signal`): a linear chirp,
a sine whose frequency jumps, band-limited random noise.  Each has ``value(t)`` like ``Signal`` (the closed-loop
simulator calls nothing else); used by the adaptive mode's benches (:mod:`bilateral.sim.bench`, docs/adaptive.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from bilateral.plants import fpmath


@dataclass(frozen=True)
class Chirp:
    """``amplitude sin(2 pi (f0 t + (f1 - f0) t^2 / (2 duration)))``: frequency f0 -> f1 linearly over ``duration``
    (held at f1 afterwards)."""

    amplitude: float = 0.1
    f0: float = 2.0
    f1: float = 10.0
    duration: float = 10.0
    phase: float = 0.0

    def frequency(self, t: float) -> float:
        return self.f0 + (self.f1 - self.f0) * min(t, self.duration) / self.duration

    def value(self, t: float) -> float:
        T = self.duration
        if t <= T:
            ph = self.f0 * t + (self.f1 - self.f0) * t * t / (2 * T)
        else:
            ph = self.f0 * T + (self.f1 - self.f0) * T / 2 + self.f1 * (t - T)
        return self.amplitude * fpmath.sin(2 * math.pi * ph + self.phase)


@dataclass(frozen=True)
class FrequencyStep:
    """A sine of ``amplitude`` at ``f_before`` that jumps to ``f_after`` at ``t_step`` (continuous phase)."""

    amplitude: float = 0.1
    f_before: float = 2.5
    f_after: float = 12.0
    t_step: float = 5.0

    def frequency(self, t: float) -> float:
        return self.f_before if t < self.t_step else self.f_after

    def value(self, t: float) -> float:
        if t < self.t_step:
            ph = self.f_before * t
        else:
            ph = self.f_before * self.t_step + self.f_after * (t - self.t_step)
        return self.amplitude * fpmath.sin(2 * math.pi * ph)


@dataclass(frozen=True)
class BandLimitedNoise:
    """Gaussian white noise through a 4th-order Butterworth band-pass [f_low, f_high] (scipy), scaled to ``rms``
    over the run; sampled at ``dt`` (value(t) holds the sample of floor(t/dt)).  Seeded: the same every run."""

    rms: float = 0.1 / math.sqrt(2.0)  # the power of a sine of amplitude 0.1
    f_low: float = 1.0
    f_high: float = 20.0
    seed: int = 7
    duration: float = 10.0
    dt: float = 0.002
    _samples: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self):
        import numpy as np
        from scipy.signal import butter, sosfilt

        n = int(round(self.duration / self.dt)) + 2
        rng = np.random.default_rng(self.seed)
        sos = butter(4, [self.f_low, self.f_high], btype="bandpass", fs=1.0 / self.dt, output="sos")
        x = sosfilt(sos, rng.standard_normal(n + 2000))[2000:]  # filter transient dropped
        x *= self.rms / np.sqrt(np.mean(x ** 2))
        object.__setattr__(self, "_samples", tuple(float(v) for v in x))

    def value(self, t: float) -> float:
        k = int(math.floor(t / self.dt + 1e-9))
        return self._samples[min(max(k, 0), len(self._samples) - 1)]


@dataclass(frozen=True)
class AmplitudeStep:
    """A sine at ``frequency`` whose amplitude steps from ``a_before`` to ``a_after`` at ``t_step``."""

    a_before: float = 0.05
    a_after: float = 0.15
    frequency: float = 6.0
    t_step: float = 5.0

    def lines(self) -> tuple:
        return (self.frequency,)

    def value(self, t: float) -> float:
        a = self.a_before if t < self.t_step else self.a_after
        return a * fpmath.sin(2 * math.pi * self.frequency * t)


@dataclass(frozen=True)
class Periodic:
    """A periodic wave of ``amplitude`` (peak) at ``frequency``: ``square`` (odd harmonics, 1/n), ``triangle``
    (odd, 1/n^2) or ``sawtooth`` (every harmonic, 1/n); phase 0 at t = 0, as ``sin``."""

    shape: str = "square"
    amplitude: float = 0.1
    frequency: float = 6.0

    def __post_init__(self):
        if self.shape not in ("square", "triangle", "sawtooth"):
            raise ValueError(f"shape must be square, triangle or sawtooth, got {self.shape!r}")

    def lines(self, up_to: int = 5) -> tuple:
        """The frequencies of its harmonics up to the ``up_to``-th."""
        step = 1 if self.shape == "sawtooth" else 2
        return tuple(self.frequency * n for n in range(1, up_to + 1, step))

    def value(self, t: float) -> float:
        x = (self.frequency * t) % 1.0  # the phase in periods
        if self.shape == "square":
            w = 1.0 if x < 0.5 else -1.0
        elif self.shape == "triangle":
            w = 4.0 * x if x < 0.25 else 2.0 - 4.0 * x if x < 0.75 else 4.0 * x - 4.0
        else:
            w = 2.0 * x if x < 0.5 else 2.0 * x - 2.0
        return self.amplitude * w


@dataclass(frozen=True)
class Sum:
    """The sum of several disturbances (``value(t)`` each): lines, a load torque, a wave."""

    parts: tuple = ()

    def value(self, t: float) -> float:
        return sum(p.value(t) for p in self.parts)


def known_content(d) -> tuple:
    """``(frequencies, has_dc)``: the fixed lines (Hz; a wave's harmonics up to the 5th) and whether a constant
    is part of disturbance ``d``: what the multi-line lqg-oracle is told.  A chirp, a frequency step or random
    noise has no fixed line."""
    if isinstance(d, Sum):
        parts = [known_content(p) for p in d.parts]
        return tuple(f for fs, _ in parts for f in fs), any(dc for _, dc in parts)
    if hasattr(d, "lines"):
        return tuple(d.lines()), False
    kind = getattr(d, "kind", None)
    if kind == "sine":
        return ((d.frequency,) if d.amplitude else ()), d.offset != 0.0
    if kind == "constant":
        return (), d.offset != 0.0
    return (), False
