"""Identification of a motor axis K/(s(tau s+1)) with input delay from sampled u and theta (eq. 1-4, 57, 62).

The paper identifies each axis as the ZOH discretisation of eq. (3) (eq. 4, printed as eq. 57 and 62);
this module fits the *continuous* parameters of that model to a measured experiment by output error:

    J theta'' = -B theta' + u(t - L) + b + Delta,    Delta = -f_c sgn(theta')        (eq. 1-3)

with J = tau/K, B = 1/K (:mod:`bilateral.plants.motor`), the input held over each sample (ZOH, as the
project's MotorPlant and every FMU master feed it), an input delay L (any real number of seconds, the
fractional part exact: the held input switches inside the sample), an optional constant input torque
``b`` (offset) and an optional Coulomb friction ``f_c``; theta(0) is always fitted.

The model output is simulated as :class:`bilateral.plants.motor.MotorPlant` computes it (linear: its
closed-form ZOH response, vectorised as a difference equation; with friction: the same closed form with the
friction torque held over the sample),
and :func:`scipy.optimize.least_squares` minimises the simulated-output error.  Standard errors come
from the Jacobian at the optimum, cov = s^2 (J^T J)^-1 with s^2 = RSS / (N - n_par).

Excitation (:func:`excitation`): PRBS, chirp or steps within an amplitude limit.  DESIGN TIME only
(numpy/scipy); it knows nothing of FMI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bilateral.plants.motor import zoh_response

EXCITATIONS = ("prbs", "chirp", "steps")
"""The excitation signals :func:`excitation` designs."""

MIN_EXPLAINED = 0.9
"""Smallest share of the angle's variance a fit must explain to be a motor (a motor excited well above the noise
explains > 0.999; a static gain, an unstable plant or pure noise far less)."""

MIN_SAMPLES = 200
"""Fewest samples a fit accepts (below that, 7 parameters of a 2nd-order model with delay are guesswork)."""


# -- excitation -------------------------------------------------------------------
def excitation(kind: str, duration: float, dt: float, amplitude: float, seed: int = 1, clock: int = 2,
               f0: float = 0.5, f1: float = 40.0) -> np.ndarray:
    """The input samples u(k), k = 0 .. round(duration/dt) - 1, held over each sample, |u| <= ``amplitude``.

    - ``prbs``: a maximum-length sequence (9-bit LFSR, taps 9 and 5) of +-amplitude, one bit every
      ``clock`` samples: flat spectrum up to ~ 1/(2 clock dt) Hz, zero mean over its period, so the
      integrating motor's angle wanders like a bounded random walk, not a ramp.
    - ``chirp``: amplitude sin(phi(t)), f rising logarithmically from ``f0`` to ``f1`` Hz.
    - ``steps``: doublets +a, -a, -a, +a of 0.1 s (zero net angle drift for the motor), amplitudes
      a = amplitude x (1, 0.5, 0.75, 0.25, ...) drawn from ``seed``.
    """
    n = int(round(duration / dt))
    if n <= 0 or not amplitude > 0 or not dt > 0:
        raise ValueError("excitation needs duration > 0, dt > 0 and amplitude > 0")
    if kind == "prbs":
        state, bits = 0x1FF, []
        for _ in range(511):
            bit = ((state >> 8) ^ (state >> 4)) & 1
            state = ((state << 1) | bit) & 0x1FF
            bits.append(bit)
        seq = np.repeat(2.0 * np.asarray(bits) - 1.0, max(1, int(clock)))
        seq = np.roll(seq, int(seed) % seq.size)
        return amplitude * np.resize(seq, n)
    if kind == "chirp":
        from scipy.signal import chirp

        t = np.arange(n) * dt
        return amplitude * chirp(t, f0, t[-1] if n > 1 else dt, f1, method="logarithmic", phi=-90.0)
    if kind == "steps":
        rng = np.random.default_rng(seed)
        per = max(1, int(round(0.1 / dt)))
        out = np.zeros(n)
        k = 0
        while k < n:
            a = amplitude * rng.uniform(0.25, 1.0)
            for sign in (1.0, -1.0, -1.0, 1.0):
                out[k:k + per] = sign * a
                k += per
        return out
    raise ValueError(f"excitation must be one of {', '.join(EXCITATIONS)}, got {kind!r}")


# -- the model ----------------------------------------------------------------------
@dataclass(frozen=True)
class MotorModel:
    """K/(s(tau s + 1)) with input delay ``delay`` (s), input offset ``offset``, Coulomb friction ``coulomb``,
    initial angle ``theta0``."""

    K: float
    tau: float
    delay: float = 0.0
    offset: float = 0.0
    coulomb: float = 0.0
    theta0: float = 0.0


def delayed_inputs(u: np.ndarray, delay: float, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """For the input delayed by ``delay``: per sample interval k the input held first (``early``, over the
    first ``frac`` dt: u(k - m - 1)) and then (``late``: u(k - m)), m = floor(delay/dt).  Before t = 0
    the input was 0."""
    m = int(math.floor(delay / dt + 1e-12))
    frac = delay / dt - m
    pad = np.concatenate([np.zeros(m + 1), np.asarray(u, float)])
    n = len(u)
    late = pad[1:n + 1]  # u(k - m)
    early = pad[:n]  # u(k - m - 1)
    return early, late, frac


def simulate(model: MotorModel, u, dt: float) -> np.ndarray:
    """theta(k), k = 0 .. len(u) - 1, of ``model`` driven by the held samples ``u`` (theta(0) = theta0).

    Linear (no friction): the exact ZOH response of :func:`bilateral.plants.motor.zoh_response` as a
    difference equation (scipy.signal.lfilter), the fractional delay split exactly inside the sample.
    With friction: the same closed form stepped piece by piece, the friction torque held from each piece's
    start."""
    u = np.asarray(u, float)
    n = u.size
    early, late, frac = delayed_inputs(u, model.delay, dt)
    early = early + model.offset
    late = late + model.offset
    if model.coulomb > 0.0:
        # the friction torque -f_c sgn(omega) held over each held piece of the input, from its start: the
        # closed-form ZOH step of MotorPlant (zoh_response) per piece (MotorPlant's ETD-RK2 ramps the torque
        # over sub-steps instead; the difference is O(h) at the reversals only)
        th, om = float(model.theta0), 0.0
        out = np.empty(n)
        h0, h1 = float(frac * dt), float(dt - frac * dt)
        K, tau, fc = float(model.K), float(model.tau), float(model.coulomb)
        early, late = early.tolist(), late.tolist()  # plain floats: the loop runs in Python
        for k in range(n):
            out[k] = th
            if h0 > 0.0:
                th, om = zoh_response(th, om, early[k] - fc * ((om > 0) - (om < 0)), 0.0, h0, K, tau)
            th, om = zoh_response(th, om, late[k] - fc * ((om > 0) - (om < 0)), 0.0, h1, K, tau)
        return out
    from scipy.signal import lfilter

    K, tau = model.K, model.tau
    # state x = (theta, omega): x(k+1) = Phi x(k) + g_e early(k) + g_l late(k)
    p = math.exp(-dt / tau)
    a12 = tau * (1.0 - p)

    def gam(h):  # response (theta, omega) to a unit input held over h, from rest
        q = -math.expm1(-h / tau)
        return K * (h - tau * q), K * q

    h0 = frac * dt
    gl = gam(dt - h0)  # the late piece is the last dt - h0 of the interval
    ge0 = gam(h0)  # the early piece, then carried over dt - h0 by the free motion
    pf = math.exp(-(dt - h0) / tau)
    ge = (ge0[0] + tau * (1.0 - pf) * ge0[1], pf * ge0[1])
    # theta(z) = C (zI - Phi)^-1 (g_e E + g_l L): denominator (z - 1)(z - p); numerator from the adjugate
    # adj(zI - Phi) first row = (z - p, a12)  ->  theta = [(z - p) g0 + a12 g1] / ((z - 1)(z - p))
    den = np.array([1.0, -(1.0 + p), p])

    def num(g):  # z^-1 coefficients of z^-1 (g0 + (a12 g1 - p g0) z^-1)
        return np.array([0.0, g[0], a12 * g[1] - p * g[0]])

    theta = lfilter(num(ge), den, early) + lfilter(num(gl), den, late)
    return model.theta0 + theta


# -- the fit ------------------------------------------------------------------------
@dataclass(frozen=True)
class Fit:
    """A fitted axis: the model, the standard errors of its fitted parameters, the residual."""

    model: MotorModel
    stderr: dict
    rms: float  # residual rms (rad)
    n: int  # samples
    dt: float
    fitted: tuple  # the names fitted
    theta_model: np.ndarray = field(repr=False, default=None)
    cost_by_delay: dict = field(repr=False, default_factory=dict)

    def summary(self) -> str:
        lines = []
        for name in self.fitted:
            v, e = getattr(self.model, name), self.stderr[name]
            rel = f" ({100 * e / abs(v):.2g} %)" if v else ""
            lines.append(f"{name:>8} = {v:.6g} +- {e:.2g}{rel}")
        lines.append(f"residual rms = {self.rms:.4g} rad over {self.n} samples (dt = {self.dt:g} s)")
        return "\n".join(lines)


class NotAMotor(ValueError):
    """The data are not explained by K/(s(tau s+1)) with K, tau > 0 (unstable, no integrator, no response)."""


def check_data(u, theta, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """u, theta as float arrays; ValueError (one line) for gaps (NaN/inf), mismatched lengths, too short."""
    u = np.asarray(u, float).ravel()
    theta = np.asarray(theta, float).ravel()
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"sample time must be a positive number, got {dt!r}")
    if u.size != theta.size:
        raise ValueError(f"u has {u.size} samples but theta {theta.size}")
    bad = ~(np.isfinite(u) & np.isfinite(theta))
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"the data have {int(bad.sum())} missing or non-finite samples (first at row {k}, "
                         f"t = {k * dt:g} s): fill or cut the gap")
    if u.size < MIN_SAMPLES:
        raise ValueError(f"{u.size} samples are too short for a fit: record at least {MIN_SAMPLES} "
                         f"({MIN_SAMPLES * dt:g} s at dt = {dt:g} s)")
    if not np.ptp(u) > 0:
        raise ValueError("the input u is constant: the data do not excite the motor")
    return u, theta


def _grid_starts(u, theta, dt, delays, taus):
    """``[(rss, delay, K, tau)]`` over a grid of delays and time constants: for each, K and theta0 enter the
    linear model's output linearly (theta = theta0 + K r(tau, L)), so they are a linear least-squares fit."""
    out = []
    for L in delays:
        for tau in taus:
            r = simulate(MotorModel(1.0, tau, L), u, dt)
            A = np.column_stack([r, np.ones_like(r)])
            coef, *_ = np.linalg.lstsq(A, theta, rcond=None)
            rss = float(np.sum((A @ coef - theta) ** 2))
            out.append((rss, float(L), float(coef[0]), float(tau)))
    out.sort()
    return out


def fit(u, theta, dt: float, coulomb: bool = False, offset: bool = False, max_delay: float = 0.1,
        delay: float | None = None) -> Fit:
    """Fit K, tau, the delay L (s) and theta(0) (and the input ``offset``, the ``coulomb`` friction) to
    measured ``u`` (held samples) and ``theta``.

    Start: a grid of integer delays 0 .. ``max_delay``/dt and time constants 0.1 dt .. 200 dt, K and theta(0)
    by linear least squares at each point (:func:`_grid_starts`); then :func:`scipy.optimize.least_squares` on the
    simulated-output error (:func:`simulate`) over log K, log tau and L (bounds 0 .. ``max_delay``),
    from the three best starting delays.  ``delay`` given: held at that value.
    Raises :class:`NotAMotor` when no start has 0 < p < 1 or the fit ends without a stable time constant.
    """
    from scipy.optimize import least_squares

    u, theta = check_data(u, theta, dt)
    scale = float(np.std(theta - theta[0])) or 1.0
    delays = np.arange(0, max(0, int(round(max_delay / dt))) + 1) * dt if delay is None else [float(delay)]
    taus = np.geomspace(0.1 * dt, 200 * dt, 28)
    grid = _grid_starts(u, theta, dt, delays, taus)
    # the best start per delay, the three best delays
    starts, seen = [], set()
    for rss, L, K0, tau0 in grid:
        if L not in seen and K0 > 0:
            seen.add(L)
            starts.append((rss, L, (K0, tau0)))
    if not starts:
        raise NotAMotor("the data are not a motor K/(s(tau s+1)): no positive gain with an integrator explains "
                        "them (unstable, no integrator, or no response to u)")
    names = ["K", "tau"] + (["delay"] if delay is None else []) + ["theta0"] + (["offset"] if offset else []) \
        + (["coulomb"] if coulomb else [])
    urms = float(np.sqrt(np.mean(u ** 2)))

    def unpack(x):
        kw = dict(zip(names, x))
        kw["K"], kw["tau"] = math.exp(kw["K"]), math.exp(kw["tau"])
        if delay is not None:
            kw["delay"] = float(delay)
        return MotorModel(**kw)

    def residual(x):
        return (simulate(unpack(x), u, dt) - theta) / scale

    best = None
    for _, L0, (K0, tau0) in starts[:3]:
        x0 = [math.log(K0), math.log(tau0)] + ([L0] if delay is None else []) + [theta[0]] \
            + ([0.0] if offset else []) + ([0.01 * urms] if coulomb else [])
        lo = [-np.inf, math.log(1e-3 * dt)] + ([0.0] if delay is None else []) + [-np.inf] \
            + ([-np.inf] if offset else []) + ([0.0] if coulomb else [])
        hi = [np.inf, math.log(1e4 * dt)] + ([max(max_delay, dt)] if delay is None else []) + [np.inf] \
            + ([np.inf] if offset else []) + ([np.inf] if coulomb else [])
        lo_a, hi_a = np.array(lo), np.array(hi)
        inner = 1e-9 * np.where(np.isfinite(hi_a - lo_a), hi_a - lo_a, 0.0)
        x0 = np.clip(x0, lo_a + inner, hi_a - inner)
        sol = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac", method="trf", xtol=1e-12, ftol=1e-12,
                            diff_step=1e-7)
        if best is None or sol.cost < best.cost:
            best = sol
    model = unpack(best.x)
    r = best.fun * scale
    n, k = u.size, len(names)
    s2 = float(np.sum(r ** 2)) / max(1, n - k)
    J = best.jac * scale
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError:  # pragma: no cover
        cov = np.full((k, k), np.inf)
    se = np.sqrt(np.abs(np.diag(cov)))
    stderr = {}
    for i, name in enumerate(names):
        # K and tau are fitted as logs: se(K) = K se(log K)
        stderr[name] = float(se[i] * (getattr(model, name) if name in ("K", "tau") else 1.0))
    if delay is not None:
        stderr["delay"] = 0.0
    explained = 1.0 - float(np.sum(r ** 2)) / max(float(np.sum((theta - theta.mean()) ** 2)), 1e-300)
    if explained < MIN_EXPLAINED:
        raise NotAMotor(f"the data are not a motor K/(s(tau s+1)): the best fit explains {100 * explained:.3g} % "
                        f"of the angle's variance (unstable, no integrator, or a response buried in noise: "
                        f"excite more)")
    if model.tau >= 0.999 * 1e4 * dt:
        raise NotAMotor(f"the data are not a motor K/(s(tau s+1)): the time constant runs to its bound "
                        f"{1e4 * dt:g} s (no integrator)")
    return Fit(model=model, stderr=stderr, rms=float(np.sqrt(np.mean(r ** 2))), n=n, dt=dt,
               fitted=tuple(n_ for n_ in ("K", "tau", "delay", "offset", "coulomb", "theta0")
                            if n_ in names), theta_model=simulate(model, u, dt))


# -- the experiment sized to the plant -------------------------------------------------
PILOT_SECONDS, PILOT_AMPLITUDE = 1.0, 0.05
"""The pilot experiment of :func:`sized_experiment`: this long (at least :data:`MIN_SAMPLES` + 50 samples), this
|u| (at most the limit)."""
EXCURSION = 1.0
"""The angle std (rad) a sized experiment aims at: what the paper's scan mirror moves under a 5 s PRBS at
|u| <= 0.05 (0.96 rad), at which K and tau come within 1 % at the paper's noise (docs/retarget.md)."""


def sized_experiment(run, kind: str, duration: float, dt: float, seed: int = 1, excursion: float = EXCURSION,
                     max_amplitude: float = 0.25):
    """``(u, theta, amplitude, pilot)``: an excitation scaled to the plant, run through ``run(u) -> theta``.

    A pilot (:data:`PILOT_SECONDS` of the same kind, |u| <= :data:`PILOT_AMPLITUDE`) is fitted (:func:`fit`, the
    linear model); the amplitude is the one at which that model's angle under the full excitation has the std
    ``excursion`` rad (the response is linear in the amplitude), at most ``max_amplitude``.  A weak motor gets a
    larger input, a strong one a smaller: the angle, hence the signal-to-noise ratio of the fit, is the same.
    ``pilot`` is the pilot's :class:`Fit`.  Raises :class:`NotAMotor` when the pilot does not fit (e.g. its
    response is buried in the noise: give the amplitude)."""
    if not (excursion > 0 and max_amplitude > 0):
        raise ValueError("the excursion and the amplitude limit must be positive")
    n_pilot = max(MIN_SAMPLES + 50, int(round(PILOT_SECONDS / dt)))
    a_pilot = min(PILOT_AMPLITUDE, max_amplitude)
    u_pilot = excitation(kind, n_pilot * dt, dt, a_pilot, seed=seed + 1)
    try:
        pilot = fit(u_pilot, run(u_pilot), dt)
    except NotAMotor as exc:
        raise NotAMotor(f"the pilot experiment (|u| <= {a_pilot:g}, {n_pilot * dt:g} s) does not fit ({exc}); "
                        f"give --amplitude") from None
    unit = excitation(kind, duration, dt, 1.0, seed=seed)
    amplitude = min(max_amplitude, excursion / float(np.std(simulate(pilot.model, unit, dt))))
    u = amplitude * unit
    return u, run(u), amplitude, pilot
