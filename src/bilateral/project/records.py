"""Co-simulation results of the project's SSP as :class:`bilateral.sim.closed_loop.Trajectory`.

So that ``bilateral evaluate``'s metrics (:mod:`bilateral.sim.metrics`) apply
to a co-simulation unchanged.  With the SSD's Gauss-Seidel order, row j of a
result holds the loop's sample j: plant angles at t_j, the controller's
sample j (its u for [t_j, t_j+1]), the reference and the disturbances at t_j.
"""

from __future__ import annotations

import numpy as np

from bilateral.sim.closed_loop import Trajectory

from .parameter_sets import DELAY, DISTURBANCE, SUFFIX

AXES = tuple((name, SUFFIX[name], DISTURBANCE[name], DELAY[name]) for name in SUFFIX)  # (motor, suffix, ...)


def trajectory(result: np.ndarray, n_axes: int = 2, samples: int | None = None,
               diverged_at: float | None = None) -> Trajectory:
    """A Trajectory of the first ``samples`` rows (default all) for the first ``n_axes`` axes.

    ``diverged_at``: the time of the sample at which the run diverged (``None``: it did not).
    """
    n = len(result) if samples is None else min(samples, len(result))
    r = result[:n]
    axes = AXES[:n_axes]

    def cols(fmt):
        return np.column_stack([r[fmt(*a)] for a in axes]).astype(float)

    traj = Trajectory(
        t=np.asarray(r["time"], float),
        yr=np.asarray(r["reference.y"], float),
        theta=cols(lambda m, s, d, dl: f"{m}.theta"),
        y_meas=cols(lambda m, s, d, dl: f"{dl}.y"),
        enc=cols(lambda m, s, d, dl: f"{m}.theta_enc"),
        u=cols(lambda m, s, d, dl: f"controller.u_{s}"),
        uf=cols(lambda m, s, d, dl: f"controller.uf_{s}"),
        d=cols(lambda m, s, d, dl: f"{d}.y"),
        d_hat=cols(lambda m, s, d, dl: f"controller.d_hat_{s}"),
        y_hat=cols(lambda m, s, d, dl: f"controller.y_hat_{s}"),
        s=cols(lambda m, s, d, dl: f"controller.s_{s}"),
        diverged=diverged_at is not None,
        t_diverged=diverged_at,
        n=n,
    )
    return traj


def divergence_time(result: np.ndarray, dt: float) -> float:
    """The time of the controller sample that diverged, from the rows a stopped run kept.

    A divergence stops the run in the step whose sample (at its end, t_j + h: the row that
    was not written) diverged -- unless ``status`` is already 1 in the last row kept, which
    is the sample taken at the end of initialization (t0).
    """
    return float(result["time"][-1]) + (0.0 if result["controller.status"][-1] else dt)


def run_spec(ssp, spec, coupling: str = "gauss-seidel"):
    """Co-simulate a :class:`~bilateral.sim.scenarios.RunSpec` on the project's SSP; return a Trajectory.

    A run that the controller reports as diverged (``status`` = 1, the step
    refused) comes back truncated with ``diverged`` set and the time of the
    sample that diverged -- the time ``bilateral evaluate`` reports.
    """
    from bilateral.cosim import Diverged, load_system, simulate_system

    from .parameter_sets import parameters_for

    samples = int(round(spec.duration / spec.dt))
    with load_system(ssp, overrides=parameters_for(spec)) as system:
        try:
            result = simulate_system(system, start=0.0, stop=spec.duration, step=spec.dt, coupling=coupling)
            at = None
        except Diverged as exc:
            result, at = exc.result, divergence_time(exc.result, spec.dt)
    return trajectory(result, len(spec.axes), samples, at)
