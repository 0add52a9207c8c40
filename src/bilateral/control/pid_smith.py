"""The industry baseline: PID + Smith predictor per axis, cross-coupling for synchronisation.

What a servo engineer would build instead of the paper's NSMP, given the same
sensors and the same disturbance observer:

- the same Smith predictor on the integrator-exact nominal model as the
  robust mode (:class:`bilateral.control.smith.SmithPredictor`),
- the same model-inverse reference feed-forward with the one-sample preview
  (:class:`bilateral.control.smith.ReferenceModel`),
- the same band-designed H-infinity RDOB as the robust mode (identical weight
  parameters, :func:`bilateral.control.robust.design_rdob_axis`), so the
  comparison isolates the feedback law,
- a discrete PID on the predicted error ``e_i = theta_r - y^_i`` plus a
  cross-coupling term ``kc (y^_p - y^_i)`` (the classical cross-coupled
  synchronisation controller)::

      u_c,i(k) = kp e~_i + ki T sum(e~_i) + kd D_i,     e~_i = e_i + kc (y^_p - y^_i)
      D_i      = filtered difference of e~_i: (1 - a) (e~(k) - e~(k-1))/T + a D_i(k-1),
                 a = exp(-2 pi d_filter_hz T)

Gains (defaults kp = 0.01, ki = 0, kd = 2e-4, 20 Hz derivative filter,
kc = 1) were tuned by the procedure in docs/robust-mode.md: a grid search on
bench-B with noise seeds 1 and 2 (not the benchmark's seed 0) minimising the
sync rms, with the robust mode's bandwidth floor (kp K >= 5 rad/s) and kc = 1
to match its beta = 1, then checked for stability over +-20 % K and tau.

DESIGN TIME (the RDOB synthesis) needs python-control + slycot; the run
time (:class:`PIDSmithController`) is plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bilateral.control.interface import AxisController, parts_state, set_parts_state
from bilateral.control.smith import ReferenceModel, SmithPredictor
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import nominal_motors
from bilateral.parameters.baselines import PID_SMITH
from bilateral.plants import fpmath


PIDSmithParameters = declared_dataclass(
    "PIDSmithParameters", PID_SMITH, __name__,
    "Flat parameter list of the PID + Smith baseline, one field per :data:`bilateral.parameters.baselines.PID_SMITH` "
    "(defaults = the benchmark's ``pid-smith``); the observer's weights are the robust mode's.")


@dataclass(frozen=True)
class PIDSmithDesign:
    params: PIDSmithParameters
    q_num: tuple
    q_den: tuple
    ks_num: tuple
    ks_den: tuple


def design_pid_smith(p: PIDSmithParameters = PIDSmithParameters(), n_axes: int = 2) -> PIDSmithDesign:
    from bilateral.control.robust import axis_rdob

    p.validate()
    ds = [axis_rdob(p, axis) for axis in range(n_axes)]
    return PIDSmithDesign(params=p, q_num=tuple(d.q_num for d in ds), q_den=tuple(d.q_den for d in ds),
                          ks_num=tuple(d.ks_num for d in ds), ks_den=tuple(d.ks_den for d in ds))


class PIDSmithController(AxisController):
    """Run time of the PID + Smith baseline (plain floats)."""

    def __init__(self, design: PIDSmithDesign):
        from bilateral.control.observers import RDOB

        p = design.params
        n = len(design.q_num)
        super().__init__(n, p.divergence_bound)
        self.p = p
        models = nominal_motors(p, n)
        self._smith = [SmithPredictor(K, tau, p.delay, p.dt) for K, tau in models]
        self._ref = [ReferenceModel(K, tau, p.dt) for K, tau in models]
        self._obs = [RDOB(design.ks_num[i], design.ks_den[i], design.q_num[i], design.q_den[i]) for i in range(n)]
        self._a = fpmath.exp(-2.0 * math.pi * p.d_filter_hz * p.dt) if p.d_filter_hz > 0 else 0.0
        self.kc = float(p.kc) if n == 2 else 0.0
        self._int = [0.0] * n
        self._e_prev = [0.0] * n
        self._D = [0.0] * n

    def _step(self, yr, yr_next, y_meas, enc):
        p = self.p
        n = self.n_axes
        T = p.dt
        y_hat, th_r, u_ff = [], [], []
        for i in range(n):
            y_hat.append(self._smith[i].predict(y_meas[i]))
            tr, _, uff = self._ref[i].step(yr_next)
            th_r.append(tr)
            u_ff.append(uff)
        out = []
        for i in range(n):
            pi = 1 - i if n == 2 else i
            e = (th_r[i] - y_hat[i]) + self.kc * (y_hat[pi] - y_hat[i])
            self._int[i] += T * e
            self._D[i] = (1.0 - self._a) * (e - self._e_prev[i]) / T + self._a * self._D[i]
            self._e_prev[i] = e
            uc = p.kp * e + p.ki * self._int[i] + p.kd * self._D[i]
            uf = u_ff[i] + uc
            d_hat = self._obs[i].update(enc[i])
            u = uf - d_hat
            self._obs[i].apply(u)
            self._smith[i].advance(uf)
            out.append([u, uf, d_hat, y_hat[i], e])
        return out

    def _get_state(self):
        return {**parts_state(smith=self._smith, ref=self._ref, obs=self._obs),
                "pid": [list(self._int), list(self._e_prev), list(self._D)], "kc": self.kc}

    def _set_state(self, st) -> None:
        set_parts_state(st, smith=self._smith, ref=self._ref, obs=self._obs)
        self._int, self._e_prev, self._D = ([float(x) for x in v] for v in st["pid"])
        self.kc = float(st["kc"])


def pid_smith_controller(params: PIDSmithParameters = PIDSmithParameters(), n_axes: int = 2) -> PIDSmithController:
    return PIDSmithController(design_pid_smith(params, n_axes))
