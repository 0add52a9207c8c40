"""The adaptive mode (:mod:`bilateral.control.adaptive`, docs/adaptive.md): its own parameters.

:data:`ADAPTIVE` in the order of :class:`bilateral.control.adaptive.AdaptiveParameters`' own
fields (it carries the robust mode's :class:`bilateral.control.robust.RobustParameters` as
``robust``: the outer loop and the broadband RDOB ``Q_w``); the defaults are the benchmark's
``adaptive`` variant.  :data:`SYNTHESIS` only shape the low-noise RDOB ``Q_n`` at design time
(an FMU carries its result, the filter coefficients); :data:`RUN_TIME` are read at run time.
Equation numbers (A1)-(A13) are docs/adaptive.md's.  The ranges here are each parameter's own;
the relations between parameters (``f_min < f_max < 1/(2 dt)``, ``rho_acquire <= rho``, ...) are
checked by ``AdaptiveParameters.validate``.
"""

from bilateral.parameters.declaration import INTEGER, POSITIVE, Param, Parameters, Range

_OPEN_UNIT = Range(0.0, 1.0, min_open=True, max_open=True)
_UNIT = Range(0.0, 1.0)

SYNTHESIS = Parameters(
    Param("narrow_order", INTEGER, default=2, range=Range(1),
          description="low-noise RDOB Q_n: order n of W_S (the robust RDOB's ws_weight)"),
    Param("narrow_band_hz", default=3.0, range=POSITIVE, unit="Hz", description="low-noise RDOB Q_n: W_S corner"),
    Param("narrow_lf", default=1e-3, range=POSITIVE, description="low-noise RDOB Q_n: W_S = 1/lf at low frequency"),
    Param("narrow_hf", default=2.0, range=POSITIVE, description="low-noise RDOB Q_n: W_S = 1/hf at high frequency"),
    Param("narrow_wks", default=0.3, range=POSITIVE, description="low-noise RDOB Q_n: the constant weight W_KS"),
)

RUN_TIME_PARAMETERS = Parameters(
    # frequency tracker (A3)-(A5)
    Param("f_min", default=0.5, range=POSITIVE, unit="Hz", equation="A5",
          description="lower end of the frequency tracker's range"),
    Param("f_max", default=40.0, range=POSITIVE, unit="Hz", equation="A5",
          description="upper end of the frequency tracker's range ({eq}), < 1/(2 dt)"),
    Param("f_init", default=10.0, range=POSITIVE, unit="Hz",
          description="the tracker's starting frequency (no frequency is given)"),
    Param("bp_low_hz", default=0.5, range=POSITIVE, unit="Hz", description="high-pass corner in front of the tracker"),
    Param("bp_high_hz", default=30.0, range=POSITIVE, unit="Hz", description="low-pass corner in front of the tracker"),
    Param("rho", default=0.9, range=_OPEN_UNIT, equation="A3", description="notch pole radius when locked, g = 1"),
    Param("rho_acquire", default=0.9, range=_OPEN_UNIT, equation="A5b",
          description="notch pole radius when not locked, g = 0"),
    Param("rho_gate", default=0.98, range=_OPEN_UNIT, equation="A9",
          description="pole radius of the gate's fixed narrow notch"),
    Param("forget", default=0.98, range=Range(0.0, 1.0, min_open=True), equation="A5",
          description="RLS forgetting factor of the tracker"),
    Param("p_max", default=1e4, range=POSITIVE, equation="A5", description="RLS covariance cap of the tracker"),
    Param("power_tc", default=0.2, range=POSITIVE, unit="s", equation="A9",
          description="time constant of the gate's power estimates"),
    Param("freq_tc", default=0.05, range=POSITIVE, unit="s", equation="A5c",
          description="smoothing of the frequency the line observer uses"),
    # resonant line observer (A6)-(A8)
    Param("line_tc", default=0.02, range=POSITIVE, unit="s", equation="A8",
          description="time constant of the line observer's error"),
    Param("line_tc_fast", default=0.01, range=POSITIVE, unit="s", equation="A8c",
          description="time constant of the line observer's error while the gate is shut"),
    Param("dc_tc", default=0.3, range=POSITIVE, unit="s", equation="A8",
          description="time constant of the line observer's constant (load torque) error"),
    # confidence gate (A9)-(A10)
    Param("gate_on", default=0.1, range=_UNIT, equation="A10",
          description="power ratio below which the gate opens fully"),
    Param("gate_off", default=0.3, range=_UNIT, equation="A10",
          description="power ratio above which the gate closes"),
    Param("gate_tc", default=0.1, range=POSITIVE, unit="s", equation="A10",
          description="smoothing time constant of the gate"),
    Param("shut_tc", default=0.004, range=POSITIVE, unit="s", equation="A10b",
          description="time constant of the gate's fast power estimate and of its shutting"),
    # residual gate (A12)-(A13)
    Param("resid_low_hz", default=2.0, range=POSITIVE, unit="Hz", equation="A12",
          description="corner of the two low-passes on the residual difference of the two RDOBs ({eq})"),
    Param("resid_high_hz", default=40.0, range=POSITIVE, unit="Hz", equation="A12",
          description="corner of the high-pass on the residual difference (its noise reference, {eq})"),
    Param("resid_on", default=1e-3, range=POSITIVE, equation="A13",
          description="low/high power ratio of the residual difference above which Q_w's residual starts to replace "
                      "Q_n's"),
    Param("resid_off", default=3e-3, range=POSITIVE, equation="A13",
          description="low/high power ratio of the residual difference above which Q_w's residual has its full "
                      "weight resid_max"),
    Param("resid_max", default=0.6, range=Range(0.0, 1.0, min_open=True), equation="A13",
          description="the weight of Q_w's residual at full disagreement (the rest stays Q_n's)"),
    Param("resid_tc", default=0.05, range=POSITIVE, unit="s", equation="A13",
          description="smoothing time constant of the residual gate"),
)

ADAPTIVE = SYNTHESIS + RUN_TIME_PARAMETERS

RUN_TIME = RUN_TIME_PARAMETERS.names
"""What :class:`bilateral.control.adaptive.AdaptiveRejection` reads (besides the robust mode's run-time fields)."""
