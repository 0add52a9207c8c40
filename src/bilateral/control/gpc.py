"""GPC j-step output prediction on the CARIMA model, eq. (17)-(25).

CARIMA (eq. 17, C = 1):  A(z^-1) y(k) = B(z^-1) u(k-1) + xi(k)/Delta.
Diophantine (eq. 18):    1 = E_j(z^-1) A(z^-1) Delta + z^-j F_j(z^-1),
                         deg E_j = j - 1, deg F_j = deg A = 2.
Prediction (eq. 21-22):  y^(k+j) = F_j y(k) + G_j Delta u(k+j-1),  G_j = E_j B (eq. 20).

Time convention used here (the paper writes its equations at the time k of
the newest measurement).  The controller runs at "now" = k; the newest
position measurement it has is d samples old, y_m(k) = y(k - d).  With
m = k - d:

    y^(now)   = F_d     y(m) + sum_{i=0..d}   G_d[i]     Delta u(now-1-i)
    y^(now+1) = F_{d+1} y(m) + sum_{i=1..d+1} G_{d+1}[i] Delta u(now-i)  +  g0 Delta u(now)

so the prediction of "now" uses only increments that were already applied and
for "now + 1" the only unknown is Delta u(now), with coefficient g0 = b0.
The prediction horizon is therefore tied to the delay, j = d (the paper:
"it is necessary to predict the same number of steps", j = 10); a horizon
other than the delay would either leave Delta u(now) out of the predicted
surface (j < d) or make the surface itself depend on it (j > d), and the
control law (39) would not be defined.

Exact-prediction property: with the model equal to the plant, no noise and
no disturbance, and zero initial conditions, y^(now) equals the true y(now)
up to rounding (tested to 1e-9).
"""

from __future__ import annotations

from operator import mul
from typing import Sequence

import numpy as np

from bilateral.control.polynomials import DELTA, polymul


def diophantine(a: Sequence[float], j: int) -> tuple[np.ndarray, np.ndarray]:
    """``(E_j, F_j)`` with ``1 = E_j A Delta + z^-j F_j`` (eq. 18).

    E_j is the first j terms of the power series of 1/(A Delta); F_j has
    len(A) coefficients.  For j = 0, E is empty and F = [1, 0, ...].
    """
    if j < 0:
        raise ValueError("prediction horizon must be >= 0")
    a_tilde = polymul(a, DELTA)
    a_tilde = a_tilde / a_tilde[0]
    scale = 1.0 / float(np.asarray(a, float)[0])
    n = a_tilde.size - 1  # = deg A + 1
    # long division of 1 by A~: remainder r starts as 1
    r = np.zeros(j + n)
    r[0] = 1.0
    e = np.zeros(j)
    for i in range(j):
        e[i] = r[i]
        r[i : i + n + 1] -= e[i] * a_tilde
    f = r[j : j + n].copy()
    return e * scale, f


def step_response_coefficients(a, b, j: int) -> np.ndarray:
    """g_0 .. g_{j-1}: the leading coefficients of every G_i, i >= j (the step response of B/(A Delta))."""
    e, _ = diophantine(a, j)
    return polymul(e, b)[:j]


def prediction_polynomials(a, b, j: int) -> tuple[np.ndarray, np.ndarray]:
    """``(F_j, G_j)`` of eq. (22): ``y^(k+j) = F_j y(k) + G_j Delta u(k+j-1)``."""
    e, f = diophantine(a, j)
    g = polymul(e, b) if j > 0 else np.zeros(0)
    return f, g


def prediction_matrix(a, b, j: int) -> np.ndarray:
    """The lower-triangular Toeplitz matrix G of eq. (25) (j x j), entries g_0..g_{j-1}."""
    g = step_response_coefficients(a, b, j)
    m = np.zeros((j, j))
    for r in range(j):
        m[r, : r + 1] = g[r::-1]
    return m


class DelayPredictor:
    """Predicts y(now) and the free response of y(now+1) from a measurement ``delay`` samples old.

    Per sample: ``push_measurement(y_m)`` then read :meth:`predict`, then
    ``push_increment(du)`` with the increment actually applied (the nominal
    controller output u_f, see :mod:`bilateral.control.nsmp`).  Plain floats;
    the measurement and increment histories live in one list
    ``[y(m), y(m-1), y(m-2), du(now-1), ..., du(now-1-d)]`` so that each
    prediction is a single dot product.
    """

    def __init__(self, a: Sequence[float], b: Sequence[float], delay: int):
        if delay < 0 or int(delay) != delay:
            raise ValueError(f"delay must be a whole number of samples >= 0, got {delay}")
        self.delay = d = int(delay)
        f_now, g_now = prediction_polynomials(a, b, d)
        f_next, g_next = prediction_polynomials(a, b, d + 1)
        self.n_y = len(f_now)
        g_now = list(g_now) + [0.0] * (d + 1 - len(g_now))
        # coefficients over the history list
        self.c_now = [float(x) for x in list(f_now) + g_now]
        self.c_next = [float(x) for x in list(f_next) + list(g_next[1:])]
        self.g0 = float(g_next[0])
        self.hist = [0.0] * (self.n_y + d + 1)

    def push_measurement(self, y_m: float) -> None:
        h = self.hist
        del h[self.n_y - 1]
        h.insert(0, y_m)

    def predict(self) -> tuple[float, float]:
        """``(y^(now), free response of y^(now+1))``; y^(now+1) = free + g0 du(now)."""
        h = self.hist
        return sum(map(mul, self.c_now, h)), sum(map(mul, self.c_next, h))

    def push_increment(self, du: float) -> None:
        h = self.hist
        h.pop()
        h.insert(self.n_y, du)

    def get_state(self) -> list[float]:
        return list(self.hist)

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != len(self.hist):
            raise ValueError(f"predictor state has {len(self.hist)} entries, got {len(state)}")
        self.hist = [float(x) for x in state]


class OneStepModel:
    """The no-prediction baseline (NMRL, eq. 61): the delayed measurement is taken as current.

    y^(now) = y_m(now);  y^(now+1) = -a1 y_m(now) - a2 y_m(now-1) + b0 u(now) + b1 u(now-1)
    (eq. 4, a0 normalised), written as free response + b0 du(now) with
    free = -a1 y_m - a2 y_m(now-1) + (b0 + b1) u(now-1).  Same interface as
    :class:`DelayPredictor`.
    """

    def __init__(self, a: Sequence[float], b: Sequence[float]):
        a0 = float(a[0])
        self.a1, self.a2 = float(a[1]) / a0, float(a[2]) / a0
        self.b0, self.b1 = float(b[0]) / a0, float(b[1]) / a0
        self.g0 = self.b0
        self.delay = 0
        self.y_hist = [0.0, 0.0]
        self.u_prev = 0.0

    def push_measurement(self, y_m: float) -> None:
        self.y_hist = [y_m, self.y_hist[0]]

    def predict(self) -> tuple[float, float]:
        y0, y1 = self.y_hist
        return y0, -self.a1 * y0 - self.a2 * y1 + (self.b0 + self.b1) * self.u_prev

    def push_increment(self, du: float) -> None:
        self.u_prev += du

    def get_state(self) -> list[float]:
        return self.y_hist + [self.u_prev]

    def set_state(self, state: Sequence[float]) -> None:
        self.y_hist = [float(state[0]), float(state[1])]
        self.u_prev = float(state[2])
