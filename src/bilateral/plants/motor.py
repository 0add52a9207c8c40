"""The servo motor of eq. (1)-(3): J th'' = -B th' + u + d + Delta(th, t).

Parameterised as the transfer function K/(s(tau s + 1)) from torque input to
angle, i.e. J = tau/K and B = 1/K (normalised torque units).

Two models:

- ``continuous``: the ODE, integrated **exactly** over any step h for the
  linear part with the input held (zero-order hold), so one step of h equals
  the exact ZOH discretisation (eq. 4) at that h.  With the optional
  nonlinear torques (Coulomb friction, mass imbalance) an exponential
  integrator (ETD-RK2: the linear part exact, the nonlinear torque linearly
  interpolated over sub-steps of at most ``max_substep``) is used instead.
- ``printed-discrete``: the paper's difference equation with the printed
  coefficients, y(k+1) = -a1 y(k) - a2 y(k-1) + b0 v(k) + b1 v(k-1), v = u + d.
  Only valid at its own sample period ``dt``.
"""

from __future__ import annotations

import math
from typing import Sequence

from bilateral.parameters.motor import MOTOR
from bilateral.plants import fpmath

MODELS = MOTOR["model"].items
_D = MOTOR.defaults()


def zoh_response(theta: float, omega: float, v0: float, ramp: float, h: float, K: float, tau: float):
    """Exact state of K/(s(tau s+1)) after h for the input v(t) = v0 + ramp*t.

    Returns ``(theta(h), omega(h))``.  With ``ramp = 0`` this is the ZOH step.
    Uses expm1 so that h << tau loses no precision.
    """
    q = -fpmath.expm1(-h / tau)  # 1 - exp(-h/tau)
    p = 1.0 - q
    omega_h = p * omega + K * (v0 * q + ramp * (h - tau * q))
    theta_h = (
        theta
        + tau * q * omega
        + K * v0 * (h - tau * q)
        + K * ramp * (0.5 * h * h - tau * h + tau * tau * q)
    )
    return theta_h, omega_h


class MotorPlant:
    """A motor axis; ``step(u, d, h)`` advances it by ``h`` with ``u`` and ``d`` held."""

    def __init__(
        self,
        K: float = _D["K"],
        tau: float = _D["tau"],
        model: str = _D["model"],
        a: Sequence[float] = (1.0, _D["a1"], _D["a2"]),
        b: Sequence[float] = (_D["b0"], _D["b1"]),
        dt: float = _D["dt"],
        coulomb: float = _D["coulomb"],
        imbalance: float = _D["imbalance"],
        theta0: float = _D["theta0"],
        omega0: float = _D["omega0"],
        max_substep: float = _D["max_substep"],
    ):
        self.K = float(K)
        self.tau = float(tau)
        self.model = model
        self.a = [float(x) for x in a]
        self.b = [float(x) for x in b]
        self.dt = float(dt)
        self.coulomb = float(coulomb)
        self.imbalance = float(imbalance)
        self.max_substep = float(max_substep)
        self.validate()
        self.t = 0.0
        self.theta = float(theta0)
        self.omega = float(omega0)
        # printed-discrete memory: y(k-1) and v(k-1)
        self._y_prev = float(theta0) - float(omega0) * self.dt
        self._v_prev = 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first parameter that is out of its declared range."""
        MOTOR.check(self)
        if len(self.a) != 3 or self.a[0] == 0.0 or len(self.b) != 2:
            raise ValueError("printed model needs a = (a0, a1, a2) with a0 != 0 and b = (b0, b1)")
        if not all(math.isfinite(x) for x in self.a + self.b):
            raise ValueError("printed model coefficients must be finite")

    @property
    def nonlinear(self) -> bool:
        return self.coulomb > 0.0 or self.imbalance > 0.0

    def nonlinear_torque(self, theta: float, omega: float) -> float:
        """Delta(theta, t) of eq. (1): Coulomb friction and a mass-imbalance torque."""
        tq = 0.0
        if self.coulomb:
            tq -= self.coulomb * (1.0 if omega > 0.0 else -1.0 if omega < 0.0 else 0.0)
        if self.imbalance:  # fpmath.sin(+-inf) is NaN, as in C
            tq -= self.imbalance * fpmath.sin(theta)
        return tq

    def step(self, u: float, d: float, h: float) -> None:
        v = u + d
        if self.model == "printed-discrete":
            if abs(h - self.dt) > 1e-9 * self.dt:
                raise ValueError(f"printed-discrete model runs at dt = {self.dt} s only, step was {h} s")
            a0, a1, a2 = self.a
            b0, b1 = self.b
            y_next = (-a1 * self.theta - a2 * self._y_prev + b0 * v + b1 * self._v_prev) / a0
            self._y_prev, self.theta, self._v_prev = self.theta, y_next, v
            self.omega = (self.theta - self._y_prev) / self.dt
        elif not self.nonlinear:
            self.theta, self.omega = zoh_response(self.theta, self.omega, v, 0.0, h, self.K, self.tau)
        else:
            n = max(1, math.ceil(h / self.max_substep - 1e-12))
            hs = h / n
            th, om = self.theta, self.omega
            for _ in range(n):
                # ETD-RK2: predictor with the torque held, corrector with it ramped
                t0 = v + self.nonlinear_torque(th, om)
                thp, omp = zoh_response(th, om, t0, 0.0, hs, self.K, self.tau)
                t1 = v + self.nonlinear_torque(thp, omp)
                th, om = zoh_response(th, om, t0, (t1 - t0) / hs, hs, self.K, self.tau)
            self.theta, self.omega = th, om
        self.t += h

    def step_checked(self, u: float, d: float, h: float) -> None:
        """``step``, refusing a non-finite result (e.g. ``u = 1e308``): ValueError, state kept."""
        saved = self.get_state()
        self.step(u, d, h)
        if not (math.isfinite(self.theta) and math.isfinite(self.omega)):
            theta, omega = self.theta, self.omega
            self.set_state(saved)
            raise ValueError(f"the motor state would not be finite (theta = {theta!r}, omega = {omega!r}) "
                             f"with u = {u!r}, d = {d!r}")

    def get_state(self) -> list[float]:
        return [self.t, self.theta, self.omega, self._y_prev, self._v_prev]

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != 5:
            raise ValueError(f"motor state has 5 entries, got {len(state)}")
        self.t, self.theta, self.omega, self._y_prev, self._v_prev = (float(x) for x in state)
