"""Generalized sliding-mode predictive control (NSMP) with the bilateral structure, eq. (26)-(39).

Per axis i (scan mirror s, imaging detector I), at "now" = k, with the
newest position measurement d samples old (see :mod:`bilateral.control.gpc`):

Softened reference, eq. (26)-(28).  Eq. (26) prints ``alpha^j y(k) + (1 -
alpha^j) y(k)``; its second y is the input reference yr (as eq. 27 shows):

    w(now)   = alpha^d     y_m + (1 - alpha^d)     yr(now)
    w(now+1) = alpha^(d+1) y_m + (1 - alpha^(d+1)) yr(now+1)

``yr(now+1)`` is a one-sample preview of the reference.  With
``preview=False`` both use yr(now), the literal reading of eq. (31)-(32);
the difference is that a step in yr is then seen one sample later and a
sine is tracked with one sample of phase lag in the surface.

Predicted error with the bilateral coupling, eq. (31), (33).  Eq. (33)
prints ``+ y_s - y_I`` for *both* axes; for the scan mirror that is
positive feedback on its own position.  Each axis uses partner-minus-self
(exactly as printed for the detector) with a coupling gain beta:

    E_i = w_i - y^_i + beta (y^_p - y^_i),      s_i = c_i E_i      (eq. 35)

Reaching law (eq. 37, see :mod:`bilateral.control.reaching`):
s_i(now+1) = s_i - decrement(s_i).  With y^_i(now+1) = f_i + g0_i du_i the
two axes' laws are linear in (du_s, du_I) and coupled through beta:

    (1+beta) g0_i du_i - beta g0_p du_p = w_i(now+1) - (1+beta) f_i + beta f_p - s_i(now+1)/c_i

solved **jointly** (a 2x2 system, determinant g0_s g0_I (1 + 2 beta)) --
eq. (39) solves each axis alone with the partner's du taken as zero, which
``solve="decentralised"`` reproduces.  Eq. (39) also applies the
reaching-law terms with (c g0)^-1 inside a bracket that is already
multiplied by g0^-1; the scaling by c^-1 and g0^-1 is applied once here,
which is what eq. (41) assumes.  Eq. (39)'s first bracket is read as
(alpha^(j+1) - alpha^j)(y - yr), i.e. w(now+1) - w(now).  Unilateral
structure = beta 0.

The increment is of the nominal control u_f; the plant receives the
compound input u = u_f - d^ (Fig. 1), and the predictor is fed u_f, the
input of the nominal plant that the disturbance observer restores.

Baseline without prediction (NMRL, eq. 61; garbled as printed, rebuilt from
the one-step model): the delayed measurement is treated as the current
output (:class:`bilateral.control.gpc.OneStepModel`), and the softened
reference is eq. (26) with j = 1 at both samples:

    w(now)   = alpha y_m(now-1) + (1 - alpha) yr(now)     (set one sample earlier)
    w(now+1) = alpha y_m(now)   + (1 - alpha) yr(now+1)

(Taking w(now) = yr(now) instead makes the law unstable for alpha > 0: holding
s(now+1) = s(now) against a reference that moved towards y pushes y away,
by a factor 1 + alpha per sample.)  The same reference is used by the GPC
predictor at delay 0, where eq. (26) with j = 0 would make w(now) the
measurement itself and the surface identically zero.

Co-simulation: a master may put samples of delay on the encoder path
(``encoder_delay``, e.g. 1 under Jacobi coupling); the observers then compare
the encoder with their input history delayed by as much (see
:class:`bilateral.control.observers.InputDelayed`).  The measurement path's
total delay is ``delay``.

Divergence: as every controller of :mod:`bilateral.control.interface` (the
latch, the status ``DIVERGED``); simulators turn it into a ``diverged``
result with the time.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Sequence

from bilateral.control.gpc import DelayPredictor, OneStepModel
from bilateral.control.interface import AxisController
from bilateral.control.observers import InputDelayed, NoObserver
from bilateral.control.plant import DiscreteModel
from bilateral.control.reaching import ReachingLaw
from bilateral.parameters import declared_dataclass
from bilateral.parameters.paper import AXIS_GAINS, CONTROLLER
from bilateral.plants import fpmath


def _validate_gains(self, name: str = "") -> None:
    """ValueError naming the parameter when a gain is outside its declared range."""
    AXIS_GAINS.check(self, {g: f"{name}.{g}" for g in AXIS_GAINS.names} if name else None)


AxisGains = declared_dataclass(
    "AxisGains", AXIS_GAINS, __name__,
    "Per-axis NSMP parameters, one field per :data:`bilateral.parameters.paper.AXIS_GAINS`: softening alpha "
    "(eq. 26), surface gain c (eq. 35), reaching-law gains k1, k2, k3, powers alpha1, alpha2 (eq. 37), boundary "
    "layer rho (eq. 56).", validate=_validate_gains)


@dataclass(frozen=True)
class AxisConfig:
    """One axis: its name, nominal discrete model (eq. 4) and NSMP gains."""

    name: str
    model: DiscreteModel
    gains: AxisGains


def _coupling(self) -> float:
    """The effective beta: 0 for the unilateral structure or a single axis."""
    return self.beta if self.structure == "bilateral" and len(self.axes) == 2 else 0.0


def _validate_config(self) -> None:
    if len(self.axes) not in (1, 2):
        raise ValueError("the controller has one or two axes")
    CONTROLLER.check(self)
    for ax in self.axes:
        ax.gains.validate(ax.name)
        if ax.model.b[0] == 0.0:
            raise ValueError(f"{ax.name}: b0 must be non-zero")


def _with_gains(self, index: int, **changes) -> "ControllerConfig":
    axes = list(self.axes)
    axes[index] = replace(axes[index], gains=replace(axes[index].gains, **changes))
    return replace(self, axes=tuple(axes))


ControllerConfig = declared_dataclass(
    "ControllerConfig", CONTROLLER, __name__,
    "Everything that defines the NSMP part of the compound controller: its axes (:class:`AxisConfig`) and one "
    "field per :data:`bilateral.parameters.paper.CONTROLLER` (ranges, defaults, items, descriptions there).",
    fields=[("axes", tuple[AxisConfig, ...])], coupling=property(_coupling), validate=_validate_config,
    with_gains=_with_gains)


class _Axis:
    """Run-time state of one axis (plain floats)."""

    __slots__ = ("cfg", "law", "predictor", "observer", "w_now_pow", "w_next_pow", "ym_prev", "uf", "c", "inv_c")

    def __init__(self, cfg: AxisConfig, config: ControllerConfig, observer):
        self.cfg = cfg
        if config.predictor == "gpc":
            self.predictor = DelayPredictor(cfg.model.a, cfg.model.b, config.delay)
        else:
            self.predictor = OneStepModel(cfg.model.a, cfg.model.b)
        self.observer = observer
        self.uf = self.ym_prev = 0.0
        self.set_gains(cfg.gains, config)

    def set_gains(self, g: AxisGains, config: ControllerConfig) -> None:
        self.cfg = replace(self.cfg, gains=g)
        self.c = g.c
        self.inv_c = 1.0 / g.c
        self.law = ReachingLaw(k1=g.k1, k2=g.k2, k3=g.k3, alpha1=g.alpha1, alpha2=g.alpha2, rho=g.rho,
                               dt=config.dt, switching=config.switching)
        if config.predictor == "gpc" and config.delay > 0:
            self.w_now_pow = fpmath.pow(g.alpha, float(config.delay))
            self.w_next_pow = fpmath.pow(g.alpha, float(config.delay + 1))
        else:  # no prediction, or nothing to predict: eq. (26) at j = 0 would give w(now) = y_m
            self.w_now_pow = None  # w(now) = alpha y_m(now-1) + (1 - alpha) yr(now)
            self.w_next_pow = g.alpha


class CompoundController(AxisController):
    """NSMP (or the NMRL baseline) plus a disturbance observer per axis, bilateral coupling.

    The interface of :class:`bilateral.control.interface.AxisController`:
    ``step(yr, yr_next, y_meas, enc)`` with ``y_meas``/``enc`` one value per
    axis (the delayed position measurement and the undelayed encoder) returns
    the status (``OK`` or ``DIVERGED`` of :mod:`bilateral.control.interface`); the outputs are in
    :attr:`u`, :attr:`uf`, :attr:`d_hat`, :attr:`y_hat`, :attr:`s`.
    ``observers``: one per axis with the protocol of
    :class:`bilateral.control.observers.Observer` (default: none).
    """

    def __init__(self, config: ControllerConfig, observers: Sequence | None = None):
        config.validate()
        super().__init__(len(config.axes), config.divergence_bound)
        self.config = config
        if observers is None:
            observers = [NoObserver() for _ in config.axes]
        if len(observers) != len(config.axes):
            raise ValueError("one observer per axis")
        if config.encoder_delay:
            observers = [InputDelayed(ob, config.encoder_delay) for ob in observers]
        self._axes = [_Axis(ax, config, ob) for ax, ob in zip(config.axes, observers)]
        self._two = self.n_axes == 2
        self._beta = config.coupling
        self._joint = config.solve == "joint"
        self._preview = config.preview

    # -- tunable gains -------------------------------------------------
    def set_gains(self, axis: int | None = None, names: dict | None = None, **changes) -> None:
        """Change the gains of axis ``axis`` (each axis has its own); they take effect at the next step.
        ``names`` maps a gain to the name an error uses (default ``<axis name>.<gain>``)."""
        if axis is None:
            raise ValueError("the paper controller's gains are per axis: give the axis")
        ax = self._axes[axis]
        g = replace(ax.cfg.gains, **changes)
        if names:
            AXIS_GAINS.check(g, names)
        g.validate(ax.cfg.name)
        ax.set_gains(g, self.config)
        self.config = self.config.with_gains(axis, **changes)

    def set_beta(self, beta: float, names: dict | None = None) -> None:
        CONTROLLER["beta"].check(beta, (names or {}).get("beta"))
        self.config = replace(self.config, beta=beta)
        self._beta = self.config.coupling

    # -- the control law ---------------------------------------------------
    def _step(self, yr: float, yr_next: float, y_meas: list[float], enc: list[float]) -> list[list[float]]:
        if not self._preview:
            yr_next = yr
        beta = self._beta
        bp1 = 1.0 + beta
        axes = self._axes
        two = self._two
        # predictions and softened references (eq. 22, 26)
        y_now, free, w_now, w_next = [], [], [], []
        for ax, ym in zip(axes, y_meas):
            pred = ax.predictor
            pred.push_measurement(ym)
            yn, fr = pred.predict()
            y_now.append(yn)
            free.append(fr)
            wp = ax.w_next_pow
            if ax.w_now_pow is None:
                w_now.append(wp * ax.ym_prev + (1.0 - wp) * yr)
            else:
                w_now.append(ax.w_now_pow * ym + (1.0 - ax.w_now_pow) * yr)
            w_next.append(wp * ym + (1.0 - wp) * yr_next)
            ax.ym_prev = ym
        # sliding variables and the reaching laws' right-hand sides (eq. 33, 35, 37)
        s, rhs = [], []
        for i, ax in enumerate(axes):
            p = 1 - i if two else i
            si = ax.c * (w_now[i] - y_now[i] + beta * (y_now[p] - y_now[i]))
            s.append(si)
            target = si - ax.law.decrement(si)
            rhs.append(w_next[i] - bp1 * free[i] + beta * free[p] - target * ax.inv_c)
        # the increments: joint 2x2 solve, or per axis
        if two and beta != 0.0 and self._joint:
            g_s, g_i = axes[0].predictor.g0, axes[1].predictor.g0
            det = g_s * g_i * (bp1 * bp1 - beta * beta)
            du = [(rhs[0] * bp1 * g_i + beta * g_i * rhs[1]) / det,
                  (bp1 * g_s * rhs[1] + beta * g_s * rhs[0]) / det]
        else:
            du = [r / (bp1 * ax.predictor.g0) for r, ax in zip(rhs, axes)]
        # compound input u = u_f - d_hat (Fig. 1)
        out = []
        for i, ax in enumerate(axes):
            ufi = ax.uf + du[i]
            di = ax.observer.update(enc[i])
            ui = ufi - di
            out.append([ui, ufi, di, y_now[i], s[i]])
            ax.predictor.push_increment(du[i])
            ax.observer.apply(ui)
            ax.uf = ufi
        return out

    # -- state save / restore (FMI get/setFMUstate) --------------------------
    def _get_state(self) -> dict:
        return {
            "beta": self.config.beta,
            "gains": [asdict(a.cfg.gains) for a in self._axes],
            "axes": [
                {
                    "predictor": a.predictor.get_state(),
                    "observer": a.observer.get_state(),
                    "mem": [a.uf, a.ym_prev],
                }
                for a in self._axes
            ],
        }

    def _set_state(self, state: dict) -> None:
        self.set_beta(state["beta"])
        for i, (a, st) in enumerate(zip(self._axes, state["axes"])):
            a.set_gains(AxisGains(**state["gains"][i]), self.config)
            a.predictor.set_state(st["predictor"])
            a.observer.set_state(st["observer"])
            a.uf, a.ym_prev = st["mem"]
        self.config = replace(self.config, axes=tuple(a.cfg for a in self._axes))
