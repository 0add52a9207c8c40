"""Adaptive mode: the robust mode plus an online-tracked internal model of the dominant disturbance line.

The robust mode (:mod:`bilateral.control.robust`) rejects the input disturbance
with an H-infinity RDOB whose band was designed for bench-B (2.5 / 7.5 Hz); away
from it the residual ``(1 - Q) d`` grows and the band costs measurement noise.
This mode keeps the robust mode's outer loop unchanged -- Smith predictor,
2-DOF sliding-mode law with the bilateral coupling of eq. (33)/(35), reaching
law of eq. (37) with sat -- and replaces the per-axis observer by
:class:`AdaptiveRejection` (docs/adaptive.md, equation numbers (A1)-(A13)):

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
  misses), then partly (``resid_max`` = 0.6) from ``Q_w``.

RUN TIME: plain floats (no numpy); DESIGN TIME: :func:`design_adaptive`
(the RDOB syntheses, python-control + slycot through :mod:`bilateral.control.robust`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from bilateral.control import robust
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import nominal_motors
from bilateral.parameters.adaptive import ADAPTIVE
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
    )
    for name, ok, rule in relations:
        if not ok:
            raise ValueError(f"{n(name)} = {getattr(self, name)!r} must be {rule}")


AdaptiveParameters = declared_dataclass(
    "AdaptiveParameters", ADAPTIVE, __name__,
    "The adaptive layer's parameters, one field per :data:`bilateral.parameters.adaptive.ADAPTIVE` (defaults = "
    "the benchmark's ``adaptive`` variant); the outer loop and the broadband RDOB are ``robust``'s: the low-noise "
    "RDOB Q_n, the frequency tracker (A3)-(A5), the line observer (A6)-(A8), the gate (A9)-(A10), the residual "
    "gate (A12)-(A13).",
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
        pe = self.pe if self.pe > self.pf else self.pf
        return pe / self.px if self.px > 0.0 else 1.0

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
    its ``peers``' (the other axes' rejections, set by :class:`AdaptiveController`).
    """

    def __init__(self, wide, narrow, qn, qw, p: AdaptiveParameters):
        """``wide``/``narrow``: the RDOBs; ``qn``/``qw``: their Q filters ``(num, den)`` (z^-1 lists, including any
        encoder delay) for the line's complex gains."""
        from bilateral.control.filters import Filter

        dt = p.robust.dt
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
        self._hp = Filter(*_first_order("high", p.bp_low_hz, dt))
        self._lp = Filter(*_first_order("low", p.bp_high_hz, dt))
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

    @property
    def frequency(self) -> float:
        """The tracked frequency (Hz) the line observer uses (A5c)."""
        return self.theta / (2 * math.pi * self.tracker.dt)

    def update(self, y: float) -> float:
        dw = self.wide.update(y)
        dn = self.narrow.update(y)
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
        delta = r_w - r_n
        lo = self._rl2.step(self._rl1.step(delta))
        hi = self._rh.step(delta)
        beta = tr.beta
        self.p_lo += beta * (lo * lo - self.p_lo)
        self.p_hi += beta * (hi * hi - self.p_hi)
        rb = self.p_lo / self.p_hi if self.p_hi > 0.0 else 0.0
        tb = (rb - self.resid_on) / (self.resid_off - self.resid_on)
        tb = 0.0 if tb < 0.0 else self.resid_max if tb > 1.0 else self.resid_max * tb
        self.b += self.b_beta * (tb - self.b)  # (A13)
        b = self.b
        for peer in self.peers:  # one weight for all axes: their errors then cancel in the sync error (A13b)
            b = peer.b if peer.b > b else b
        r = tr.ratio
        target = (self.gate_off - r) / (self.gate_off - self.gate_on)
        target = 0.0 if target < 0.0 else 1.0 if target > 1.0 else target
        self.g += (self.g_shut if target < self.g else self.g_beta) * (target - self.g)  # (A10), shuts fast (A10b)
        g = self.g
        self.d_c = (1.0 - g) * dw + g * (x1 + x0 + (1.0 - b) * r_n + b * r_w)  # (A11)
        return self.d_c

    def apply(self, u: float) -> None:
        self.wide.apply(u)
        self.narrow.apply(u)

    def get_state(self) -> list:
        return (self.wide.get_state() + self.narrow.get_state() + self.tracker.get_state() + self.line.get_state()
                + self._hp.get_state() + self._lp.get_state() + self._rl1.get_state() + self._rl2.get_state()
                + self._rh.get_state() + [self.theta, self.g, self.d_c, self.p_lo, self.p_hi, self.b])

    def set_state(self, st) -> None:
        st = [float(x) for x in st]
        i = 0
        for part in (self.wide, self.narrow, self.tracker, self.line, self._hp, self._lp, self._rl1, self._rl2,
                     self._rh):
            n = len(part.get_state())
            part.set_state(st[i:i + n])
            i += n
        self.theta, self.g, self.d_c, self.p_lo, self.p_hi, self.b = st[i:i + 6]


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
            rej = AdaptiveRejection(wide, narrow, qn, qw, p)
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

