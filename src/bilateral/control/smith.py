"""Integrator-exact nominal model, Smith predictor and model-inverse reference feed-forward.

RUN TIME, plain Python floats.  Shared by the robust mode
(:mod:`bilateral.control.robust`) and the baselines
(:mod:`bilateral.control.pid_smith`, :mod:`bilateral.control.lqg`).

Nominal model: the exact ZOH discretisation of ``K/(s (tau s + 1))`` in the
motor's own state ``x = [theta, omega]``::

    theta(k+1) = theta + tau q omega + K (T - tau q) v
    omega(k+1) = p omega + K q v,          p = exp(-T/tau), q = 1 - p

It has its integrator pole at z = 1 *exactly* (the printed scan-mirror model,
eq. 57, has it at 1.00127: a predictor or feed-forward built on the printed
coefficients cancels an unstable pole, and the prediction error of a Smith
predictor then grows like 1.00127^k -- measured: the loop blows up after
45-60 s).  Use ``identify(printed_model)`` for K and tau.

Smith predictor: the present output is predicted as the delayed measurement
plus the nominal model's response to the inputs applied during the delay::

    y^(k) = y_m(k) + y_M(k) - y_M(k - d)

Its noise gain is exactly 1 (the measurement enters once, unfiltered); the
GPC predictor of eq. (22) multiplies the measurement by F_d (coefficients
~ [24, -36, 13] for d = 10, noise gain ~ 45).
"""

from __future__ import annotations

from bilateral.plants import fpmath


class NominalModel:
    """``K/(s(tau s+1))`` discretised exactly (ZOH) at ``dt``; state ``theta, omega``."""

    __slots__ = ("K", "tau", "dt", "p", "q", "a12", "b1", "b2", "theta", "omega")

    def __init__(self, K: float, tau: float, dt: float = 0.002):
        if not (K > 0.0 and tau > 0.0 and dt > 0.0):
            raise ValueError("K, tau and dt must be > 0")
        self.K, self.tau, self.dt = float(K), float(tau), float(dt)
        q = -fpmath.expm1(-dt / tau)
        self.q, self.p = q, 1.0 - q
        self.a12 = tau * q
        self.b1 = K * (dt - tau * q)  # = b0 of eq. (4): the first Markov parameter
        self.b2 = K * q
        self.theta = self.omega = 0.0

    @property
    def ab(self) -> tuple[tuple[float, float, float], tuple[float, float]]:
        """The z^-1 coefficients ``(a, b)`` of eq. (4) for this model (:func:`bilateral.control.plant.zoh_model`)."""
        from bilateral.control.plant import zoh_model

        m = zoh_model(self.K, self.tau, self.dt)
        return m.a, m.b

    def advance(self, v: float) -> None:
        self.theta, self.omega = self.theta + self.a12 * self.omega + self.b1 * v, self.p * self.omega + self.b2 * v

    def inverse(self, theta_next: float) -> float:
        """The input that brings theta to ``theta_next`` in one sample (exact one-step inversion)."""
        return (theta_next - self.theta - self.a12 * self.omega) / self.b1

    def get_state(self) -> list[float]:
        return [self.theta, self.omega]

    def set_state(self, st) -> None:
        self.theta, self.omega = float(st[0]), float(st[1])


class SmithPredictor:
    """``y^(k) = y_m(k) + y_M(k) - y_M(k-d)`` on a :class:`NominalModel` driven by the nominal input.

    ``mismatch_pole`` (0 <= pole < 1) optionally low-passes the correction
    ``y_m - y_M(k-d)`` with ``(1 - pole)/(1 - pole z^-1)`` (a "filtered Smith
    predictor"; 0 = the classical one).  Per sample: :meth:`predict` with the
    new measurement, then :meth:`advance` with the input applied.
    """

    __slots__ = ("model", "delay", "pole", "hist", "mismatch")

    def __init__(self, K: float, tau: float, delay: int, dt: float = 0.002, mismatch_pole: float = 0.0):
        if int(delay) != delay or delay < 0:
            raise ValueError("delay must be a whole number of samples >= 0")
        if not 0.0 <= mismatch_pole < 1.0:
            raise ValueError("mismatch_pole must be in [0, 1)")
        self.model = NominalModel(K, tau, dt)
        self.delay = int(delay)
        self.pole = float(mismatch_pole)
        self.hist = [0.0] * (self.delay + 1)  # y_M(k), y_M(k-1), ..., y_M(k-d)
        self.mismatch = 0.0

    def predict(self, y_m: float) -> float:
        """The present output estimate from the measurement ``y_m(k) = y(k - d) + noise``."""
        m = y_m - self.hist[-1]
        self.mismatch = self.pole * self.mismatch + (1.0 - self.pole) * m
        return self.model.theta + self.mismatch

    def advance(self, v: float) -> None:
        self.model.advance(v)
        h = self.hist
        h.pop()
        h.insert(0, self.model.theta)

    def get_state(self) -> list[float]:
        return self.model.get_state() + [self.mismatch] + list(self.hist)

    def set_state(self, st) -> None:
        self.model.set_state(st[:2])
        self.mismatch = float(st[2])
        self.hist = [float(x) for x in st[3:]]
        if len(self.hist) != self.delay + 1:
            raise ValueError("Smith predictor state has the wrong length")


class ReferenceModel:
    """Noise-free nominal model steered onto the previewed reference: the feed-forward.

    ``u_ff(k)`` brings the model from its state to ``theta_r(k+1) = yr(k+1)``
    in one sample (exact inversion -- harmless here because the model is
    noise-free and the reference smooth or a single step).  Returns
    ``(theta_r(k), omega_r(k), u_ff(k))``; then the model advances.
    """

    __slots__ = ("model",)

    def __init__(self, K: float, tau: float, dt: float = 0.002):
        self.model = NominalModel(K, tau, dt)

    def step(self, yr_next: float) -> tuple[float, float, float]:
        m = self.model
        th, om = m.theta, m.omega
        u = m.inverse(yr_next)
        m.advance(u)
        return th, om, u

    def get_state(self) -> list[float]:
        return self.model.get_state()

    def set_state(self, st) -> None:
        self.model.set_state(st)
