"""The linear-optimal reference of the benchmark: per-axis Kalman filter + LQR (LQG).

Per axis, the nominal motor (integrator-exact ZOH of ``K/(s(tau s+1))``, see
:mod:`bilateral.control.smith`) is augmented with

- a *generic* input-disturbance model, a chain of ``dist_order`` discrete
  integrators driven by white noise of variance ``q_dist`` (order 2 = an
  integrated random walk: the disturbance is modelled as "smooth", nothing
  about 2.5 or 7.5 Hz is built in), and
- the ``delay`` (10) delay states of the position measurement,

and both measurements are used: the undelayed encoder ``theta(k) + v_enc``
and the delayed position ``theta(k - d) + v_meas`` (variances ``r_enc``,
``r_meas``).  A small process noise ``q_omega`` on the velocity stands for
model error.  The stationary Kalman gain comes from ``control.dlqe`` (in its
filter/"current estimate" form ``M = P C' (C P C' + R)^-1``).

Control: ``u = u_ff - K_lqr (x^ - x_r) - d^``, with ``x_r, u_ff`` from the
noise-free reference model (:class:`bilateral.control.smith.ReferenceModel`,
one-sample preview) and the disturbance estimate cancelled (it enters like
the input).  ``K_lqr`` from ``control.dlqr`` on the two axes jointly with
cost ``sum q_pos e_i^2 + q_vel ev_i^2 + r_u u_i^2 + q_sync (e_s - e_I)^2``
(``q_sync = 0`` gives two independent axes).

DESIGN TIME (:func:`design_lqg`) needs python-control; the run-time class
:class:`LQGController` uses plain floats only and takes the flat
:class:`LQGDesign` (every entry a float or a list of floats).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bilateral.control.interface import AxisController, matvec, parts_state, set_parts_state
from bilateral.control.smith import NominalModel, ReferenceModel
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import axis_name, axis_value, nominal_motors
from bilateral.parameters.baselines import LQG


LQGParameters = declared_dataclass(
    "LQGParameters", LQG, __name__,
    "Flat design parameters, one field per :data:`bilateral.parameters.baselines.LQG` (the defaults are the "
    "benchmark's ``lqg`` variant).")


ORACLE = dict(q_dist_s=1e-16, q_dist_I=1e-16, q_osc=1e-9)
"""The lqg-oracle's own intensities (with ``osc_hz_*`` = the true disturbance frequencies): the generic
disturbance chain only has to carry what the oscillator does not (docs/adaptive.md)."""


@dataclass(frozen=True)
class LQGAxisDesign:
    K: float
    tau: float
    A: list = field(repr=False)  # n x n rows
    B: list = field(repr=False)  # n
    M: list = field(repr=False)  # n x 2: gains on (encoder, delayed measurement) innovations
    poles_est: list = field(repr=False)


@dataclass(frozen=True)
class LQGDesign:
    params: LQGParameters
    axes: tuple
    K_lqr: list  # 2 x 4 rows (or 1 x 2 for one axis): u_i = -K_lqr[i] . [e_s, ev_s, e_I, ev_I]
    poles_cl: list = field(repr=False)
    lines: tuple = ()  # per axis the internal sine models' frequencies (Hz); () = each axis' osc_hz (0: none)


def _axis_lines(p, lines, i) -> tuple:
    """The frequencies (Hz) of axis i's internal sine models: ``lines[i]`` if given, else ``(osc_hz,)`` or ()."""
    if lines:
        return tuple(float(f) for f in lines[i])
    f = axis_value(p, "osc_hz", i)
    return (f,) if f > 0.0 else ()


def _axis_matrices(K, tau, dt, delay, dist_order, osc_hz=()):
    """State [theta, omega, dist chain (nd), delay line (delay), one oscillator (2 states) per frequency of
    ``osc_hz``]."""
    import math

    import numpy as np

    m = NominalModel(K, tau, dt)
    nd = dist_order
    no = 2 * len(osc_hz)
    n = 2 + nd + delay + no
    A = np.zeros((n, n))
    B = np.zeros(n)
    A[0, 0], A[0, 1], A[1, 1] = 1.0, m.a12, m.p
    B[0], B[1] = m.b1, m.b2
    if nd:
        A[0, 2], A[1, 2] = m.b1, m.b2
        for j in range(nd):
            A[2 + j, 2 + j] = 1.0
            if j + 1 < nd:
                A[2 + j, 3 + j] = 1.0
    z0 = 2 + nd
    for j in range(delay):
        A[z0 + j, 0 if j == 0 else z0 + j - 1] = 1.0
    C = np.zeros((2, n))
    C[0, 0] = 1.0  # encoder
    C[1, z0 + delay - 1 if delay else 0] = 1.0  # delayed measurement
    G = np.zeros((n, 2 + len(osc_hz)))
    G[1, 0] = 1.0
    if nd:
        G[2 + nd - 1, 1] = 1.0
    for j, f in enumerate(osc_hz):  # d_osc(k) = o1(k): a sine of frequency f (rotation by w T), adding to the input
        io = z0 + delay + 2 * j
        c, s = math.cos(2 * math.pi * f * dt), math.sin(2 * math.pi * f * dt)
        A[io:io + 2, io:io + 2] = [[c, -s], [s, c]]
        A[0, io], A[1, io] = m.b1, m.b2
        G[io, 2 + j] = G[io + 1, 2 + j] = 1.0
    return m, A, B, C, G


def design_lqg(p: LQGParameters = LQGParameters(), n_axes: int = 2, lines: tuple = ()) -> LQGDesign:
    """Kalman gains per axis (``control.dlqe``) and the joint LQR (``control.dlqr``); ``lines``: per axis the
    frequencies of its internal sine models (the multi-line lqg-oracle), instead of ``osc_hz_*``."""
    import warnings

    import control
    import numpy as np

    p.validate()
    axes = []
    lqr_A, lqr_B = [], []
    for i, (K, tau) in enumerate(nominal_motors(p, n_axes)):
        q_dist, osc = axis_value(p, "q_dist", i), _axis_lines(p, lines, i)
        m, A, B, C, G = _axis_matrices(K, tau, p.dt, p.delay, p.dist_order, osc)
        QN = np.diag([max(p.q_omega, 1e-14), q_dist if p.dist_order else 1e-14] + [p.q_osc] * len(osc))
        RN = np.diag([p.r_enc, p.r_meas])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                _, P, E = control.dlqe(A, G, C, QN, RN)
            except UserWarning:  # SLICOT's "may be inaccurate" (some multi-line oracles): scipy's solver instead
                if not lines:
                    raise
                _, P, E = control.dlqe(A, G, C, QN, RN, method="scipy")
        M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
        axes.append(LQGAxisDesign(K=K, tau=tau, A=A.tolist(), B=B.tolist(), M=M.tolist(),
                                  poles_est=sorted(abs(E).tolist())))
        lqr_A.append(np.array([[1.0, m.a12], [0.0, m.p]]))
        lqr_B.append(np.array([m.b1, m.b2]))
    na = n_axes
    Aj = np.zeros((2 * na, 2 * na))
    Bj = np.zeros((2 * na, na))
    Q = np.zeros((2 * na, 2 * na))
    for i in range(na):
        Aj[2 * i:2 * i + 2, 2 * i:2 * i + 2] = lqr_A[i]
        Bj[2 * i:2 * i + 2, i] = lqr_B[i]
        Q[2 * i, 2 * i] = p.q_pos
        Q[2 * i + 1, 2 * i + 1] = p.q_vel
    if na == 2 and p.q_sync:
        c = np.zeros(4)
        c[0], c[2] = 1.0, -1.0
        Q += p.q_sync * np.outer(c, c)
    R = p.r_u * np.eye(na)
    Kl, _, Ecl = control.dlqr(Aj, Bj, Q, R)
    return LQGDesign(params=p, axes=tuple(axes), K_lqr=np.asarray(Kl).tolist(),
                     poles_cl=sorted(abs(np.asarray(Ecl)).tolist()), lines=tuple(tuple(x) for x in lines))


class LQGController(AxisController):
    """Run-time LQG of a :class:`LQGDesign` (plain floats)."""

    def __init__(self, design: LQGDesign, divergence_bound: float = 1e6):
        n_axes = len(design.axes)
        super().__init__(n_axes, divergence_bound)
        self.design = design
        dt = design.params.dt
        self._A = [[[float(v) for v in row] for row in ax.A] for ax in design.axes]
        self._B = [[float(v) for v in ax.B] for ax in design.axes]
        self._M = [[[float(v) for v in row] for row in ax.M] for ax in design.axes]
        self._K = [[float(v) for v in row] for row in design.K_lqr]
        self._ref = [ReferenceModel(ax.K, ax.tau, dt) for ax in design.axes]
        self._x = [[0.0] * len(ax.B) for ax in design.axes]  # x^(k|k-1)
        self._nd = design.params.dist_order
        n_osc = [len(_axis_lines(design.params, design.lines, i)) for i in range(n_axes)]
        self._osc = [range(len(ax.B) - 2 * k, len(ax.B), 2) for ax, k in zip(design.axes, n_osc)]
        self._meas = [len(ax.B) - 2 * k - 1 for ax, k in zip(design.axes, n_osc)]  # the delayed measurement's state

    def _step(self, yr, yr_next, y_meas, enc):
        n = self.n_axes
        xs, err, ffs = [], [], []
        for i in range(n):
            x = self._x[i]
            e_enc = enc[i] - x[0]
            e_m = y_meas[i] - x[self._meas[i]]
            x = [xi + mi[0] * e_enc + mi[1] * e_m for xi, mi in zip(x, self._M[i])]
            th_r, om_r, u_ff = self._ref[i].step(yr_next)
            xs.append(x)
            err += [x[0] - th_r, x[1] - om_r]
            ffs.append(u_ff)
        out = []
        for i in range(n):
            x = xs[i]
            d_hat = x[2] if self._nd else 0.0
            for o in self._osc[i]:  # lqg-oracle: plus the sines' estimates
                d_hat += x[o]
            uf = ffs[i] - sum(k * e for k, e in zip(self._K[i], err))
            u = uf - d_hat
            out.append([u, uf, d_hat, x[0], err[2 * i]])
            self._x[i] = [a + b * u for a, b in zip(matvec(self._A[i], x), self._B[i])]
        return out

    def _get_state(self):
        return {"x": [list(x) for x in self._x], **parts_state(ref=self._ref)}

    def _set_state(self, st) -> None:
        self._x = [[float(v) for v in x] for x in st["x"]]
        set_parts_state(st, ref=self._ref)


def lqg_design(p: LQGParameters = LQGParameters(), n_axes: int = 2, lines: tuple = ()) -> LQGDesign:
    """:func:`design_lqg`: the committed design for the parameters the project ships (:mod:`bilateral.designs`,
    kind ``lqg``: the Riccati solutions move with the BLAS kernel), a fresh one for any other."""
    from dataclasses import fields

    from bilateral import designs

    lines = tuple(tuple(float(f) for f in x) for x in lines)
    inputs = {"params": {f.name: getattr(p, f.name) for f in fields(p)}, "n_axes": n_axes}
    if lines:  # the multi-line oracle's (the keys of the other designs unchanged)
        inputs["lines"] = [list(x) for x in lines]

    def decode(data: dict) -> LQGDesign:
        return LQGDesign(params=p, axes=tuple(LQGAxisDesign(**a) for a in data["axes"]), K_lqr=data["K_lqr"],
                         poles_cl=data["poles_cl"], lines=lines)

    return designs.design("lqg", inputs, lambda: design_lqg(p, n_axes, lines), lqg_to_data, decode)


def lqg_to_data(d: LQGDesign) -> dict:
    """An :class:`LQGDesign` as JSON-able data, without its parameters (they are the design's inputs)."""
    from dataclasses import asdict

    return {"axes": [asdict(a) for a in d.axes], "K_lqr": d.K_lqr, "poles_cl": d.poles_cl}


def lqg_controller(params: LQGParameters = LQGParameters(), n_axes: int = 2, lines: tuple = ()) -> LQGController:
    return LQGController(lqg_design(params, n_axes, lines))


def oracle_controller(freq_s: float, freq_I: float, lines: tuple = (), **overrides) -> LQGController:
    """The lqg-oracle: the LQG told the disturbances' true frequencies (Hz; 0 = no line on that axis: that
    axis keeps the plain lqg's generic disturbance model).  ``lines``: per axis every line's frequency (the
    multi-line oracle, instead of freq_s / freq_I); its generic disturbance chain keeps the plain lqg's
    intensity, which carries a constant load (with the single-line oracle's 1e-16 the Riccati solver reports
    poor accuracy for two lines and more)."""
    kw = dict(ORACLE)
    for i, f in enumerate((freq_s, freq_I)):
        kw[axis_name("osc_hz", i)] = 0.0 if lines else f
        if lines or not f > 0.0:
            kw[axis_name("q_dist", i)] = LQG[axis_name("q_dist", i)].default
    return lqg_controller(LQGParameters(**{**kw, **overrides}), lines=lines)
