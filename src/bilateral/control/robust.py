"""Robust mode: bilateral sliding-mode predictive control that survives the sensor noise.

The paper's design (NSMP + RDOB, :mod:`bilateral.control.nsmp`) with the
weaknesses that make it fail on a noisy sensor removed (docs/robust-mode.md
has the measurements behind every change):

1. **Delay predictor with noise gain 1** -- a Smith predictor on the
   integrator-exact nominal model (:class:`bilateral.control.smith.SmithPredictor`)
   instead of the GPC predictor of eq. (22), whose F polynomial
   (~ [24, -36, 13]) multiplies the measurement noise by ~ 45.
2. **2-DOF sliding-mode law** -- the previewed reference is followed by a
   noise-free reference model (the "softened reference" of eq. 26-28 taken to
   its end: a trajectory the nominal plant can follow exactly,
   :class:`bilateral.control.smith.ReferenceModel`); the sliding surface is
   the predicted error with the bilateral coupling of eq. (33)/(35)::

       E_i = (theta_r - y^_i) + beta (y^_p - y^_i),     s_i = c E_i

   In deviation form, with x_i = theta_M,i - theta_r + (y_m,i - theta_M,i(k-d))
   (the Smith predictor's nominal-model deviation from the reference plus its
   measured mismatch), E_i = -(1+beta) x_i + beta x_p.
3. **Gentle increment law** -- the reaching law is imposed ``horizon`` (2)
   samples ahead with the correcting input held (GPC-style move blocking),
   so the correction is divided by the 2-step gain g_2 = 2 b0 + tau q K q
   (~ 1.0) instead of b0 (~ 0.3) and the B zero at -0.847 is *not* inverted
   (``horizon = 1`` inverts it, as eq. 39 does).
4. **Bilateral coupling that does something** -- solved jointly (as
   :mod:`bilateral.control.nsmp` does), the coupled surfaces with a *linear*
   reaching law are only a change of coordinates: beta cancels out of the
   control exactly.  Each axis therefore solves its own surface with the
   partner's correction unknown (eq. 39's per-axis reading) and the
   reaching-law gains multiplied by (1 + beta); then, linearised, the common
   (tracking) mode converges at rate k1 whatever beta, and the
   synchronisation mode (theta_s - theta_I) at k1 (1 + 2 beta).  With
   ``horizon = 1`` this per-axis solve is unstable for every beta > 0
   (spectral radius 1.12 at beta = 0.25, 1.55 at beta = 1, measured by
   :func:`correction_loop_radius`), hence the validation; with
   ``horizon >= 2`` it is stable up to beta = 8 at least.
5. **Bounded continuous switching** -- the NMRL (eq. 37) with ``sat(s/phi)``
   in place of sgn/fal, and the decrement clamped so that the target never
   crosses the surface (``|h dec| <= |s|``).
6. **RDOB designed for the disturbance band** -- the same H-infinity S/KS
   synthesis (:mod:`bilateral.control.hinf`) with a higher-order W_S
   (``ws_order``, corner ``ws_band_hz``, :func:`ws_weight`) instead of eq.
   58's first-order weight: |1 - Q| = 8e-4 at 2.5 Hz (scan mirror) and 5e-3
   at 7.5 Hz (detector) instead of 0.10 and 0.30.  Designed on the
   integrator-exact model.

DESIGN TIME: :func:`design_robust` (python-control + slycot through
:mod:`bilateral.control.hinf`).  RUN TIME: :class:`RobustController`, plain
floats (the observers are :class:`bilateral.control.observers.RDOB`).
:class:`RobustParameters` is the flat parameter list (every field a float or
an int), i.e. what becomes the FMU's parameters.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from bilateral.control.interface import AxisController, parts_state, set_parts_state
from bilateral.control.smith import NominalModel, ReferenceModel, SmithPredictor
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import axis_value, nominal_motors
from bilateral.parameters.robust import ROBUST
from bilateral.plants.fpmath import pow_pair as _pow_pair


def _validate(self, names: dict | None = None) -> None:
    """Raise ValueError naming the first bad field (``names`` maps fields to other names, e.g. the FMU's)."""
    ROBUST.check(self, names)
    n = (lambda f: names.get(f, f)) if names else (lambda f: f)
    if self.horizon == 1 and self.beta > 0:
        raise ValueError(f"{n('horizon')} = 1 with {n('beta')} > 0: the per-axis solve of the coupled surfaces "
                         f"is unstable (see correction_loop_radius); use {n('horizon')} >= 2 or {n('beta')} = 0")


RobustParameters = declared_dataclass(
    "RobustParameters", ROBUST, __name__,
    "Every parameter of the robust mode, one field per :data:`bilateral.parameters.robust.ROBUST` (defaults = the "
    "benchmark's ``robust`` variant): nominal models (identify(eq. 57), identify(eq. 62)), bilateral coupling "
    "(eq. 33), sliding surface and reaching law (eq. 35, 37 with sat), Smith predictor, RDOB weights per axis.",
    validate=_validate)


@dataclass(frozen=True)
class RobustDesign:
    """Parameters plus the synthesised RDOB filters (z^-1 coefficient lists, one entry per axis)."""

    params: RobustParameters
    q_num: tuple
    q_den: tuple
    ks_num: tuple
    ks_den: tuple
    gamma: tuple = ()
    s_at_band: tuple = field(default=(), repr=False)  # |1 - Q| at 2.5 and 7.5 Hz per axis
    rdob: tuple = field(default=(), repr=False)  # AxisRDOB per axis (design checks)


def ws_weight(order: int, band_hz: float, lf: float, hf: float, dt: float):
    """The higher-order W_S of the robust RDOB: Tustin of the s-domain weight, as a
    :class:`bilateral.control.hinf.Cascade` of its first-order section.

    ``W_S(s) = ((s / hf^(1/n) + wb) / (s + wb lf^(1/n)))^n``: gain 1/lf at low
    frequency, 1/hf at high frequency, crossing 1 near ``band_hz``; n = 1 is
    the shape of eq. (9).  Tustin's ``s = (2/T)(1 - z^-1)/(1 + z^-1)`` maps the n-th power of a section
    to the n-th power of its image, so the section is discretised in closed form and kept a section
    (the multiplied-out 6th-order polynomials made SB10DD fail far above gamma_opt, docs/designs.md).
    """
    import math

    from bilateral.control.hinf import Cascade

    n = int(order)
    wb = 2 * math.pi * band_hz
    c, h, low = 2.0 / dt, hf ** (1.0 / n), wb * lf ** (1.0 / n)
    num, den = (c / h + wb, wb - c / h), (c + low, low - c)
    return Cascade((num[0] / den[0], num[1] / den[0]), (1.0, den[1] / den[0]), n)


@dataclass(frozen=True)
class AxisRDOB:
    """One axis' robust RDOB: filters (z^-1 lists), gamma, and the checks of the design."""

    q_num: tuple
    q_den: tuple
    ks_num: tuple
    ks_den: tuple
    gamma: float
    gamma_opt: float
    radius: float  # largest |pole| of Q, KS
    s_2_5: float  # |1 - Q| at 2.5 Hz
    s_7_5: float  # |1 - Q| at 7.5 Hz
    q_h2: float  # ||Q||_2: encoder noise -> output
    ks_h2: float  # ||KS||_2: encoder noise -> control
    fit_error: float  # max error of the realised S, KS vs the state-space design, f >= 0.5 Hz (S: relative to max(|S|, 1e-3))


def _zinv(p, z):
    import numpy as np

    return np.polyval(np.asarray(p, float)[::-1], 1.0 / z)


def _zinv_exact(p, z):
    """p(z^-1) in extended precision: the realised filters' poles cluster near z = 1, where double
    evaluation of the polynomial loses ~1e-5 of |S| ~ 1e-5 (the check would measure its own round-off)."""
    import numpy as np

    zi = 1.0 / np.asarray(z, dtype=np.clongdouble)
    acc = np.zeros_like(zi)
    for c in np.asarray(p, dtype=np.longdouble)[::-1]:
        acc = acc * zi + c
    return acc.astype(complex)


REALISATION_TOLS = (1e-4, 0.0)
"""The realisations :func:`design_rdob_axis` tries in turn (the tolerance of
:func:`bilateral.control.hinf.rdob_filters`' division of the cancelled plant poles; 0: none divided)."""


def _h2(num, den, n=20000) -> float:
    import numpy as np
    from scipy.signal import lfilter

    x = np.zeros(n)
    x[0] = 1.0
    return float(np.sqrt(np.sum(lfilter(num, den, x) ** 2)))


def wks_weight(wks: float, corner_hz: float, ratio: float, dt: float):
    """W_KS: the constant ``wks`` (ratio 1), or ``wks (1 + s/w1)/(1 + s/(ratio w1))`` (Tustin), w1 = 2 pi corner_hz:
    gain wks at low frequency rising to ``ratio * wks`` above the corner (penalises noise -> control there)."""
    import math

    import control

    from bilateral.control.polynomials import from_tf

    if ratio == 1.0:
        return float(wks)
    s = control.tf("s")
    w1 = 2 * math.pi * corner_hz
    num, den = from_tf(control.c2d(wks * (1 + s / w1) / (1 + s / (ratio * w1)), dt, "tustin"))
    return [float(x) for x in num], [float(x) for x in den]


_GAMMA_OPT: dict = {}
"""gamma_opt of each S/KS problem bisected in this process (a design tool tries several gamma margins)."""

BISECTION_WINDOW = 5e-3
"""Relative window over which a band design's bisection bridges SB10DD's scattered failures above the optimum
(:func:`bilateral.control.hinf.is_feasible`): measured, they sit single, 0.2-0.5 % apart."""


def design_rdob_axis(K: float, tau: float, order: int, band_hz: float, lf: float, hf: float, wks: float,
                     dt: float = 0.002, gamma_margin: float = 1.05, wks_corner_hz: float = 50.0,
                     wks_ratio: float = 1.0, gamma: float | None = None) -> AxisRDOB:
    """The robust RDOB of one axis on the integrator-exact model.

    The H-infinity S/KS problem of :mod:`bilateral.control.hinf` (same
    generalized plant, same eps/delta regularisation, SB10DD) with the
    higher-order W_S of :func:`ws_weight`; gamma = ``gamma_margin`` x the
    optimum found by bisection (raised by 5 % steps if SB10DD reports
    numerical difficulties there); ``gamma`` given: synthesise at that gamma (how
    ``python -m bilateral.designs verify`` repeats a committed design).  The controller is turned into the RDOB
    filters Q = GK/(1+GK), KS = K/(1+GK) with
    :func:`bilateral.control.hinf.rdob_filters`.

    Why not :func:`bilateral.control.hinf.design_rdob` directly: its final
    check evaluates ``W_S (1 - Q)`` from the realised coefficients, and with
    a W_S whose low-frequency gain is 1e4-1e5 the ~1e-6 relative round-off of
    the coefficients (from the near pole-zero cancellations) is amplified
    into a spurious "achieved norm exceeds gamma" below 1 Hz, where |S| is
    ~1e-5.  Here the realised S and KS are instead checked against the
    state-space design for f >= 0.5 Hz (``fit_error``, the error of S
    relative to max(|S|, 1e-3)) and the filters'
    poles against the unit circle.
    """
    import numpy as np

    from bilateral.control import hinf
    from bilateral.control.smith import NominalModel

    a, b = NominalModel(K, tau, dt).ab
    ws = ws_weight(order, band_hz, lf, hf, dt)
    wks = wks_weight(wks, wks_corner_hz, wks_ratio, dt)
    ws_r, wks_r = hinf.weights(ws, wks, hinf.EPS_DEFAULT)
    P = hinf.generalized_plant(a, b, ws_r, wks_r, dt, hinf.DELTA_DEFAULT)
    key = (K, tau, order, band_hz, lf, hf, repr(wks), dt, wks_corner_hz, wks_ratio)
    if key not in _GAMMA_OPT:  # the bisection does not depend on gamma_margin: once per problem
        _GAMMA_OPT[key] = hinf.gamma_bisection(P, rtol=1e-3, window=BISECTION_WINDOW)[1]
    hi = _GAMMA_OPT[key]
    g0 = gamma_margin * hi if gamma is None else float(gamma)
    # the first success on gamma_margin x gamma_opt, then within the bisection's window (its scattered
    # failures, hinf.is_feasible), then in 5 % steps
    steps = [1.0] if gamma is not None else \
        [1.0 + j * BISECTION_WINDOW / 4.0 for j in range(5)] + [1.05 ** k for k in range(1, 20)]
    for step in steps:
        g = g0 * step
        try:
            Kss = hinf.hinf_synthesis(P, g)
            break
        except hinf.HinfInfeasible:
            continue
    else:
        raise hinf.HinfInfeasible(f"no admissible controller between {g0} and {g}")
    kn, kd = hinf.controller_coeffs(Kss)
    f = np.geomspace(0.5, 0.499 / dt, 400)
    z = np.exp(2j * np.pi * f * dt)
    Gz = _zinv(np.concatenate([[0.0], b]), z) / _zinv(a, z)
    Kz = np.array([complex(np.squeeze(Kss(zz))) for zz in z])
    S = 1.0 / (1.0 + Gz * Kz)
    KSz = Kz * S

    def realise(tol):
        qn, qd, ksn, ksd = hinf.rdob_filters(a, b, kn, kd, tol=tol)
        Qt = _zinv_exact(qn, z) / _zinv_exact(qd, z)
        KSt = _zinv_exact(ksn, z) / _zinv_exact(ksd, z)
        fit = float(max(np.max(np.abs((1.0 - Qt) - S) / np.maximum(np.abs(S), 1e-3)),
                        np.max(np.abs(KSt - KSz) / np.abs(KSz))))
        return fit, (qn, qd, ksn, ksd)

    # the realisation: the plant poles the controller nearly cancels divided out (rdob_filters' 1e-4), or,
    # where that division is not accurate enough (a slow or strong motor: the cancellation is off by ~1e-5
    # and the loop's poles cluster near z = 1, docs/retarget.md), kept: one tap more, the same S and KS
    for tol in REALISATION_TOLS:
        fit, (qn, qd, ksn, ksd) = realise(tol)
        if fit <= 1e-2:
            break
    radius = float(np.max(np.abs(hinf.roots_in_z(qd))))
    if not radius < 1.0:
        raise hinf.HinfInfeasible(f"RDOB filters unstable (pole radius {radius})")
    if fit > 1e-2:
        raise hinf.HinfInfeasible(f"realised RDOB filters deviate from the design by {fit:.2g}")
    z2 = np.exp(2j * np.pi * np.array([2.5, 7.5]) * dt)
    s_band = np.abs(1.0 - _zinv(qn, z2) / _zinv(qd, z2))
    lst = lambda xs: tuple(float(x) for x in xs)  # noqa: E731
    return AxisRDOB(q_num=lst(qn), q_den=lst(qd), ks_num=lst(ksn), ks_den=lst(ksd), gamma=float(g),
                    gamma_opt=float(hi), radius=radius, s_2_5=float(s_band[0]), s_7_5=float(s_band[1]),
                    q_h2=_h2(qn, qd), ks_h2=_h2(ksn, ksd), fit_error=fit)


def design_robust(p: RobustParameters = RobustParameters(), n_axes: int = 2) -> RobustDesign:
    import warnings

    p.validate()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = [axis_rdob(p, axis) for axis in range(n_axes)]
    lst = lambda xs: tuple(float(x) for x in xs)  # noqa: E731
    return RobustDesign(
        params=p,
        q_num=tuple(lst(d.q_num) for d in ds), q_den=tuple(lst(d.q_den) for d in ds),
        ks_num=tuple(lst(d.ks_num) for d in ds), ks_den=tuple(lst(d.ks_den) for d in ds),
        gamma=tuple(float(d.gamma) for d in ds),
        s_at_band=tuple((d.s_2_5, d.s_7_5) for d in ds),
        rdob=tuple(ds),
    )


def axis_rdob(p, axis: int) -> AxisRDOB:
    """The band-designed RDOB of one axis (0 = scan mirror) for any parameters carrying the robust mode's
    per-axis model and weight fields (``K_s, tau_s, ws_order_s, ..., K_I, ...``, ``dt``, ``gamma_margin``); cached."""
    f = lambda name: axis_value(p, name, axis)  # noqa: E731  (this axis' field)
    return _cached_rdob(K=f("K"), tau=f("tau"), order=f("ws_order"), band_hz=f("ws_band_hz"), lf=f("ws_lf"),
                        hf=f("ws_hf"), wks=f("wks"), dt=p.dt, gamma_margin=p.gamma_margin)


def _cached_rdob(**kw) -> AxisRDOB:
    """:func:`design_rdob_axis` for ``kw``: the committed design (:mod:`bilateral.designs`, kind ``band-rdob``,
    docs/designs.md) or, for weights or a motor the project does not ship, a fresh synthesis (memoised)."""
    from dataclasses import asdict

    from bilateral import designs

    inputs = {k: (int(v) if k == "order" else float(v)) for k, v in kw.items()}
    return designs.design("band-rdob", inputs, lambda: design_rdob_axis(**inputs), asdict,
                          lambda data: AxisRDOB(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}))


TUNABLE_GAINS = tuple(n for n in ROBUST.tunable if n != "beta")
"""Reaching-law parameters :meth:`RobustController.set_gains` changes while running (and ``beta``)."""


def _sat(x: float) -> float:
    return 1.0 if x > 1.0 else -1.0 if x < -1.0 else x


class RobustController(AxisController):
    """Run time of the robust mode for one or two axes (plain floats)."""

    def __init__(self, design: RobustDesign):
        from bilateral.control.observers import RDOB, InputDelayed, NoObserver

        p = design.params
        p.validate()
        n_axes = len(design.q_num)
        super().__init__(n_axes, p.divergence_bound)
        self.design = design
        self.p = p
        models = nominal_motors(p, n_axes)
        self._smith = [SmithPredictor(K, tau, p.delay, p.dt, p.mismatch_pole) for K, tau in models]
        self._ref = [ReferenceModel(K, tau, p.dt) for K, tau in models]
        if p.observer:
            self._obs = [RDOB(design.ks_num[i], design.ks_den[i], design.q_num[i], design.q_den[i])
                         for i in range(n_axes)]
        else:
            self._obs = [NoObserver() for _ in range(n_axes)]
        if p.encoder_delay:  # the encoder arrives late: compare it with an equally delayed input history
            self._obs = [InputDelayed(ob, p.encoder_delay) for ob in self._obs]
        h = int(p.horizon)
        self._h = h
        # h-step response of theta to a held input: g_h, and of the free motion (theta, omega)
        self._gh = []
        self._free = []
        for sp in self._smith:
            m = sp.model
            # theta(k+h) = theta + cw omega + g_h v for the input v held over the h samples
            cw, pw = 0.0, 1.0
            for _ in range(h):
                cw += m.a12 * pw
                pw *= m.p
            m0 = type(m)(m.K, m.tau, m.dt)
            for _ in range(h):
                m0.advance(1.0)
            self._gh.append(m0.theta)
            self._free.append(cw)
        self.beta = float(p.beta) if n_axes == 2 else 0.0
        self._uc = [0.0] * n_axes  # the sliding-mode correction of the previous sample

    def set_beta(self, beta: float, names: dict | None = None) -> None:
        """Change the coupling gain from the next sample on (validated as :meth:`RobustParameters.validate`,
        whose ``names`` it takes)."""
        ROBUST["beta"].check(beta, (names or {}).get("beta"))
        self._replace_params(names, beta=float(beta))
        self.beta = float(beta) if self.n_axes == 2 else 0.0

    def set_gains(self, axis: int | None = None, names: dict | None = None, **changes) -> None:
        """Change reaching-law gains (any of :data:`TUNABLE_GAINS`, shared by both axes: ``axis`` None)
        from the next sample on."""
        if axis is not None:
            raise ValueError("the robust mode's gains are shared by both axes: give no axis")
        bad = set(changes) - set(TUNABLE_GAINS)
        if bad:
            raise ValueError(f"{', '.join(sorted(bad))} cannot be changed while running")
        self._replace_params(names, **{k: float(v) for k, v in changes.items()})

    def _replace_params(self, names, **changes) -> None:
        from dataclasses import replace

        p = replace(self.p, **changes)
        p.validate(names)
        self.p = p
        self.design = replace(self.design, params=p)

    @property
    def _gain(self) -> float:
        """(1 + beta): the per-axis solve divides the tracking mode's rate by it (see the module doc)."""
        return 1.0 + self.beta

    def _decrement(self, s: float) -> float:
        """(1+beta) T (k1 s + (k2 |s|^a1 + k3 |s|^a2) sat(s/phi)), clamped to |h dec| <= |s|."""
        p = self.p
        a = abs(s)
        p1, p2 = _pow_pair(a, p.alpha1, p.alpha2)  # |s|^a1, |s|^a2 (bl_pow's bits, log2 |s| once)
        dec = self._gain * p.dt * (p.k1 * s + (p.k2 * p1 + p.k3 * p2) * _sat(s / p.phi))
        lim = a / self._h
        return lim if dec > lim else -lim if dec < -lim else dec

    def _step(self, yr, yr_next, y_meas, enc):
        n = self.n_axes
        h = self._h
        beta = self.beta
        c = self.p.c
        y_hat, th_r, u_ff, dev_free = [], [], [], []
        for i in range(n):
            sp = self._smith[i]
            y_hat.append(sp.predict(y_meas[i]))
            tr, wr, uff = self._ref[i].step(yr_next)
            th_r.append(tr)
            u_ff.append(uff)
            # free h-step deviation of the nominal model from the reference model, input u_ff only:
            # the reference model reaches theta_r(k+h) with u_ff held as well -> difference of free motions
            m = sp.model
            dev_free.append((m.theta - tr) + self._free[i] * (m.omega - wr))
        # Deviations from the reference trajectory, x_i = theta_M,i - theta_r + mismatch_i (so that
        # theta_r - y^_i = -x_i), now and h samples ahead with the input held (X_i = free part).
        mis = [y_hat[i] - self._smith[i].model.theta for i in range(n)]
        x_now = [(self._smith[i].model.theta - th_r[i]) + mis[i] for i in range(n)]
        x_free = [dev_free[i] + mis[i] for i in range(n)]
        s_now, uc = [], []
        g = self._gh
        for i in range(n):
            pi = 1 - i if n == 2 else i
            # eq. (33)/(35): E_i = (theta_r - y^_i) + beta (y^_p - y^_i) = -(1+beta) x_i + beta x_p
            e = -(1.0 + beta) * x_now[i] + beta * x_now[pi]
            s = c * e
            target = (s - h * self._decrement(s)) / c  # E_i(k+h) demanded by the reaching law
            s_now.append(s)
            # per-axis solve of eq. (39): E_i(k+h) = -(1+beta)(X_i + g_i uc_i) + beta X_p
            uc.append((-(1.0 + beta) * x_free[i] + beta * x_free[pi] - target) / ((1.0 + beta) * g[i]))
        out = []
        for i in range(n):
            uf = u_ff[i] + uc[i]
            d_hat = self._obs[i].update(enc[i])
            u = uf - d_hat
            self._obs[i].apply(u)
            self._smith[i].advance(uf)
            out.append([u, uf, d_hat, y_hat[i], s_now[i]])
        self._uc = uc
        return out

    def _get_state(self):
        return {**parts_state(smith=self._smith, ref=self._ref, obs=self._obs), "uc": list(self._uc),
                "beta": self.beta}

    def _set_state(self, st) -> None:
        set_parts_state(st, smith=self._smith, ref=self._ref, obs=self._obs)
        self._uc = [float(x) for x in st["uc"]]
        self.beta = float(st["beta"])


def robust_controller(params: RobustParameters = RobustParameters(), n_axes: int = 2) -> RobustController:
    return RobustController(design_robust(params, n_axes))


def correction_loop_radius(p: RobustParameters = RobustParameters()) -> float:
    """Spectral radius of :func:`correction_loop_poles` (< 1: the correction loop is stable)."""
    import numpy as np

    return float(np.max(np.abs(correction_loop_poles(p))))


def correction_loop_poles(p: RobustParameters = RobustParameters()):
    """Poles of the linearised correction loop (nominal plants, no noise, no mismatch).

    State ``[dtheta_s, domega_s, dtheta_I, domega_I]``: the nominal models'
    deviation from the reference model under the per-axis solve of the
    reaching law (linear part k1 only).  With ``horizon = 1`` (exact
    one-step inversion, eq. 39) the B zero shows up as a pole at -0.847 (-0.824
    for the detector); with ``horizon = 2`` it does not.  DESIGN TIME (numpy).
    """
    import numpy as np

    from bilateral.control.smith import NominalModel

    ms = [NominalModel(K, tau, p.dt) for K, tau in nominal_motors(p)]
    h, beta = int(p.horizon), float(p.beta)
    cw, g = [], []
    for m in ms:
        cw.append(sum(m.a12 * m.p ** j for j in range(h)))
        m0 = NominalModel(m.K, m.tau, m.dt)
        for _ in range(h):
            m0.advance(1.0)
        g.append(m0.theta)
    M = np.zeros((4, 4))
    for col in range(4):
        x = np.zeros(4)
        x[col] = 1.0
        th, om = [x[0], x[2]], [x[1], x[3]]
        X = [th[i] + cw[i] * om[i] for i in range(2)]
        new = []
        for i in range(2):
            q = 1 - i
            E = -(1.0 + beta) * th[i] + beta * th[q]
            tgt = (1.0 - (1.0 + beta) * h * p.dt * p.k1) * E
            uc = (-(1.0 + beta) * X[i] + beta * X[q] - tgt) / ((1.0 + beta) * g[i])
            m = ms[i]
            new += [th[i] + m.a12 * om[i] + m.b1 * uc, m.p * om[i] + m.b2 * uc]
        M[:, col] = new
    return np.linalg.eigvals(M)


def parameter_list(params: RobustParameters = RobustParameters()) -> dict:
    """The flat parameter list (name -> default), e.g. for an FMU's model description."""
    return asdict(params)


FILTER_MATCH_RTOL = 1e-9
"""Largest relative residual of Q (a) ks_den = z^-1 b KS q_den accepted by :func:`check_filters`
(the synthesised filters meet it to ~1e-16; a 0.1 % change of K breaks it by 1e-3)."""


def _conv(a, b) -> list[float]:
    out = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def filter_residual(params: RobustParameters, axis: int, q_num, q_den, ks_num, ks_den) -> float:
    """Relative residual of the RDOB identity Q = G KS on the nominal model of ``axis`` (0 = scan mirror):
    ``max |q_num a ks_den - z^-1 b ks_num q_den| / max |coefficient|``.  ~1e-16 for filters synthesised
    for this model; large when K, tau or dt changed without new filters."""
    K, tau = nominal_motors(params)[axis]
    a, b = NominalModel(K, tau, params.dt).ab
    lhs = _conv(_conv(list(q_num), list(a)), list(ks_den))
    rhs = _conv(_conv([0.0, *b], list(ks_num)), list(q_den))
    n = max(len(lhs), len(rhs))
    lhs += [0.0] * (n - len(lhs))
    rhs += [0.0] * (n - len(rhs))
    scale = max(max(abs(x) for x in lhs), max(abs(x) for x in rhs))
    return max(abs(x - y) for x, y in zip(lhs, rhs)) / scale if scale > 0 else 0.0


def check_filters(params: RobustParameters, axis: int, q_num, q_den, ks_num, ks_den, coefficient, model,
                  synthesise: str = "design_robust(RobustParameters(...))") -> None:
    """RUN TIME: ValueError unless one axis' RDOB filters (no synthesis, python-control not needed) have a
    non-zero leading denominator coefficient, a strictly proper Q, Q = G KS on the axis' nominal model
    (:data:`FILTER_MATCH_RTOL`) and stable poles.  ``coefficient(poly, k)`` names a coefficient,
    ``model`` the nominal model's parameters and ``synthesise`` how to make matching filters in the
    messages (e.g. the FMU's names and mapping)."""
    for poly, c in (("q_den", q_den), ("ks_den", ks_den)):
        if c[0] == 0.0:
            raise ValueError(f"{coefficient(poly, 0)} must be non-zero (the RDOB filter denominator)")
    if q_num[0] != 0.0:
        raise ValueError(f"{coefficient('q_num', 0)} = {q_num[0]!r} must be 0 (Q = GK/(1+GK) is strictly proper)")
    r = filter_residual(params, axis, q_num, q_den, ks_num, ks_den)
    if not r <= FILTER_MATCH_RTOL:
        raise ValueError(
            f"{coefficient('*', None)} do not belong to the nominal model {model} (Q != G KS, relative "
            f"residual {r:.3g} > {FILTER_MATCH_RTOL:g}): synthesise them for that model with {synthesise}")
    import numpy as np

    for poly, c in (("q_den", q_den), ("ks_den", ks_den)):
        radius = float(np.max(np.abs(np.roots(c)))) if len(c) > 1 else 0.0
        if not radius < 1.0:
            raise ValueError(f"{coefficient(poly, '*')}: the RDOB filter is unstable (pole radius {radius:.6g})")
