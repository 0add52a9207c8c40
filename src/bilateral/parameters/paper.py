"""The paper's compound controller (NSMP + disturbance observer, Ren & Wang 2023): gains and options.

- :data:`AXIS_GAINS`: the NSMP gains of one axis (eq. 26, 35, 37, 56), all tunable.  No
  model-wide default: the printed presets (:mod:`bilateral.control.presets`) give them per
  axis.  A new gain declared here with a neutral default becomes a field of
  :class:`bilateral.control.nsmp.AxisGains`, a tunable FMU parameter per axis and a
  checked value, with nothing else to write but its use in the law.
- :data:`OPTIONS`: the structural choices (Enumerations list their items here, the one
  place) and the preview flag.
- :data:`NOMINAL_MODEL`: the coefficients of an axis' nominal model (eq. 4).
- :data:`PRINTED_QS_NUM`, :data:`PRINTED_QS_DEN`: the traditional DOB's printed filter Q_S.
"""

from bilateral.parameters.declaration import (
    BOOLEAN, ENUMERATION, NON_NEGATIVE, POSITIVE, UNIT_INTERVAL_OPEN, Param, Parameters, Range,
)
from bilateral.parameters.sampled import SAMPLED

AXIS_GAINS = Parameters(
    Param("alpha", range=Range(0.0, 1.0, max_open=True), tunable=True, equation="eq. 26",
          description="softening factor of the reference trajectory"),
    Param("c", range=POSITIVE, tunable=True, equation="eq. 35", description="sliding-surface gain c"),
    Param("k1", range=POSITIVE, tunable=True, equation="eq. 37", description="exponential reaching gain k1"),
    Param("k2", range=NON_NEGATIVE, tunable=True, equation="eq. 37", description="power reaching gain k2"),
    Param("k3", range=NON_NEGATIVE, tunable=True, equation="eq. 37", description="double-power reaching gain k3"),
    Param("alpha1", range=UNIT_INTERVAL_OPEN, tunable=True, equation="eq. 37",
          description="power alpha1 of the k2 term, 0 < alpha1 < 1"),
    Param("alpha2", range=Range(1.0, 2.0, max_open=True), tunable=True, equation="eq. 37",
          description="power alpha2 of the k3 term, 1 <= alpha2 < 2"),
    Param("rho", range=UNIT_INTERVAL_OPEN, tunable=True, equation="eq. 56",
          description="boundary layer rho of the switching function, 0 < rho < 1"),
)

STRUCTURE = Param("structure", ENUMERATION, default="bilateral", items=("bilateral", "unilateral"), equation="eq. 33",
                  description="1 = bilateral ({eq} coupling with gain beta), 2 = unilateral (beta ignored)")
SOLVE = Param("solve", ENUMERATION, default="joint", items=("joint", "decentralised"),
              description="1 = joint 2x2 solve of both reaching laws, 2 = decentralised (partner's increment taken "
                          "as 0)")
PREDICTOR = Param("predictor", ENUMERATION, default="gpc", items=("gpc", "none"), equation="eq. 22",
                  description="1 = GPC j-step prediction over the delay (NSMP, {eq}), 2 = none (NMRL baseline, "
                              "eq. 61)")
SWITCHING = Param("switching", ENUMERATION, default="fal", items=("fal", "saturation", "sgn"), equation="eq. 56",
                  description="switching function: 1 = fal as printed ({eq}), 2 = saturation sat(s/rho), 3 = sgn")
OBSERVER = Param("observer", ENUMERATION, default="rdob", items=("rdob", "dob", "none"),
                 description="disturbance observer per axis: 1 = RDOB (H-inf), 2 = traditional DOB (printed Q_S), "
                             "3 = none")
PREVIEW = Param("preview", BOOLEAN, default=True, equation="eq. 31-32",
                description="true: w(now+1) uses yr_next; false: both samples use yr (literal {eq}); the robust "
                            "preset always uses yr_next")

OPTIONS = Parameters(STRUCTURE, SOLVE, PREDICTOR, SWITCHING, OBSERVER, PREVIEW)

CONTROLLER = Parameters(STRUCTURE, SOLVE, PREDICTOR, SWITCHING, PREVIEW) + SAMPLED
"""The fields of :class:`bilateral.control.nsmp.ControllerConfig` besides its axes (the observer is
built apart: :class:`~bilateral.control.nsmp.CompoundController` takes one per axis)."""

NOMINAL_MODEL = Parameters(*(Param(n, equation="eq. 4", description="nominal model A = 1 + a1 z^-1 + a2 z^-2, "
                                   "B = b0 + b1 z^-1") for n in ("a1", "a2", "b0", "b1")))
"""Per axis; the defaults are the printed models (:data:`bilateral.parameters.motor.PRINTED_MODELS`)."""

PRINTED_QS_NUM = (0.04207, 0.09466, 0.0631, 0.01052)
PRINTED_QS_DEN = (1.0, -0.886, -0.8494, 0.9457)
"""The traditional DOB's filter Q_S as printed (text after eq. 60), z^-1 coefficients."""
