"""Transport delay y(t) = u(t - D) on a sampled signal."""

from __future__ import annotations

import math
from collections import deque



def delay_samples(delay: float, step: float, tol: float = 1e-9) -> int:
    """The delay ``D`` as a whole number of steps ``h``; refuses a fractional one.

    A delay that is not a multiple of the step would have to be rounded or
    interpolated; rounding silently changes the loop delay the predictor must
    match, so it is refused instead.
    """
    # 0 passes straight through here; the TransportDelay FMU's D (bilateral.parameters.delay) must
    # be > 0 because the FMU declares no direct feedthrough
    if not (math.isfinite(delay) and math.isfinite(step)):
        raise ValueError("delay and step must be finite")
    if delay < 0.0:
        raise ValueError(f"delay must be >= 0, got {delay}")
    if step <= 0.0:
        raise ValueError(f"step must be > 0, got {step}")
    n = round(delay / step)
    if abs(n * step - delay) > tol * max(1.0, delay):
        raise ValueError(f"delay {delay} s is not a multiple of the step {step} s")
    return int(n)


class TransportDelay:
    """A FIFO of ``n = delay/step`` samples: ``step(u(k))`` returns ``u(k - n)``.

    Before ``n`` samples have entered, the output is ``initial``.  With n = 0
    the input passes straight through.
    """

    def __init__(self, delay: float = 0.02, step: float = 0.002, initial: float = 0.0):
        self.n = delay_samples(delay, step)
        self.initial = float(initial)
        self._buf: deque[float] = deque([self.initial] * self.n, maxlen=self.n or None)

    def step(self, u: float) -> float:
        if self.n == 0:
            return u
        out = self._buf[0]
        self._buf.append(u)  # maxlen drops the oldest
        return out

    def peek(self) -> float:
        """The sample that the next ``step`` will return (for n > 0)."""
        return self._buf[0] if self.n else math.nan

    def get_state(self) -> list[float]:
        return list(self._buf)

    def set_state(self, state) -> None:
        if len(state) != self.n:
            raise ValueError(f"delay state has {self.n} entries, got {len(state)}")
        self._buf = deque((float(x) for x in state), maxlen=self.n or None)
