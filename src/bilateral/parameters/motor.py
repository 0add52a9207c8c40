"""The servo motor K/(s (tau s + 1)) of eq. (1)-(4): its parameters, its printed models, its sensor noise."""

from bilateral.parameters.declaration import ENUMERATION, INTEGER, NON_NEGATIVE, POSITIVE, Param, Parameters, Range

PRINTED_MODELS = {
    "scan_mirror": ((1.0, -1.607, 0.6065), (0.2983, 0.2526)),
    "detector": ((1.0, -1.558, 0.558), (0.2908, 0.2395)),
}
"""The printed discrete models ``(a, b)`` (z^-1 coefficients of eq. 4): scan mirror eq. (57), imaging
detector eq. (62).  The one place they are written; :data:`bilateral.control.plant.SCAN_MIRROR` and
:data:`~bilateral.control.plant.DETECTOR` carry them."""

_A, _B = PRINTED_MODELS["scan_mirror"]

MOTOR = Parameters(
    Param("K", default=700.0, range=POSITIVE, description="gain of K/(s(tau s+1)) (rad/s per unit torque)"),
    Param("tau", default=0.004, range=POSITIVE, unit="s", description="mechanical time constant"),
    Param("model", ENUMERATION, default="continuous", items=("continuous", "printed-discrete"),
          description="1 = continuous (exact ZOH / ETD-RK2 with nonlinear torques), 2 = printed-discrete (the "
                      "paper's difference equation, step must equal dt)"),
    Param("a1", default=_A[1], description="printed model: a1 of 1 + a1 z^-1 + a2 z^-2"),
    Param("a2", default=_A[2], description="printed model: a2"),
    Param("b0", default=_B[0], description="printed model: b0 of b0 + b1 z^-1 (times z^-1)"),
    Param("b1", default=_B[1], description="printed model: b1"),
    Param("dt", default=0.002, range=POSITIVE, unit="s",
          description="sample period of the printed model (the required step in printed-discrete mode)"),
    Param("coulomb", default=0.0, range=NON_NEGATIVE, unit="1",
          description="Coulomb friction torque"),
    Param("imbalance", default=0.0, range=NON_NEGATIVE, unit="1",
          description="mass-imbalance torque amplitude (times sin theta)"),
    Param("max_substep", default=2.5e-4, range=POSITIVE, unit="s",
          description="largest internal sub-step of the nonlinear (ETD-RK2) integration"),
    Param("theta0", default=0.0, unit="rad", description="initial angle"),
    Param("omega0", default=0.0, unit="rad/s", description="initial speed"),
)
"""The motor model (:class:`bilateral.plants.motor.MotorPlant`); defaults: the scan mirror (eq. 57)."""

TORQUES = ("coulomb", "imbalance")
"""The parameters that are torques, in the normalised units of the input u (K is in rad/s per unit torque)."""

NOISE = Parameters(
    Param("enc_noise_std", default=0.0, range=NON_NEGATIVE, unit="rad",
          description="standard deviation of the encoder noise"),
    Param("enc_noise_seed", INTEGER, default=1, range=Range(0),
          description="seed of the encoder noise"),
    Param("meas_noise_std", default=0.01, range=NON_NEGATIVE, unit="rad",
          description="standard deviation of the position-measurement noise (paper: 0.01)"),
    Param("meas_noise_seed", INTEGER, default=2, range=Range(0),
          description="seed of the position-measurement noise"),
)
"""The motor's two sensors (:class:`bilateral.plants.noise.GaussianNoise`)."""


def noise_seeds(seed: int, axis: int) -> tuple[int, int]:
    """``(measurement seed, encoder seed)`` of axis ``axis`` (0, 1, ...) in a run seeded ``seed``: the one rule
    ``1000 seed + 10 axis + 1`` / ``+ 2`` that the scenarios, the benchmarks and the SSP parameter sets share."""
    base = 1000 * seed + 10 * axis
    return base + 1, base + 2
