"""Reference and disturbance signals."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bilateral.parameters.signal import SIGNAL
from bilateral.plants import fpmath

CHECK_NAMES = {n: f"signal {n}" for n in SIGNAL.names}
"""How a refusal names a field (``signal frequency = -1.0 must be >= 0``)."""

KINDS = SIGNAL["kind"].items


@dataclass
class Signal:
    """``value(t)`` of one of the standard test signals.

    - constant: ``offset``
    - step: ``offset`` before ``start_time``, ``offset + amplitude`` from it on
    - sine: ``offset + amplitude sin(2 pi frequency (t - start_time) + phase)`` for t >= start_time, else offset
    - ramp: ``offset + amplitude (t - start_time)`` for t >= start_time (amplitude = slope, units/s)
    """

    kind: str = "constant"
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    offset: float = 0.0
    start_time: float = 0.0

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """ValueError naming the first field outside its declared range (:data:`bilateral.parameters.signal.SIGNAL`)."""
        SIGNAL.check(self, CHECK_NAMES)

    def value(self, t: float) -> float:
        k = self.kind
        if k == "constant":
            return self.offset
        # a small tolerance so a step placed on a sample instant switches at that sample
        if t < self.start_time - 1e-12:
            return self.offset
        if k == "step":
            return self.offset + self.amplitude
        tau = t - self.start_time
        if k == "sine":
            return self.offset + self.amplitude * fpmath.sin(2.0 * math.pi * self.frequency * tau + self.phase)
        return self.offset + self.amplitude * tau
