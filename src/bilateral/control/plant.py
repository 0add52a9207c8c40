"""Motor models of the paper: eq. (1)-(4), (57), (62).

The continuous servo ``G(s) = K/(s(tau s + 1))`` (eq. 3 with J = tau/K,
B = 1/K) and its exact zero-order-hold discretisation

    G(z^-1) = z^-1 (b0 + b1 z^-1) / (1 + a1 z^-1 + a2 z^-2)        (eq. 4)

with p = exp(-T/tau):

    a1 = -(1 + p),  a2 = p,
    b0 = K (T - tau (1 - p)),  b1 = K (tau (1 - p) - p T).

The poles are z = 1 (the integrator) and z = p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bilateral.parameters.motor import PRINTED_MODELS

SAMPLE_PERIOD = 0.002
"""T of the simulation section (s)."""


def difference_response(a, b, v) -> list:
    """``y`` of eq. 4's difference equation ``y(k) = -a1 y(k-1) - a2 y(k-2) + b0 v(k-1) + b1 v(k-2)`` for the
    input sequence ``v``, from rest (plain floats, in this order: the bits the tests compare)."""
    y = [0.0] * len(v)
    for k in range(len(v)):
        acc = 0.0
        if k >= 1:
            acc += -a[1] * y[k - 1] + b[0] * v[k - 1]
        if k >= 2:
            acc += -a[2] * y[k - 2] + b[1] * v[k - 2]
        y[k] = acc
    return y


@dataclass(frozen=True)
class DiscreteModel:
    """``A(z^-1) y(k) = B(z^-1) u(k-1)`` (eq. 4/17), z^-1 coefficient arrays."""

    a: tuple[float, float, float]
    b: tuple[float, float]
    dt: float = SAMPLE_PERIOD
    name: str = ""

    @property
    def poles(self):
        """The roots of A in z (numpy array)."""
        from bilateral.control.polynomials import roots_in_z

        return roots_in_z(self.a)

    @property
    def zero(self) -> float:
        """The zero of B in z: -b1/b0."""
        return -self.b[1] / self.b[0]


SCAN_MIRROR = DiscreteModel(a=PRINTED_MODELS["scan_mirror"][0], b=PRINTED_MODELS["scan_mirror"][1],
                            name="scan mirror (eq. 57)")
"""The printed scan-mirror model, eq. (57).

The printed a1 = -1.607 is the rounding of -(1 + exp(-0.5)) = -1.60653; with
a2 = 0.6065 the rounding leaves the poles at z = 1.00127 and 0.60573, i.e.
one pole slightly *outside* the unit circle (the exact model has its
integrator pole at z = 1).  The printed model is kept as printed; parts that
would cancel that pole (Smith-style predictors) must use :func:`zoh_model`.
"""

DETECTOR = DiscreteModel(a=PRINTED_MODELS["detector"][0], b=PRINTED_MODELS["detector"][1],
                         name="imaging detector (eq. 62)")
"""The printed imaging-detector model, eq. (62); poles at z = 1 and 0.558."""


@dataclass(frozen=True)
class ServoParameters:
    """K/(s(tau s + 1)): velocity gain K (rad/s per unit torque) and time constant tau (s)."""

    K: float
    tau: float


def zoh_model(K: float, tau: float, dt: float = SAMPLE_PERIOD, name: str = "") -> DiscreteModel:
    """Exact ZOH discretisation of K/(s(tau s + 1)) at period ``dt`` (eq. 3 -> eq. 4)."""
    if K <= 0 or tau <= 0 or dt <= 0:
        raise ValueError("K, tau and dt must be > 0")
    # math's (the C library's) expm1, not fpmath's: these coefficients feed the H-infinity syntheses, whose
    # committed results (ssp/parameters) would move with the last bit; the run time gets them as data
    q = -math.expm1(-dt / tau)  # 1 - p
    p = 1.0 - q
    b0 = K * (dt - tau * q)
    b1 = K * (tau * q - p * dt)
    return DiscreteModel(a=(1.0, -(1.0 + p), p), b=(b0, b1), dt=dt, name=name)


def identify(model: DiscreteModel) -> ServoParameters:
    """K and tau from printed discrete coefficients.

    tau from the non-integrator pole: a2 = p = exp(-T/tau) (a0 normalised to 1);
    K from the sum of the numerator: b0 + b1 = K T (1 - p).
    Uses a2 rather than a1 because a1 is the more heavily rounded coefficient
    (see :data:`SCAN_MIRROR`).
    """
    a0, _, a2 = model.a
    p = a2 / a0
    if not 0.0 < p < 1.0:
        raise ValueError(f"a2/a0 = {p} is not a stable real pole in (0, 1)")
    tau = -model.dt / math.log(p)
    K = (model.b[0] + model.b[1]) / a0 / (model.dt * (1.0 - p))
    return ServoParameters(K=K, tau=tau)
