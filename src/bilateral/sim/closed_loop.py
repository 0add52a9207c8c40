"""Pure-Python closed-loop simulator of Fig. 1 (no FMI).

One sample k (t = k T) runs in this order -- the same order the SSP master
uses in its Gauss-Seidel scheme, so the two can be compared number for
number:

1. each plant's true angle theta(k) is measured twice: the position
   measurement theta + n_meas goes into the transport delay (d samples), the
   encoder theta + n_enc goes straight to the axis' disturbance observer;
2. the controller gets yr(k), yr(k+1), the delayed measurements and the
   encoders, and returns u(k) (compound: u_f - d^);
3. each plant advances over [kT, (k+1)T] with u(k) and its input
   disturbance d(k) held.

The controller is any :class:`bilateral.control.interface.AxisController`
(the paper's :class:`bilateral.control.nsmp.CompoundController`, the robust
mode, the baselines), the
plants :class:`bilateral.plants.motor.MotorPlant`, the delay
:class:`bilateral.plants.delay.TransportDelay` -- the same classes the FMUs
wrap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bilateral.control.interface import DIVERGED, AxisController
from bilateral.plants.delay import TransportDelay
from bilateral.plants.motor import MotorPlant
from bilateral.plants.noise import GaussianNoise
from bilateral.plants.signals import Signal


@dataclass
class AxisSetup:
    """The plant side of one axis."""

    plant: MotorPlant
    disturbance: Signal = field(default_factory=Signal)
    meas_noise: GaussianNoise = field(default_factory=GaussianNoise)
    enc_noise: GaussianNoise = field(default_factory=GaussianNoise)


@dataclass
class Trajectory:
    """Sampled signals of one run; arrays have one row per sample, one column per axis."""

    t: np.ndarray
    yr: np.ndarray
    theta: np.ndarray
    y_meas: np.ndarray
    enc: np.ndarray
    u: np.ndarray
    uf: np.ndarray
    d: np.ndarray
    d_hat: np.ndarray
    y_hat: np.ndarray
    s: np.ndarray
    diverged: bool = False
    t_diverged: float | None = None
    n: int = 0  # samples actually simulated

    def truncated(self) -> "Trajectory":
        n = self.n
        return Trajectory(
            *(getattr(self, f)[:n] for f in ("t", "yr", "theta", "y_meas", "enc", "u", "uf", "d", "d_hat", "y_hat", "s")),
            diverged=self.diverged,
            t_diverged=self.t_diverged,
            n=n,
        )


def simulate(
    controller: AxisController,
    axes: list[AxisSetup],
    reference: Signal,
    duration: float = 10.0,
    dt: float = 0.002,
    delay_samples: int = 10,
) -> Trajectory:
    """Run the closed loop for ``duration`` seconds at period ``dt``.

    Stops at the first sample where the controller reports divergence (or a
    plant state becomes non-finite) and returns the samples up to there, with
    ``diverged`` and ``t_diverged`` set.
    """
    n_steps = int(round(duration / dt))
    m = len(axes)
    delays = [TransportDelay(delay_samples * dt, dt) for _ in axes]
    shape = (n_steps, m)
    out = {k: np.full(shape, np.nan) for k in ("theta", "y_meas", "enc", "u", "uf", "d", "d_hat", "y_hat", "s")}
    t_arr = np.arange(n_steps) * dt
    yr_arr = np.empty(n_steps)
    diverged, t_div, n_done = False, None, n_steps
    y_meas = [0.0] * m
    enc = [0.0] * m
    dist = [0.0] * m
    for k in range(n_steps):
        t = k * dt
        yr = reference.value(t)
        yr_next = reference.value((k + 1) * dt)
        for i, ax in enumerate(axes):
            th = ax.plant.theta
            y_meas[i] = delays[i].step(th + ax.meas_noise.sample())
            enc[i] = th + ax.enc_noise.sample()
            dist[i] = ax.disturbance.value(t)
        status = controller.step(yr, yr_next, y_meas, enc)
        u = controller.u
        yr_arr[k] = yr
        for i, ax in enumerate(axes):
            out["theta"][k, i] = ax.plant.theta
            out["y_meas"][k, i] = y_meas[i]
            out["enc"][k, i] = enc[i]
            out["d"][k, i] = dist[i]
        for key, vals in (("u", u), ("uf", controller.uf), ("d_hat", controller.d_hat),
                          ("y_hat", controller.y_hat), ("s", controller.s)):
            out[key][k] = vals
        if status == DIVERGED:
            diverged, t_div, n_done = True, t, k + 1
            break
        for i, ax in enumerate(axes):
            ax.plant.step(u[i], dist[i], dt)
            if not np.isfinite(ax.plant.theta):
                diverged, t_div, n_done = True, t + dt, k + 1
                break
        if diverged:
            break
    traj = Trajectory(t_arr, yr_arr, diverged=diverged, t_diverged=t_div, n=n_done, **out)
    return traj.truncated() if diverged else traj
