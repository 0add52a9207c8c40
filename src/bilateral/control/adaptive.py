"""Adaptive mode: the robust mode plus an online-tracked internal model of the dominant disturbance line.

The robust mode (:mod:`bilateral.control.robust`) rejects the input disturbance
with an H-infinity RDOB whose band was designed for bench-B (2.5 / 7.5 Hz); away
from it the residual ``(1 - Q) d`` grows and the band costs measurement noise.
This mode keeps the robust mode's outer loop unchanged -- Smith predictor,
2-DOF sliding-mode law with the bilateral coupling of eq. (33)/(35), reaching
law of eq. (37) with sat -- and replaces the per-axis observer by
:class:`AdaptiveRejection` (docs/adaptive.md, equation numbers (A1)-(A19)):

- two RDOBs on the encoder (Fig. 1, eq. 12-16): the robust mode's band RDOB
  ``Q_w`` (broadband fallback) and a low-noise RDOB ``Q_n`` (bandwidth ~3 Hz).
  For the nominal plant both give ``d^ = Q d + Q G^-1 n`` whatever the control
  (A1): the disturbance is *measured* through a known filter, the loop is open
  in it;
- a frequency tracker (:class:`FrequencyTracker`): an adaptive notch filter
  with recursive least squares on the band-passed ``d^_w`` (A3)-(A5); it
  estimates the dominant frequency and how much of the signal the line is;
- a resonant observer (:class:`LineObserver`) at the tracked frequency: the
  line's phasor from ``d^_n``, knowing ``Q_n(e^{j w T})`` (A6)-(A8); the line is
  then cancelled in full, not only by ``Q_n``;
- a confidence gate ``g`` in [0, 1] (A9)-(A10) that blends the compensation
  ``d_c = (1 - g) d^_w + g (line + residual)`` (A11): g = 0 (no dominant
  line: noise, a broadband disturbance) is exactly the robust mode;
- a residual gate ``b`` in [0, resid_max] (A12)-(A13), one for all axes: the
  residual (what is not the line) comes from ``Q_n`` (low noise) unless ``Q_w``
  and ``Q_n`` disagree on it at low frequency (friction, a load the line model
  misses), then partly (``resid_max`` = 0.6) from ``Q_w``;
- several lines (A14)-(A17): a line finder (:class:`LineFinder`, a sliding DFT of the band-passed ``d^_w``
  and a peak search every ``peak_hop``) starts up to ``lines`` sections, each a tracker (A3)-(A5) confined
  to its peak and fed ``d^_w`` without the other sections' lines; one joint observer (:func:`joint_gains`)
  holds every line and the constant, a gate on what all the lines leave (A17) replaces the one-line gate.
  With one section it is the one-line mode above, bit for bit;
- an event detector (A18)-(A19) (:class:`EventDetector`): a nominal-plant observer's innovation on the
  encoder; where it jumps (an amplitude step, a load change) every gate shuts at once, before the gates'
  band-passed view of ``d^_w`` shows the change.

RUN TIME: plain floats (no numpy); DESIGN TIME: :func:`design_adaptive`
(the RDOB syntheses, python-control + slycot through :mod:`bilateral.control.robust`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from bilateral.control import robust
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import nominal_motors
from bilateral.parameters.adaptive import ADAPTIVE, PEAK_MAX_BINS, PEAK_MAX_WINDOW
from bilateral.plants import fpmath

# ------------------------------------------------------------------ parameters


def _validate(self, names: dict | None = None) -> None:
    """Raise ValueError naming the first bad field (``names`` maps fields to other names, e.g. the FMU's):
    the robust part, each declared range, then the relations between the adaptive fields."""
    self.robust.validate(names)
    ADAPTIVE.check(self, names)
    n = (lambda f: names.get(f, f)) if names else (lambda f: f)
    nyq = 0.5 / self.robust.dt
    relations = (
        ("f_min", self.f_min < self.f_max, f"< {n('f_max')}"), ("f_max", self.f_max < nyq, f"< 1/(2 {n('dt')})"),
        ("f_init", self.f_min <= self.f_init <= self.f_max, f"in [{n('f_min')}, {n('f_max')}]"),
        ("bp_low_hz", self.bp_low_hz < self.bp_high_hz, f"< {n('bp_high_hz')}"),
        ("bp_high_hz", self.bp_high_hz < nyq, f"< 1/(2 {n('dt')})"),
        ("rho_acquire", self.rho_acquire <= self.rho, f"<= {n('rho')}"),
        ("gate_on", self.gate_on < self.gate_off, f"< {n('gate_off')}"),
        ("resid_low_hz", self.resid_low_hz < self.resid_high_hz, f"< {n('resid_high_hz')}"),
        ("resid_high_hz", self.resid_high_hz < nyq, f"< 1/(2 {n('dt')})"),
        ("resid_on", self.resid_on < self.resid_off, f"< {n('resid_off')}"),
        ("peak_window", round(self.peak_window / self.robust.dt) <= PEAK_MAX_WINDOW,
         f"<= {PEAK_MAX_WINDOW} {n('dt')}"),
        ("peak_f_low", self.peak_f_low < self.peak_f_high, f"< {n('peak_f_high')}"),
        ("peak_f_high", self.peak_f_high < nyq, f"< 1/(2 {n('dt')})"),
        ("peak_f_high", self.peak_f_high * round(self.peak_window / self.robust.dt) * self.robust.dt + 4
         <= PEAK_MAX_BINS, f"<= {PEAK_MAX_BINS - 4} / {n('peak_window')}"),
    )
    for name, ok, rule in relations:
        if not ok:
            raise ValueError(f"{n(name)} = {getattr(self, name)!r} must be {rule}")


AdaptiveParameters = declared_dataclass(
    "AdaptiveParameters", ADAPTIVE, __name__,
    "The adaptive layer's parameters, one field per :data:`bilateral.parameters.adaptive.ADAPTIVE` (defaults = "
    "the benchmark's ``adaptive`` variant); the outer loop and the broadband RDOB are ``robust``'s: the low-noise "
    "RDOB Q_n, the frequency tracker (A3)-(A5), the line observer (A6)-(A8), the gate (A9)-(A10), the residual "
    "gate (A12)-(A13), several lines (A14)-(A17), the event detector (A18)-(A19).",
    fields=[("robust", robust.RobustParameters, field(default_factory=robust.RobustParameters))], validate=_validate)


@dataclass(frozen=True)
class AdaptiveDesign:
    """The robust design (outer loop, broadband RDOB ``Q_w``) plus the low-noise RDOB ``Q_n`` per axis."""

    params: AdaptiveParameters
    robust: robust.RobustDesign
    n_num: tuple
    n_den: tuple
    nks_num: tuple
    nks_den: tuple


def design_adaptive(p: AdaptiveParameters = AdaptiveParameters(), n_axes: int = 2) -> AdaptiveDesign:
    """DESIGN TIME: the robust design and the low-noise RDOBs (H-infinity S/KS, :func:`robust.design_rdob_axis`)."""
    import warnings

    p.validate()
    rd = robust.design_robust(p.robust, n_axes)
    r = p.robust
    ds = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for K, tau in nominal_motors(r, n_axes):
            ds.append(robust._cached_rdob(K=K, tau=tau, order=p.narrow_order, band_hz=p.narrow_band_hz,
                                          lf=p.narrow_lf, hf=p.narrow_hf, wks=p.narrow_wks, dt=r.dt,
                                          gamma_margin=r.gamma_margin))
    lst = lambda xs: tuple(float(x) for x in xs)  # noqa: E731
    return AdaptiveDesign(params=p, robust=rd, n_num=tuple(lst(d.q_num) for d in ds),
                          n_den=tuple(lst(d.q_den) for d in ds), nks_num=tuple(lst(d.ks_num) for d in ds),
                          nks_den=tuple(lst(d.ks_den) for d in ds))


# ------------------------------------------------------------------ run time: building blocks


def _first_order(kind: str, f_hz: float, dt: float):
    """Tustin first-order low- or high-pass ``(num, den)`` in z^-1 (plain floats)."""
    k = fpmath.tan(math.pi * f_hz * dt)
    if kind == "low":
        return [k / (1 + k), k / (1 + k)], [1.0, (k - 1) / (1 + k)]
    return [1 / (1 + k), -1 / (1 + k)], [1.0, (k - 1) / (1 + k)]


def _power_ratio(px: float, pe: float, pf: float) -> float:
    """(A9), (A10b): the larger of a notch output's slow and fast powers over its input's (1 before any input)."""
    pe = pe if pe > pf else pf
    return pe / px if px > 0.0 else 1.0


def _band_pass(p: "AdaptiveParameters", dt: float) -> tuple:
    """The band ``[bp_low_hz, bp_high_hz]`` the trackers, the line finder and the total gate see ``d^_w``
    through: a fresh ``(high-pass, low-pass)`` pair of :func:`_first_order` filters."""
    from bilateral.control.filters import Filter

    return Filter(*_first_order("high", p.bp_low_hz, dt)), Filter(*_first_order("low", p.bp_high_hz, dt))


class FrequencyTracker:
    """Adaptive notch filter (constrained poles, Nehorai 1985) with recursive least squares, eq. (A3)-(A5).

    Notch ``N(z) = (1 + a z^-1 + z^-2) / (1 + rho a z^-1 + rho^2 z^-2)``, ``a = -2 cos(w T)``.
    With ``v = x / (1 + rho a z^-1 + rho^2 z^-2)`` the notch output is linear in a,
    ``e(k) = v(k) + v(k-2) + a v(k-1)`` (A4), and a follows by RLS with forgetting
    (pseudo-linear regression on ``v(k-1)``, A5).  ``ratio`` = power(e') / power(x)
    (A9), e' the output of a second notch at the tracked frequency with the fixed
    narrow radius ``rho_gate``: near 0 only when a line dominates x *and* the tracked
    frequency is on it (the adapting notch may be wide while it acquires), near 1 for
    white or broadband x or a frequency not yet found.
    """

    __slots__ = ("rho", "rho_gate", "lam", "p_max", "a_lo", "a_hi", "a", "P", "v1", "v2", "u1", "u2", "px", "pe",
                 "pf", "beta", "beta_fast", "dt")

    def __init__(self, f_init, f_min, f_max, rho, forget, p_max, power_tc, dt, rho_gate=None, shut_tc=None):
        self.dt = dt
        self.rho, self.lam, self.p_max = rho, forget, p_max
        self.rho_gate = rho if rho_gate is None else rho_gate
        self.u1 = self.u2 = 0.0
        self.a_lo = -2.0 * fpmath.cos(2 * math.pi * f_min * dt)  # a is increasing in f
        self.a_hi = -2.0 * fpmath.cos(2 * math.pi * f_max * dt)
        self.a = -2.0 * fpmath.cos(2 * math.pi * f_init * dt)
        self.P = p_max
        self.v1 = self.v2 = 0.0
        self.px = self.pe = self.pf = 0.0
        self.beta = -fpmath.expm1(-dt / power_tc)
        self.beta_fast = -fpmath.expm1(-dt / (power_tc if shut_tc is None else shut_tc))

    @property
    def theta(self) -> float:
        """Tracked frequency as an angle per sample, w T (A3)."""
        return fpmath.acos(-0.5 * self.a)

    @property
    def ratio(self) -> float:
        """(A9): the gate notch's output power over its input's; the output's also with the short ``shut_tc``
        (A10b), so a line that moves away from the notch (a frequency jump) raises it within a few samples."""
        return _power_ratio(self.px, self.pe, self.pf)

    def update(self, x: float) -> None:
        rho, a = self.rho, self.a
        v = x - rho * a * self.v1 - rho * rho * self.v2
        e = v + self.v2 + a * self.v1  # (A4)
        phi = self.v1
        P = self.P
        k = P * phi / (self.lam + phi * P * phi)
        a -= k * e  # (A5)
        P = (P - k * phi * P) / self.lam
        self.P = P if P < self.p_max else self.p_max
        self.a = self.a_lo if a < self.a_lo else self.a_hi if a > self.a_hi else a
        self.v2, self.v1 = self.v1, v
        rg, a = self.rho_gate, self.a  # the gate's notch (A9): narrow, at the updated frequency
        w = x - rg * a * self.u1 - rg * rg * self.u2
        e_gate = w + self.u2 + a * self.u1
        self.u2, self.u1 = self.u1, w
        b = self.beta
        self.px += b * (x * x - self.px)
        self.pe += b * (e_gate * e_gate - self.pe)
        self.pf += self.beta_fast * (e_gate * e_gate - self.pf)

    def get_state(self) -> list:
        return [self.a, self.P, self.v1, self.v2, self.u1, self.u2, self.px, self.pe, self.pf]

    def set_state(self, st) -> None:
        self.a, self.P, self.v1, self.v2, self.u1, self.u2, self.px, self.pe, self.pf = (float(x) for x in st)


class LineObserver:
    """Resonant observer of one disturbance line on a constant, ``d(k) = Re(A e^{j w k T}) + c``, seen through a
    filter ``q``, (A6)-(A8).

    State ``x = [Re, Im, c]``: the line's phasor, ``[x1, x2](k+1) = R(w T) [x1, x2](k)``, and the constant
    (a load torque), ``c(k+1) = c(k)`` (A6); measurement ``m = Re(q (x1 + j x2)) + q0 c = h x``,
    ``h = [Re q, -Im q, q0]``, where ``q`` is the complex gain of the measuring filter at w and ``q0`` its DC
    gain (A7).  Current-estimate form ``x <- x + L (m - h x)``; L places the error poles of ``A (I - L h)`` at
    ``r e^{+-j w T}`` and ``r0`` (A8).  Without the constant state a DC offset in ``m`` drives the phasor to
    a non-zero fixed point (issue 23: 0.73 of the offset in ``x1`` at 6 Hz), a standing error of the line.
    """

    __slots__ = ("r", "r0", "x1", "x2", "c", "eps")

    def __init__(self, r: float, r0: float):
        self.r, self.r0 = r, r0
        self.x1 = self.x2 = self.c = 0.0
        self.eps = 0.0  # the last innovation (A10c)

    def update(self, m: float, theta: float, q: complex, q0: float) -> tuple[float, float, float]:
        """``(x1, x2, c)`` after the measurement update (x1 + c = the disturbance now); then advances the phasor."""
        c, s = fpmath.cos(theta), fpmath.sin(theta)
        h1, h2 = q.real, -q.imag
        hh = h1 * h1 + h2 * h2
        x1, x2, x0 = self.x1, self.x2, self.c
        if s > 1e-9 and hh > 1e-12 and q0 != 0.0:
            r, r0 = self.r, self.r0
            # v = A L matches det(l I - A + v h) = (l^2 - 2 r c l + r^2)(l - r0) coefficient by coefficient   (A8)
            w = (1.0 - 2.0 * r * c + r * r) * (1.0 - r0) / (2.0 * (1.0 - c))  # h0 v3
            alpha = (2.0 * c + 1.0) - (2.0 * r * c + r0) - w  # h1 v1 + h2 v2
            b = (w - (1.0 - r * r * r0) + c * alpha) / s  # h2 v1 - h1 v2
            v1 = (h1 * alpha + h2 * b) / hh
            v2 = (h2 * alpha - h1 * b) / hh
            l1, l2 = c * v1 + s * v2, -s * v1 + c * v2  # L = A^T v
            eps = self.eps = m - (h1 * x1 + h2 * x2 + q0 * x0)
            x1 += l1 * eps
            x2 += l2 * eps
            x0 += (w / q0) * eps
        self.x1, self.x2, self.c = c * x1 - s * x2, s * x1 + c * x2, x0  # (A6)
        return x1, x2, x0

    def get_state(self) -> list:
        return [self.x1, self.x2, self.c]

    def set_state(self, st) -> None:
        self.x1, self.x2, self.c = float(st[0]), float(st[1]), float(st[2])


class EventDetector:
    """An abrupt change of the disturbance on the encoder, eq. (A18)-(A19).

    A nominal-plant observer ``K/(s(tau s+1))`` (ZOH, :class:`bilateral.control.smith.NominalModel`) driven by
    the applied input plus the compensation, ``u + d_c``, its two poles at ``exp(-dt / event_tc)``: its
    innovation ``e = y - theta^`` is encoder noise plus what the model of the disturbance misses, and an
    abrupt change shows in it as the plant's own response to the change, well above the noise within a few
    samples, before ``d^_w``'s band-pass shows it to the gate (docs/adaptive.md, "What any detector could do").
    ``h`` = ``e`` high-passed at ``event_hp_hz`` (what a nominal model's mismatch leaves is slow); ``alarm`` when
    ``h^2 > event_threshold^2 s2``, ``s2`` the power of ``h`` over ``power_tc`` before this sample (A19).
    """

    __slots__ = ("model", "l1", "l2", "hp", "beta", "thr2", "e", "s2", "alarm")

    def __init__(self, K: float, tau: float, p: "AdaptiveParameters"):
        from bilateral.control.filters import Filter
        from bilateral.control.smith import NominalModel

        dt = p.robust.dt
        m = self.model = NominalModel(K, tau, dt)
        r = fpmath.exp(-dt / p.event_tc)
        # A - L C = [[1 - l1, a12], [-l2, p]] has the characteristic polynomial (z - r)^2 (A18)
        self.l1 = 1.0 + m.p - 2.0 * r
        self.l2 = (r * r - (1.0 - self.l1) * m.p) / m.a12
        self.hp = Filter(*_first_order("high", p.event_hp_hz, dt))
        self.beta = -fpmath.expm1(-dt / p.power_tc)
        self.thr2 = p.event_threshold * p.event_threshold
        self.e = self.s2 = 0.0
        self.alarm = False

    def test(self, y: float) -> None:
        """(A19) on the encoder sample ``y``, before the observers use it."""
        self.e = e = y - self.model.theta
        h = self.hp.step(e)
        h2 = h * h
        self.alarm = self.s2 > 0.0 and h2 > self.thr2 * self.s2
        self.s2 += self.beta * (h2 - self.s2)

    def advance(self, v: float) -> None:
        """(A18): one sample on with the input ``v = u + d_c`` and the innovation of :meth:`test`."""
        m = self.model
        m.advance(v)
        m.theta += self.l1 * self.e
        m.omega += self.l2 * self.e

    def get_state(self) -> list:
        return self.model.get_state() + [self.e, self.s2, float(self.alarm)] + self.hp.get_state()

    def set_state(self, st) -> None:
        self.model.set_state(st[:2])
        self.e, self.s2, self.alarm = float(st[2]), float(st[3]), bool(st[4])
        self.hp.set_state(st[5:])


class LineFinder:
    """The lines in the band-passed ``d^_w``, (A14)-(A15): a sliding DFT and a peak search.

    ``S_k(n) = e^{j 2 pi k / W} (S_k(n-1) + x(n) - x(n-W))`` (A14), bins ``k / (W T)`` apart, ``W`` samples
    of ``peak_window``; every ``peak_hop`` (once the window is full) the Hann-windowed powers
    ``P_k = |S_k / 2 - (S_{k-1} + S_{k+1}) / 4|^2``, and a peak is a local maximum in ``[peak_f_low,
    peak_f_high]`` above ``peak_floor`` times the 10th percentile of the band, ``peak_prominence`` times the
    smaller of ``P_{k-2}``, ``P_{k+2}`` (a line is narrow, a broadband disturbance is not) and ``peak_rel``
    times the largest peak; its frequency ``(k + delta) / (W T)`` with Hann's exact interpolation
    ``delta = +-(2 |X_{k+-1}| - |X_k|) / (|X_k| + |X_{k+-1}|)`` towards the larger neighbour (A15).  The
    strongest first, at least ``peak_sep`` apart, at most ``lines``.  Cost per sample: one complex rotation
    per bin.
    """

    __slots__ = ("W", "H", "df", "k_lo", "k_hi", "cs", "sn", "re", "im", "buf", "n", "hp", "lp", "floor",
                 "prom", "rel", "sep", "n_max")

    def __init__(self, p: "AdaptiveParameters", dt: float):
        W = int(round(p.peak_window / dt))
        self.W, self.H = W, max(1, int(round(p.peak_hop / dt)))
        self.df = 1.0 / (W * dt)
        self.k_lo = max(2, math.ceil(p.peak_f_low * W * dt))
        self.k_hi = math.floor(p.peak_f_high * W * dt)
        nb = self.k_hi + 4  # raw bins 0 .. k_hi + 3: Hann bins 1 .. k_hi + 2
        self.cs = [fpmath.cos(2 * math.pi * k / W) for k in range(nb)]
        self.sn = [fpmath.sin(2 * math.pi * k / W) for k in range(nb)]
        self.re, self.im = [0.0] * nb, [0.0] * nb
        self.buf = [0.0] * W
        self.n = 0
        self.hp, self.lp = _band_pass(p, dt)
        self.floor, self.prom, self.rel, self.sep, self.n_max = (p.peak_floor, p.peak_prominence, p.peak_rel,
                                                                 p.peak_sep, p.lines)

    def update(self, dw: float) -> float:
        """Push one sample of ``d^_w``; returns it band-passed (the line finder's input x)."""
        x = self.lp.step(self.hp.step(dw))
        i = self.n % self.W
        d = x - self.buf[i]
        self.buf[i] = x
        self.n += 1
        re, im, cs, sn = self.re, self.im, self.cs, self.sn
        for k in range(len(re)):  # (A14)
            r, q = re[k] + d, im[k]
            re[k] = cs[k] * r - sn[k] * q
            im[k] = sn[k] * r + cs[k] * q
        return x

    @property
    def due(self) -> bool:
        """A peak search is due at this sample (the window is full, every ``peak_hop``)."""
        return self.n >= self.W and self.n % self.H == 0

    def peaks(self) -> list:
        """The lines' frequencies (Hz), strongest first (A15)."""
        re, im = self.re, self.im
        P = [0.0] * (self.k_hi + 3)
        for k in range(1, self.k_hi + 3):
            hr = 0.5 * re[k] - 0.25 * (re[k - 1] + re[k + 1])
            hi = 0.5 * im[k] - 0.25 * (im[k - 1] + im[k + 1])
            P[k] = hr * hr + hi * hi
        lo, hi_ = self.k_lo, self.k_hi
        band = sorted(P[lo:hi_ + 1])
        floor = self.floor * band[len(band) // 10]
        cand = [k for k in range(lo, hi_ + 1) if P[k] > P[k - 1] and P[k] >= P[k + 1] and P[k] > floor
                and P[k] > self.prom * min(P[k - 2 if k > 2 else 1], P[k + 2])]
        cand.sort(key=lambda k: -P[k])  # stable: ties keep the lower bin first
        out: list = []
        for k in cand:
            if not P[k] > self.rel * P[cand[0]]:
                break
            a = math.sqrt(P[k])
            if P[k + 1] >= P[k - 1]:
                b = math.sqrt(P[k + 1])
                f = (k + (2.0 * b - a) / (a + b)) * self.df
            else:
                b = math.sqrt(P[k - 1])
                f = (k - (2.0 * b - a) / (a + b)) * self.df
            if all(abs(f - q) >= self.sep for q in out):
                out.append(f)
                if len(out) == self.n_max:
                    break
        return out

    def get_state(self) -> list:
        return (self.re + self.im + self.buf + [float(self.n)] + self.hp.get_state() + self.lp.get_state())

    def set_state(self, st) -> None:
        nb, W = len(self.re), self.W
        self.re, self.im = [float(x) for x in st[:nb]], [float(x) for x in st[nb:2 * nb]]
        self.buf = [float(x) for x in st[2 * nb:2 * nb + W]]
        self.n = int(st[2 * nb + W])
        i = 2 * nb + W + 1
        n = len(self.hp.get_state())
        self.hp.set_state(st[i:i + n])
        self.lp.set_state(st[i + n:])


def _cmul(ar, ai, br, bi):
    return ar * br - ai * bi, ar * bi + ai * br


def joint_gains(cs, sn, rs, r0, hs, q0):
    """(A17): current-estimate gains of one observer of N lines and a constant, error poles ``r_k e^{+-j w_k T}``
    and ``r0``, in closed form by partial fractions.

    ``cs``/``sn``: cos, sin of each ``w_k T``; ``hs``: each line's ``(Re q_k, -Im q_k)``; ``q0``: the DC gain.
    With ``D_i(l) = l^2 - 2 c_i l + 1`` and ``p(l) = (l - r0) prod_i (l^2 - 2 r_i c_i l + r_i^2)``, each line's
    ``alpha_k l_k + beta_k = p(l_k) / ((l_k - 1) prod_{i != k} D_i(l_k))`` at ``l_k = e^{j w_k T}``, the
    constant's ``h0 v3 = p(1) / prod_i 2 (1 - c_i)``; then ``v`` and ``L = A^T v`` as for one line (A8).
    Returns the lines' ``(l1, l2)`` and the constant's gain.  One line: (A8)'s gains (to rounding).
    """
    n = len(cs)
    out = []
    for k in range(n):
        c, s = cs[k], sn[k]
        l2r, l2i = c * c - s * s, 2.0 * c * s  # l_k^2
        pr, pi = c - r0, s
        dr, di = c - 1.0, s
        for i in range(n):
            pr, pi = _cmul(pr, pi, l2r - 2.0 * rs[i] * cs[i] * c + rs[i] * rs[i], l2i - 2.0 * rs[i] * cs[i] * s)
            if i != k:
                dr, di = _cmul(dr, di, l2r - 2.0 * cs[i] * c + 1.0, l2i - 2.0 * cs[i] * s)
        dd = dr * dr + di * di
        xr, xi = (pr * dr + pi * di) / dd, (pi * dr - pr * di) / dd
        alpha = xi / s
        b = xr / s  # (beta + c alpha) / s with beta = Re X - alpha c
        h1, h2 = hs[k]
        hh = h1 * h1 + h2 * h2
        v1 = (h1 * alpha + h2 * b) / hh
        v2 = (h2 * alpha - h1 * b) / hh
        out.append((c * v1 + s * v2, -s * v1 + c * v2))
    w = 1.0 - r0
    for i in range(n):
        w *= 1.0 - 2.0 * rs[i] * cs[i] + rs[i] * rs[i]
    for i in range(n):
        w /= 2.0 * (1.0 - cs[i])
    return out, w / q0


class _Section:
    """One line section of :class:`AdaptiveRejection` (A16): its tracker, band-pass, frequency, phasor, gate."""

    __slots__ = ("tr", "hp", "lp", "theta", "x1", "x2", "g", "active", "miss", "centre", "anchor", "hits")

    def __init__(self, tr, hp, lp):
        self.tr, self.hp, self.lp = tr, hp, lp
        self.theta = tr.theta
        self.x1 = self.x2 = self.g = 0.0
        self.active = False
        self.miss = self.hits = 0
        self.centre = self.anchor = 0.0

    def get_state(self) -> list:
        return (self.tr.get_state() + [self.tr.a_lo, self.tr.a_hi] + self.hp.get_state() + self.lp.get_state()
                + [self.theta, self.x1, self.x2, self.g, float(self.active), float(self.miss), self.centre, self.anchor,
                   float(self.hits)])

    def set_state(self, st) -> None:
        n = len(self.tr.get_state())
        self.tr.set_state(st[:n])
        self.tr.a_lo, self.tr.a_hi = float(st[n]), float(st[n + 1])
        i = n + 2
        m = len(self.hp.get_state())
        self.hp.set_state(st[i:i + m])
        self.lp.set_state(st[i + m:i + 2 * m])
        i += 2 * m
        self.theta, self.x1, self.x2, self.g = (float(x) for x in st[i:i + 4])
        self.active, self.miss, self.centre = bool(st[i + 4]), int(st[i + 5]), float(st[i + 6])
        self.anchor, self.hits = float(st[i + 7]), int(st[i + 8])


def _freq(num, den, z: complex) -> complex:
    zi = 1.0 / z
    # z ** k for k <= 100 is CPython's binary powering (no libm); beyond, its polar form, with fpmath's functions
    n = sum(c * (zi ** k if k <= 100 else fpmath.cpow_int(zi, k)) for k, c in enumerate(num))
    d = sum(c * (zi ** k if k <= 100 else fpmath.cpow_int(zi, k)) for k, c in enumerate(den))
    return n / d


class AdaptiveRejection:
    """One axis' disturbance compensation ``d_c`` (the observer protocol: ``update(y) -> d_c``, ``apply(u)``).

    Eq. (A11): ``d_c = (1 - g) d^_w + g (x1 + c + (1 - b) r_n + b r_w)``, ``r_n``, ``r_w`` what each RDOB holds
    besides the modelled line and constant; ``b`` the residual gate (A12)-(A13), the largest of its own and
    its ``peers``' (the other axes' rejections, set by :class:`AdaptiveController`).  With several sections
    active (A16) the lines come from the joint observer and the gate is the largest of the sections' and
    the gate on what all lines leave (A17): ``d_c = M + (1 - g) r_w + g ((1 - b) r_n + b r_w)``, ``M`` every
    line plus the constant.
    """

    def __init__(self, wide, narrow, qn, qw, p: AdaptiveParameters, motor: tuple):
        """``wide``/``narrow``: the RDOBs; ``qn``/``qw``: their Q filters ``(num, den)`` (z^-1 lists, including any
        encoder delay) for the line's complex gains; ``motor``: the nominal ``(K, tau)`` (the event detector's)."""
        from bilateral.control.filters import Filter

        dt = p.robust.dt
        self.event = EventDetector(*motor, p)
        self.wide, self.narrow = wide, narrow
        self.qn = (list(qn[0]), list(qn[1]))
        self.qw = (list(qw[0]), list(qw[1]))
        self.tracker = FrequencyTracker(p.f_init, p.f_min, p.f_max, p.rho_acquire, p.forget, p.p_max, p.power_tc, dt,
                                        rho_gate=p.rho_gate, shut_tc=p.shut_tc)
        self.rho, self.rho_acquire = p.rho, p.rho_acquire
        self.line = LineObserver(fpmath.exp(-dt / p.line_tc), fpmath.exp(-dt / p.dc_tc))
        self.r_lock, self.r_fast = self.line.r, fpmath.exp(-dt / p.line_tc_fast)
        self.qn0 = _freq(*self.qn, 1.0 + 0.0j).real  # DC gains (A7)
        self.qw0 = _freq(*self.qw, 1.0 + 0.0j).real
        self._hp, self._lp = _band_pass(p, dt)
        self.gate_on, self.gate_off = p.gate_on, p.gate_off
        self.g_beta = -fpmath.expm1(-dt / p.gate_tc)
        self.g_shut = -fpmath.expm1(-dt / p.shut_tc)
        self.f_beta = -fpmath.expm1(-dt / p.freq_tc)
        self.theta = self.tracker.theta
        self.g = 0.0
        self.d_c = 0.0
        # residual gate (A12)-(A13): the low band of r_w - r_n against its high band (encoder noise only)
        self._rl1 = Filter(*_first_order("low", p.resid_low_hz, dt))
        self._rl2 = Filter(*_first_order("low", p.resid_low_hz, dt))
        self._rh = Filter(*_first_order("high", p.resid_high_hz, dt))
        self.resid_on, self.resid_off, self.resid_max = p.resid_on, p.resid_off, p.resid_max
        self.b_beta = -fpmath.expm1(-dt / p.resid_tc)
        self.p_lo = self.p_hi = 0.0
        self.b = 0.0
        self.peers = ()
        # several lines (A14)-(A17): section 0 is the one-line mode's tracker, band-pass, frequency, phasor
        self.finder = LineFinder(p, dt) if p.lines > 1 else None
        self.sections = [_Section(self.tracker, self._hp, self._lp)]
        for _ in range(p.lines - 1):
            self.sections.append(_Section(
                FrequencyTracker(p.f_init, p.f_min, p.f_max, p.rho_acquire, p.forget, p.p_max, p.power_tc, dt,
                                 rho_gate=p.rho_gate, shut_tc=p.shut_tc),
                *_band_pass(p, dt)))
        self.sections[0].active = True
        self.multi = False
        self.f_lo_a, self.f_hi_a = self.tracker.a_lo, self.tracker.a_hi
        self.f_min, self.f_max = p.f_min, p.f_max
        self.peak_tol, self.peak_sep, self.reset_gate, self.band = p.peak_tol, p.peak_sep, p.peak_reset_gate, p.multi_band
        self.stale = max(1, int(round(p.peak_stale / p.peak_hop)))
        self.confirm = max(1, int(round(p.peak_confirm / p.peak_hop)))
        self.cands: list = []  # (anchor, hits) of the peaks no section has (A16)
        self.steady = p.peak_steady
        self.r_multi = fpmath.exp(-dt / p.multi_line_tc)
        self._th, self._tl = _band_pass(p, dt)  # the total gate's (A17)
        self.t_px = self.t_pe = self.t_pf = self.g_total = 0.0

    @property
    def frequency(self) -> float:
        """The tracked frequency (Hz) the line observer uses (A5c)."""
        return self.theta / (2 * math.pi * self.tracker.dt)

    def update(self, y: float) -> float:
        self.event.test(y)
        dw = self.wide.update(y)
        dn = self.narrow.update(y)
        if self.finder is None:
            return self._one_line(dw, dn)
        act = self._active()
        # what each section's line adds to d^_w now (the prior): its tracker is fed d^_w without the others
        hw = []
        used = 0.0
        for k in act:
            q = _freq(*self.qw, fpmath.cexpi(self._theta(k)))
            x1, x2 = self._phasor(k)
            hw.append(q.real * x1 - q.imag * x2)
            used += self._weight(k) * hw[-1]
        tot = sum(hw)
        self._total_gate(self.finder.update(dw), dw - used)
        d_c = self._lines(dw, dn, act, hw, tot) if self.multi else self._one_line(dw, dn)
        if self.finder.due:
            self._assign(self.finder.peaks())
        return d_c

    def _one_line(self, dw: float, dn: float) -> float:
        """One line (A3)-(A13)."""
        tr = self.tracker
        tr.rho = self.rho_acquire + (self.rho - self.rho_acquire) * self.g  # (A5b)
        tr.update(self._lp.step(self._hp.step(dw)))
        self.theta += self.f_beta * (tr.theta - self.theta)  # (A5c)
        th = self.theta
        z = fpmath.cexpi(th)  # cmath.exp(1j * th), the same bits everywhere
        qn = _freq(*self.qn, z)
        # the line is observed in d^_w, which sees it through Q_w ~ 1 (A7): off-line content leaks in least there;
        # its error poles move with the gate (A8c): fast while the estimate is not used, slow (less noise) once it is
        self.line.r = self.r_fast + (self.r_lock - self.r_fast) * self.g
        qw = _freq(*self.qw, z)
        x1, x2, x0 = self.line.update(dw, th, qw, self.qw0)
        # the part of the modelled disturbance (line + constant) each RDOB already holds: Re(Q (x1 + j x2)) + Q(1) c
        hx_n = qn.real * x1 - qn.imag * x2 + self.qn0 * x0
        hx_w = qw.real * x1 - qw.imag * x2 + self.qw0 * x0
        r_n, r_w = dn - hx_n, dw - hx_w  # the residuals (A12)
        b = self._residual_gate(r_n, r_w)
        self.g = self._gate(tr.ratio, self.g)
        g = self.g
        self.d_c = (1.0 - g) * dw + g * (x1 + x0 + (1.0 - b) * r_n + b * r_w)  # (A11)
        return self.d_c

    def _residual_gate(self, r_n: float, r_w: float) -> float:
        """(A12)-(A13): this axis' weight of Q_w's residual, then the largest of it and the peers' (A13b)."""
        delta = r_w - r_n
        lo = self._rl2.step(self._rl1.step(delta))
        hi = self._rh.step(delta)
        beta = self.tracker.beta
        self.p_lo += beta * (lo * lo - self.p_lo)
        self.p_hi += beta * (hi * hi - self.p_hi)
        rb = self.p_lo / self.p_hi if self.p_hi > 0.0 else 0.0
        tb = (rb - self.resid_on) / (self.resid_off - self.resid_on)
        tb = 0.0 if tb < 0.0 else self.resid_max if tb > 1.0 else self.resid_max * tb
        self.b += self.b_beta * (tb - self.b)  # (A13)
        b = self.b
        for peer in self.peers:  # one weight for all axes: their errors then cancel in the sync error (A13b)
            b = peer.b if peer.b > b else b
        return b

    def _gate(self, r: float, g: float) -> float:
        """(A9)-(A10b): a gate ``g`` one sample on from its power ratio ``r``; an event shuts it at once (A19)."""
        if self.event.alarm:
            return 0.0
        target = (self.gate_off - r) / (self.gate_off - self.gate_on)
        target = 0.0 if target < 0.0 else 1.0 if target > 1.0 else target
        return g + (self.g_shut if target < g else self.g_beta) * (target - g)  # (A10), shuts fast (A10b)

    # ---------------------------------------------------------- several lines (A14)-(A17)

    def _active(self) -> list:
        return [k for k, sec in enumerate(self.sections) if sec.active]

    def _theta(self, k: int) -> float:
        return self.theta if k == 0 else self.sections[k].theta

    def _phasor(self, k: int) -> tuple:
        return (self.line.x1, self.line.x2) if k == 0 else (self.sections[k].x1, self.sections[k].x2)

    def _own_gate(self, k: int) -> float:
        return self.g if k == 0 and not self.multi else self.sections[k].g

    def _weight(self, k: int) -> float:
        """A section's line in the compensation (A16): 1 once the finder has confirmed it, else its own gate."""
        sec = self.sections[k]
        return 1.0 if sec.hits >= self.confirm else self._own_gate(k)

    def _hz(self, k: int) -> float:
        return self._theta(k) / (2 * math.pi * self.tracker.dt)

    def _total_gate(self, x: float, rest: float) -> None:
        """(A17): the power of what every section's line leaves of ``d^_w`` over ``d^_w``'s (both band-passed);
        the gate ``g_total`` from it as (A10)-(A10b)."""
        e = self._tl.step(self._th.step(rest))
        beta = self.tracker.beta
        self.t_px += beta * (x * x - self.t_px)
        self.t_pe += beta * (e * e - self.t_pe)
        self.t_pf += self.tracker.beta_fast * (e * e - self.t_pf)
        self.g_total = self._gate(_power_ratio(self.t_px, self.t_pe, self.t_pf), self.g_total)

    def _lines(self, dw: float, dn: float, act: list, hw: list, tot: float) -> float:
        """Several sections: their trackers, the joint observer (A17), the compensation."""
        ths, gs = [], []
        ws = [self._weight(k) for k in act]
        for k, h in zip(act, hw):
            sec = self.sections[k]
            tr = sec.tr
            tr.rho = self.rho_acquire + (self.rho - self.rho_acquire) * sec.g  # (A5b)
            tr.update(sec.lp.step(sec.hp.step(dw - (tot - h))))
            th = self._theta(k)
            th += self.f_beta * (tr.theta - th)  # (A5c)
            if k == 0:
                self.theta = th
            else:
                sec.theta = th
            sec.g = self._gate(tr.ratio, sec.g)
            ths.append(th)
            gs.append(sec.g)
        zs = [fpmath.cexpi(th) for th in ths]
        qws = [_freq(*self.qw, z) for z in zs]
        qns = [_freq(*self.qn, z) for z in zs]
        gains, w = joint_gains([z.real for z in zs], [z.imag for z in zs], [self.r_multi] * len(act), self.line.r0,
                               [(q.real, -q.imag) for q in qws], self.qw0)
        xs = [self._phasor(k) for k in act]
        x0 = self.line.c
        eps = dw - self.qw0 * x0
        for q, (x1, x2) in zip(qws, xs):
            eps -= q.real * x1 - q.imag * x2
        x0 += w * eps
        M, hx_n, hx_w = x0, self.qn0 * x0, self.qw0 * x0
        for j, k in enumerate(act):
            l1, l2 = gains[j]
            x1, x2 = xs[j][0] + l1 * eps, xs[j][1] + l2 * eps
            wk = ws[j]
            M += wk * x1
            hx_n += wk * (qns[j].real * x1 - qns[j].imag * x2)
            hx_w += wk * (qws[j].real * x1 - qws[j].imag * x2)
            c, s_ = zs[j].real, zs[j].imag
            x1, x2 = c * x1 - s_ * x2, s_ * x1 + c * x2  # (A6)
            if k == 0:
                self.line.x1, self.line.x2 = x1, x2
            else:
                self.sections[k].x1, self.sections[k].x2 = x1, x2
        self.line.c = x0
        r_n, r_w = dn - hx_n, dw - hx_w  # (A12)
        b = self._residual_gate(r_n, r_w)
        g = self.g_total
        for gk in gs:
            g = gk if gk > g else g
        self.g = g
        self.d_c = M + (1.0 - g) * r_w + g * ((1.0 - b) * r_n + b * r_w)  # (A17)
        return self.d_c

    def _retune(self, k: int, f: float) -> None:
        sec = self.sections[k]
        tr = sec.tr
        tr.a = -2.0 * fpmath.cos(2 * math.pi * f * tr.dt)
        tr.P = tr.p_max
        if k == 0:
            self.theta = tr.theta
        else:
            sec.theta = tr.theta

    def _assign(self, peaks: list) -> None:
        """(A16): match the peaks to the sections, start free sections on the others, drop stale ones, and
        confine every tracker to its peak while several sections are active."""
        secs = self.sections
        matched: dict = {}
        free = []
        for f in peaks:
            best, dist = -1, 0.0
            for k in self._active():
                d = abs(self._hz(k) - f)
                if k not in matched and d <= max(self.peak_tol, 0.05 * f) and (best < 0 or d < dist):
                    best, dist = k, d
            if best < 0:
                free.append(f)
            else:
                matched[best] = f
        for k in self._active():
            sec = secs[k]
            sec.miss = 0 if k in matched else sec.miss + 1
            if k in matched:
                if abs(matched[k] - sec.anchor) <= self.steady:
                    sec.hits += 1
                else:
                    sec.anchor, sec.hits = matched[k], 0
        # the peaks no section has: candidates, promoted once found peak_confirm long within peak_steady
        cands = []
        for f in free:
            if any(abs(self._hz(k) - f) < self.peak_sep and self._own_gate(k) >= self.reset_gate
                   for k in self._active()):
                continue  # a locked section is near: its own tracker knows better
            best, dist = -1, 0.0
            for j, (anchor, _) in enumerate(self.cands):
                d = abs(f - anchor)
                if d <= self.steady and (best < 0 or d < dist):
                    best, dist = j, d
            if best < 0:
                cands.append([f, f, 0])
            else:
                anchor, hits = self.cands[best]
                self.cands[best] = (math.inf, 0)  # taken
                cands.append([f, anchor, hits + 1])
        self.cands = []
        for f, anchor, hits in cands:
            if hits < self.confirm:
                self.cands.append((anchor, hits))
                continue
            target = [k for k in self._active() if k not in matched and self._own_gate(k) < self.reset_gate]
            target = target or [k for k, sec in enumerate(secs) if not sec.active]
            if not target:
                self.cands.append((anchor, hits))
                continue
            k = target[0]
            sec = secs[k]
            if not sec.active:  # a fresh section: nothing of its last line
                sec.active = True
                sec.x1 = sec.x2 = sec.g = 0.0
                n = len(sec.tr.get_state())
                sec.tr.set_state([sec.tr.a, sec.tr.p_max] + [0.0] * (n - 2))
                sec.hp.set_state([0.0] * len(sec.hp.get_state()))
                sec.lp.set_state([0.0] * len(sec.lp.get_state()))
            self._retune(k, f)
            sec.miss = 0
            sec.anchor, sec.hits = anchor, hits  # confirmed: its line is used at once
            matched[k] = f
        act = self._active()
        for k in act[1:]:
            if secs[k].miss >= self.stale or any(abs(self._hz(k) - self._hz(j)) < self.peak_sep
                                                 for j in act if j < k and secs[j].active):
                secs[k].active = False
                secs[k].x1 = secs[k].x2 = secs[k].g = 0.0
                secs[k].hits = 0
        act = self._active()
        multi = len(act) > 1
        entering = multi and not self.multi
        if entering:
            secs[0].g = self.g  # section 0's own gate, the one-line mode's g
        elif self.multi and not multi:
            self.g = secs[0].g
        self.multi = multi
        dt = self.tracker.dt
        for k in act:
            tr = secs[k].tr
            if multi:
                if k in matched:
                    secs[k].centre = matched[k]
                elif entering:
                    secs[k].centre = self._hz(k)
                f = secs[k].centre
                tr.a_lo = -2.0 * fpmath.cos(2 * math.pi * max(f - self.band, self.f_min) * dt)
                tr.a_hi = -2.0 * fpmath.cos(2 * math.pi * min(f + self.band, self.f_max) * dt)
                tr.a = tr.a_lo if tr.a < tr.a_lo else tr.a_hi if tr.a > tr.a_hi else tr.a
            else:
                tr.a_lo, tr.a_hi = self.f_lo_a, self.f_hi_a

    def apply(self, u: float) -> None:
        self.wide.apply(u)
        self.narrow.apply(u)
        self.event.advance(u + self.d_c)

    def get_state(self) -> list:
        return (self.wide.get_state() + self.narrow.get_state() + self.tracker.get_state() + self.line.get_state()
                + self._hp.get_state() + self._lp.get_state() + self._rl1.get_state() + self._rl2.get_state()
                + self._rh.get_state() + [self.theta, self.g, self.d_c, self.p_lo, self.p_hi, self.b]
                + self.event.get_state() + self._lines_state())

    def _lines_state(self) -> list:
        if self.finder is None:
            return []
        out = self.finder.get_state()
        for sec in self.sections:
            out += sec.get_state()
        slots = [x for anchor, hits in self.cands for x in (anchor, float(hits))]
        slots += [0.0, -1.0] * (len(self.sections) - len(self.cands))  # hits -1: an empty slot
        return (out + self._th.get_state() + self._tl.get_state()
                + [self.t_px, self.t_pe, self.t_pf, self.g_total, float(self.multi)] + slots)

    def set_state(self, st) -> None:
        st = [float(x) for x in st]
        i = 0
        for part in (self.wide, self.narrow, self.tracker, self.line, self._hp, self._lp, self._rl1, self._rl2,
                     self._rh):
            n = len(part.get_state())
            part.set_state(st[i:i + n])
            i += n
        self.theta, self.g, self.d_c, self.p_lo, self.p_hi, self.b = st[i:i + 6]
        i += 6
        n = len(self.event.get_state())
        self.event.set_state(st[i:i + n])
        i += n
        if self.finder is None:
            return
        for part in (self.finder, *self.sections):
            n = len(part.get_state())
            part.set_state(st[i:i + n])
            i += n
        for part in (self._th, self._tl):
            n = len(part.get_state())
            part.set_state(st[i:i + n])
            i += n
        self.t_px, self.t_pe, self.t_pf, self.g_total = st[i:i + 4]
        self.multi = bool(st[i + 4])
        slots = st[i + 5:]
        self.cands = [(slots[j], int(slots[j + 1])) for j in range(0, len(slots), 2) if slots[j + 1] >= 0]


class AdaptiveController(robust.RobustController):
    """The robust mode's outer loop (eq. 33, 35, 37, Smith predictor) with :class:`AdaptiveRejection` per axis."""

    def __init__(self, design: AdaptiveDesign):
        from bilateral.control.observers import RDOB, InputDelayed

        design.params.validate()
        super().__init__(design.robust)
        p = design.params
        rd = design.robust
        m = p.robust.encoder_delay
        obs = []
        for i in range(len(rd.q_num)):
            wide = RDOB(rd.ks_num[i], rd.ks_den[i], rd.q_num[i], rd.q_den[i])
            narrow = RDOB(design.nks_num[i], design.nks_den[i], design.n_num[i], design.n_den[i])
            delay = [0.0] * m  # the encoder arrives m samples late: the line is seen through z^-m Q
            qn = (delay + list(design.n_num[i]), list(design.n_den[i]))
            qw = (delay + list(rd.q_num[i]), list(rd.q_den[i]))
            smith = self._smith[i].model  # the event detector's nominal motor is the Smith predictor's
            rej = AdaptiveRejection(wide, narrow, qn, qw, p, (smith.K, smith.tau))
            obs.append(InputDelayed(rej, m) if m else rej)
        self._obs = obs
        self.adaptive = design
        rej = self.rejection
        for r in rej:
            r.peers = tuple(o for o in rej if o is not r)

    @property
    def rejection(self) -> list:
        return [o.inner if hasattr(o, "inner") else o for o in self._obs]


def adaptive_controller(params: AdaptiveParameters = AdaptiveParameters(), n_axes: int = 2) -> AdaptiveController:
    return AdaptiveController(design_adaptive(params, n_axes))


def parameter_list(params: AdaptiveParameters = AdaptiveParameters()) -> dict:
    d = asdict(params)
    d.pop("robust")
    return d

