"""The benchmark's baselines: the PID + Smith predictor and the LQG reference (docs/robust-mode.md).

Both are built on the blocks the robust mode declares (:mod:`bilateral.parameters.robust`): the
nominal motors :data:`~bilateral.parameters.robust.NOMINAL_MOTORS` and the shared
:data:`~bilateral.parameters.sampled.SAMPLED` ``dt`` and ``delay``; the PID + Smith baseline also
carries the robust mode's RDOB weights :data:`~bilateral.parameters.robust.RDOB_WEIGHTS`.  The
defaults are the benchmark's ``pid-smith`` and ``lqg`` variants.
"""

from bilateral.parameters.axes import AXES, axis_name
from bilateral.parameters.declaration import INTEGER, NON_NEGATIVE, POSITIVE, Param, Parameters, Range
from bilateral.parameters.robust import NOMINAL_MOTORS, RDOB_WEIGHTS
from bilateral.parameters.sampled import SAMPLED

_LOOP = NOMINAL_MOTORS + Parameters(SAMPLED["dt"], SAMPLED["delay"])

PID_SMITH = _LOOP + Parameters(
    Param("kp", default=0.01, range=NON_NEGATIVE, description="proportional gain on the predicted error"),
    Param("ki", default=0.0, range=NON_NEGATIVE, description="integral gain"),
    Param("kd", default=2e-4, range=NON_NEGATIVE, description="derivative gain"),
    Param("d_filter_hz", default=20.0, range=NON_NEGATIVE, unit="Hz",
          description="corner of the derivative's first-order filter (0 = unfiltered difference)"),
    Param("kc", default=1.0, range=NON_NEGATIVE, equation="eq. 33",
          description="cross-coupling gain on y^_p - y^_i (the robust mode's beta)"),
) + RDOB_WEIGHTS + Parameters(SAMPLED["divergence_bound"])
"""The fields of :class:`bilateral.control.pid_smith.PIDSmithParameters`, in their order."""


def _per_axis(name: str, defaults: tuple, description: str, **kw) -> tuple:
    return tuple(Param(axis_name(name, ax.index), default=d, description=f"{ax.label}: {description}", **kw)
                 for ax, d in zip(AXES, defaults))


LQG = _LOOP + Parameters(
    Param("dist_order", INTEGER, default=4, range=Range(0),
          description="integrators in the generic input-disturbance model (0 = none)"),
    *_per_axis("q_dist", (1e-13, 3e-10), "white-noise intensity driving the disturbance model", range=NON_NEGATIVE),
    Param("q_omega", default=0.0, range=NON_NEGATIVE, description="process noise on the velocity (model error)"),
    Param("r_meas", default=1e-4, range=POSITIVE, description="variance of the delayed position measurement"),
    Param("r_enc", default=1e-4, range=POSITIVE, description="variance of the encoder"),
    Param("q_pos", default=1.0, range=NON_NEGATIVE, description="LQR weight of the position error"),
    Param("q_vel", default=0.0, range=NON_NEGATIVE, description="LQR weight of the velocity error"),
    Param("r_u", default=1e-2, range=POSITIVE, description="LQR weight of the input"),
    Param("q_sync", default=0.0, range=NON_NEGATIVE, description="LQR weight of the synchronisation error e_s - e_I"),
    *_per_axis("osc_hz", (0.0, 0.0), "frequency of the lqg-oracle's internal sine model (0 = none: the plain lqg)",
               range=NON_NEGATIVE, unit="Hz"),
    Param("q_osc", default=1e-9, range=NON_NEGATIVE, description="intensity driving the internal sine model"),
)
"""The fields of :class:`bilateral.control.lqg.LQGParameters`, in their order."""
