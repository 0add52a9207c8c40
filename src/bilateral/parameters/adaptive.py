"""The adaptive mode (:mod:`bilateral.control.adaptive`, docs/adaptive.md): its own parameters.

:data:`ADAPTIVE` in the order of :class:`bilateral.control.adaptive.AdaptiveParameters`' own
fields (it carries the robust mode's :class:`bilateral.control.robust.RobustParameters` as
``robust``: the outer loop and the broadband RDOB ``Q_w``); the defaults are the benchmark's
``adaptive`` variant.  :data:`SYNTHESIS` only shape the low-noise RDOB ``Q_n`` at design time
(an FMU carries its result, the filter coefficients); :data:`RUN_TIME` are read at run time.
Equation numbers (A1)-(A19) are docs/adaptive.md's.  The ranges here are each parameter's own;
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
    # several lines: the line finder (A14)-(A15), the sections (A16), the joint observer and gate (A17)
    Param("lines", INTEGER, default=3, range=Range(1, 5), equation="A16",
          description="line sections per axis (1: one line, no line finder)"),
    Param("peak_window", default=1.0, range=POSITIVE, unit="s", equation="A14",
          description="length of the line finder's sliding DFT (its bins are 1/peak_window apart)"),
    Param("peak_hop", default=0.1, range=POSITIVE, unit="s", equation="A15",
          description="time between two peak searches"),
    Param("peak_f_low", default=1.5, range=POSITIVE, unit="Hz", equation="A15",
          description="lowest frequency the line finder reports"),
    Param("peak_f_high", default=38.0, range=POSITIVE, unit="Hz", equation="A15",
          description="highest frequency the line finder reports"),
    Param("peak_floor", default=30.0, range=POSITIVE, equation="A15",
          description="a peak's power must exceed this times the spectrum's 10th percentile"),
    Param("peak_prominence", default=20.0, range=POSITIVE, equation="A15",
          description="a peak's power must exceed this times the smaller of the powers two bins either side"),
    Param("peak_rel", default=0.01, range=_OPEN_UNIT, equation="A15",
          description="a peak's power must exceed this times the largest peak's"),
    Param("peak_tol", default=0.5, range=POSITIVE, unit="Hz", equation="A16",
          description="a peak within this (or 5 % of its frequency) of a section's frequency is that section's"),
    Param("peak_sep", default=1.5, range=POSITIVE, unit="Hz", equation="A16",
          description="least distance between two sections' frequencies"),
    Param("peak_stale", default=0.5, range=POSITIVE, unit="s", equation="A16",
          description="a section whose line no peak search has found for this long is dropped"),
    Param("peak_confirm", default=1.0, range=POSITIVE, unit="s", equation="A16",
          description="a section's line is used once the peak searches have found it this long within peak_steady"),
    Param("peak_steady", default=0.2, range=POSITIVE, unit="Hz", equation="A16",
          description="how far a confirmed line's peak may move from where it was first found"),
    Param("peak_reset_gate", default=0.5, range=_UNIT, equation="A16",
          description="a section with its gate above this keeps its frequency when a peak search disagrees"),
    Param("multi_band", default=0.1, range=POSITIVE, unit="Hz", equation="A16",
          description="with several sections, each tracker is confined to its peak's frequency +- this"),
    Param("multi_line_tc", default=0.05, range=POSITIVE, unit="s", equation="A17",
          description="time constant of the joint observer's errors with several sections"),
    # the event detector (A18)-(A19)
    Param("event_tc", default=0.05, range=POSITIVE, unit="s", equation="A18",
          description="time constant of the event detector's nominal-plant observer ({eq})"),
    Param("event_hp_hz", default=2.0, range=POSITIVE, unit="Hz", equation="A18",
          description="corner of the high-pass on the event detector's innovation ({eq})"),
    Param("event_threshold", default=5.0, range=POSITIVE, equation="A19",
          description="the innovation, in its own rms, above which the gates shut at once ({eq})"),
)

ADAPTIVE = SYNTHESIS + RUN_TIME_PARAMETERS

PEAK_MAX_WINDOW = 2048
"""The most samples the line finder's window may hold (``peak_window / dt``; the C edition's buffer)."""
PEAK_MAX_BINS = 256
"""The most sliding-DFT bins the line finder may keep (``peak_f_high * peak_window + 4``)."""

RUN_TIME = RUN_TIME_PARAMETERS.names
"""What :class:`bilateral.control.adaptive.AdaptiveRejection` reads (besides the robust mode's run-time fields)."""
