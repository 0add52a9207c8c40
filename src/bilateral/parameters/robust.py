"""The robust mode (:mod:`bilateral.control.robust`, docs/robust-mode.md): every parameter.

:data:`ROBUST` in the order of :class:`bilateral.control.robust.RobustParameters` (its
defaults are the benchmark's ``robust`` variant); :data:`RDOB_WEIGHTS` are those that only
shape the RDOB synthesis at design time (an FMU carries its result, the filter
coefficients); the others are read at run time.  ``dt``, ``delay``, ``encoder_delay``,
``beta`` and ``divergence_bound`` are the shared :data:`bilateral.parameters.sampled.SAMPLED`;
:data:`NOMINAL_MOTORS` and :data:`RDOB_WEIGHTS` are shared with the baselines
(:mod:`bilateral.parameters.baselines`).
"""

from bilateral.parameters.axes import AXES
from bilateral.parameters.declaration import (
    BOOLEAN, INTEGER, NON_NEGATIVE, POSITIVE, Param, Parameters, Range,
)
from bilateral.parameters.sampled import SAMPLED


def _weights(sfx: str, label: str, order: int, band_hz: float, hf: float) -> tuple:
    return (
        Param(f"ws_order_{sfx}", INTEGER, default=order, range=Range(1),
              description=f"{label} RDOB: order n of W_S = ((s/hf^(1/n) + wb)/(s + wb lf^(1/n)))^n"),
        Param(f"ws_band_hz_{sfx}", default=band_hz, range=POSITIVE, unit="Hz",
              description=f"{label} RDOB: W_S corner wb / (2 pi)"),
        Param(f"ws_lf_{sfx}", default=1e-5, range=POSITIVE, description=f"{label} RDOB: W_S = 1/lf at low frequency"),
        Param(f"ws_hf_{sfx}", default=hf, range=POSITIVE, description=f"{label} RDOB: W_S = 1/hf at high frequency"),
        Param(f"wks_{sfx}", default=0.3, range=POSITIVE, description=f"{label} RDOB: the constant weight W_KS"),
    )


NOMINAL_MOTORS = Parameters(
    Param("K_s", default=700.0, range=POSITIVE, equation="eq. 57",
          description="scan mirror nominal motor gain K of K/(s (tau s + 1)) (identify({eq})); the Smith "
                      "predictor's and reference model's integrator-exact model"),
    Param("tau_s", default=0.0039996, range=POSITIVE, unit="s", equation="eq. 57",
          description="scan mirror nominal motor time constant tau (identify({eq}))"),
    Param("K_I", default=599.887, range=POSITIVE, equation="eq. 62",
          description="imaging detector nominal motor gain K (identify({eq}))"),
    Param("tau_I", default=0.0034282, range=POSITIVE, unit="s", equation="eq. 62",
          description="imaging detector nominal motor time constant tau (identify({eq}))"),
)
"""The nominal motors K/(s (tau s + 1)) per axis (:func:`bilateral.parameters.axes.nominal_motors`), the
integrator-exact model (:mod:`bilateral.control.smith`) that the robust mode, the adaptive mode and the
baselines (:mod:`bilateral.parameters.baselines`) all share."""

RDOB_WEIGHTS = Parameters(
    *_weights(AXES[0].suffix, AXES[0].label, 6, 8.0, 4.0),
    *_weights(AXES[1].suffix, AXES[1].label, 6, 20.0, 2.0),
    Param("gamma_margin", default=1.05, range=Range(1.0),
          description="the RDOB's gamma = gamma_margin x the optimum found by bisection"),
)
"""The band-designed RDOB's synthesis weights per axis (:func:`bilateral.control.robust.axis_rdob`), shared
with the PID + Smith baseline (the same observer, so that the comparison isolates the feedback law)."""

ROBUST = Parameters(
    *NOMINAL_MOTORS,
    SAMPLED["dt"], SAMPLED["delay"], SAMPLED["encoder_delay"], SAMPLED["beta"],
    Param("c", default=1.0, range=POSITIVE, tunable=True, equation="eq. 35",
          description="sliding-surface gain, s_i = c E_i ({eq}), both axes"),
    Param("k1", default=5.0, range=NON_NEGATIVE, tunable=True,
          description="linear reaching gain k1 (1/s), both axes: the tracking mode converges at k1, the sync mode "
                      "at k1 (1 + 2 beta)"),
    Param("k2", default=0.0, range=NON_NEGATIVE, tunable=True, equation="eq. 37",
          description="power reaching term k2 |s|^alpha1 sat(s/phi) ({eq}), both axes"),
    Param("k3", default=20.0, range=NON_NEGATIVE, tunable=True, equation="eq. 37",
          description="double-power reaching term k3 |s|^alpha2 sat(s/phi) ({eq}), both axes"),
    Param("alpha1", default=0.5, range=Range(0.0, 1.0, min_open=True), tunable=True,
          description="power alpha1 of the k2 term, 0 < alpha1 <= 1"),
    Param("alpha2", default=1.5, range=Range(1.0), tunable=True,
          description="power alpha2 of the k3 term, alpha2 >= 1"),
    Param("phi", default=0.2, range=POSITIVE, tunable=True,
          description="boundary layer phi of sat(s/phi) in place of sgn/fal"),
    Param("horizon", INTEGER, default=2, range=Range(1), equation="eq. 39",
          description="samples ahead the reaching law is imposed with the correction held (1 inverts the B zero "
                      "as {eq} does and needs beta = 0)"),
    Param("mismatch_pole", default=0.0, range=Range(0.0, 1.0, max_open=True),
          description="pole of a low-pass on the Smith predictor's measured mismatch (0 = the classical Smith "
                      "predictor)"),
    *RDOB_WEIGHTS,
    Param("observer", BOOLEAN, default=True,
          description="true: the band-designed RDOB per axis (robust_rdob_*); false: no disturbance observer"),
    SAMPLED["divergence_bound"],
)

RUN_TIME = tuple(n for n in ROBUST.names if n not in RDOB_WEIGHTS)
"""What :class:`bilateral.control.robust.RobustController` reads."""
