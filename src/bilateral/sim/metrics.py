"""Metrics of a run, on the true outputs (rad), in the schema of ``bilateral evaluate --json``.

Steady state is t in [t_ss, end] (default [5, 10] s of a 10 s run).  A
diverged run reports ``diverged: true``, ``t_diverged`` and no figures
(``null``), never NaN.
"""

from __future__ import annotations

import math

import numpy as np

from bilateral.parameters.axes import METRIC_KEYS as AXIS_KEYS  # the published key letters
from bilateral.sim.closed_loop import Trajectory



def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _max(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


def closed_loop_record(traj: Trajectory, t_ss: float = 5.0) -> dict:
    """``diverged, t_diverged, track_*_rms/max, sync_rms/max/max_all, u_*_rms`` (absent axes omitted)."""
    m = traj.theta.shape[1]
    rec: dict = {"diverged": bool(traj.diverged), "t_diverged": traj.t_diverged}
    ss = traj.t >= t_ss - 1e-12
    if traj.diverged:
        for i in range(m):
            k = AXIS_KEYS[i]
            rec.update({f"track_{k}_rms": None, f"track_{k}_max": None})
        if m == 2:
            rec.update({"sync_rms": None, "sync_max": None, "sync_max_all": None})
        for i in range(m):
            rec[f"u_{AXIS_KEYS[i]}_rms"] = None
        return rec
    for i in range(m):
        e = traj.yr[ss] - traj.theta[ss, i]
        k = AXIS_KEYS[i]
        rec[f"track_{k}_rms"] = _rms(e)
        rec[f"track_{k}_max"] = _max(e)
    if m == 2:
        sync = traj.theta[:, 0] - traj.theta[:, 1]
        rec["sync_rms"] = _rms(sync[ss])
        rec["sync_max"] = _max(sync[ss])
        rec["sync_max_all"] = _max(sync)
    for i in range(m):
        rec[f"u_{AXIS_KEYS[i]}_rms"] = _rms(traj.u[ss, i])
    return rec


def observer_record(traj: Trajectory, axis: int = 0, t_ss: float = 5.0) -> dict:
    """``err_rms``, ``err_max`` of d^(k) - d(k-1) on one axis.

    The encoder y(k) reveals the input disturbance only up to d(k-1) (the
    plant has one sample of delay, eq. 4), so that is what an observer can
    estimate at best.
    """
    rec: dict = {"diverged": bool(traj.diverged), "t_diverged": traj.t_diverged}
    if traj.diverged:
        rec.update(err_rms=None, err_max=None)
        return rec
    err = traj.d_hat[1:, axis] - traj.d[:-1, axis]
    ss = traj.t[1:] >= t_ss - 1e-12
    rec["err_rms"] = _rms(err[ss])
    rec["err_max"] = _max(err[ss])
    return rec
