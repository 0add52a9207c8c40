"""A causal SISO IIR filter ``B(z^-1)/A(z^-1)`` stepped one sample at a time.

Plain Python floats on purpose: for filters of order <= ~10 a Python loop is
several times faster per sample than small numpy operations, and the per-step
cost is what the FMUs pay.  Realised as direct form II transposed, whose state
is a flat list of floats (easy to save and restore for FMI get/setFMUstate).
"""

from __future__ import annotations

import math
from typing import Sequence


class Filter:
    """``y(k) = B(z^-1)/A(z^-1) u(k)`` with ``A[0] != 0`` (normalised to 1).

    ``num``/``den`` are z^-1 coefficient arrays (ascending powers).
    """

    __slots__ = ("b", "a", "z", "_n")

    def __init__(self, num: Sequence[float], den: Sequence[float]):
        num = [float(x) for x in num]
        den = [float(x) for x in den]
        if not den or den[0] == 0.0:
            raise ValueError("denominator must start with a non-zero coefficient")
        if not all(math.isfinite(x) for x in num + den):
            raise ValueError("filter coefficients must be finite")
        n = max(len(num), len(den))
        num += [0.0] * (n - len(num))
        den += [0.0] * (n - len(den))
        a0 = den[0]
        self.b = [x / a0 for x in num]
        self.a = [x / a0 for x in den]
        self._n = n - 1
        self.z = [0.0] * self._n

    @property
    def strictly_proper(self) -> bool:
        """True when the output does not depend on the current input (b0 == 0)."""
        return self.b[0] == 0.0

    def step(self, u: float) -> float:
        """Feed one input sample, return the output sample."""
        b, a, z = self.b, self.a, self.z
        n = self._n
        if n == 0:
            return b[0] * u
        y = b[0] * u + z[0]
        for i in range(n - 1):
            z[i] = z[i + 1] + b[i + 1] * u - a[i + 1] * y
        z[n - 1] = b[n] * u - a[n] * y
        return y

    def peek(self) -> float:
        """The output the next ``step(u)`` would give for ``u = 0``.

        For a strictly proper filter this *is* the next output, whatever u.
        """
        return self.z[0] if self._n else 0.0

    def reset(self) -> None:
        self.z = [0.0] * self._n

    def get_state(self) -> list[float]:
        return list(self.z)

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != self._n:
            raise ValueError(f"filter state has {self._n} entries, got {len(state)}")
        self.z = [float(x) for x in state]


class SharedDenominatorFilter:
    """``y(k) = (B1 u1 + B2 u2)/A`` for two inputs sharing one denominator, in one DF-II-T state.

    ``B2[0]`` must be 0, so the output at k depends on ``u2`` only up to k-1:
    :meth:`output` takes ``u1(k)`` and returns ``y(k)``; :meth:`advance`
    takes ``u2(k)`` afterwards and moves the state on.  One state vector
    instead of two filters halves the work (the RDOB's Q and K S share the
    loop's characteristic polynomial).
    """

    __slots__ = ("b1", "b2", "a", "z", "_n", "_u1", "_y")

    def __init__(self, num1: Sequence[float], num2: Sequence[float], den: Sequence[float]):
        n = max(len(num1), len(num2), len(den))
        pad = lambda c: [float(x) for x in c] + [0.0] * (n - len(c))  # noqa: E731
        num1, num2, den = pad(num1), pad(num2), pad(den)
        if den[0] == 0.0:
            raise ValueError("denominator must start with a non-zero coefficient")
        if num2[0] != 0.0:
            raise ValueError("the second input must not feed through (num2[0] == 0)")
        a0 = den[0]
        self.b1 = [x / a0 for x in num1]
        self.b2 = [x / a0 for x in num2]
        self.a = [x / a0 for x in den]
        self._n = n - 1
        self.z = [0.0] * self._n
        self._u1 = self._y = 0.0

    def output(self, u1: float) -> float:
        self._u1 = u1
        self._y = y = self.b1[0] * u1 + (self.z[0] if self._n else 0.0)
        return y

    def advance(self, u2: float) -> None:
        b1, b2, a, z, n = self.b1, self.b2, self.a, self.z, self._n
        u1, y = self._u1, self._y
        for i in range(n - 1):
            z[i] = z[i + 1] + b1[i + 1] * u1 + b2[i + 1] * u2 - a[i + 1] * y
        if n:
            z[n - 1] = b1[n] * u1 + b2[n] * u2 - a[n] * y

    def reset(self) -> None:
        self.z = [0.0] * self._n
        self._u1 = self._y = 0.0

    def get_state(self) -> list[float]:
        return self.z + [self._u1, self._y]

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != self._n + 2:
            raise ValueError(f"filter state has {self._n + 2} entries, got {len(state)}")
        self.z = [float(x) for x in state[: self._n]]
        self._u1, self._y = float(state[self._n]), float(state[self._n + 1])
