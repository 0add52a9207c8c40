"""Parameters every sampled controller of the project reads, with one meaning and one default.

The paper's controller (:mod:`bilateral.parameters.paper`) and the robust mode
(:mod:`bilateral.parameters.robust`) both declare these very objects, so the
BilateralController FMU's two presets share them.
"""

from bilateral.parameters.declaration import INTEGER, NON_NEGATIVE, POSITIVE, Param, Parameters, Range

#: the most samples of delay (and of encoder delay) the controller takes: the paper preset's set-up
#: (the GPC polynomials, polymul_b) is quadratic in `delay` -- 0.38 s at 1e4 samples, 38.6 s at 1e5
#: (issue 28) -- and 4096 (8.2 s at 2 ms) sets up in 0.17 s native, 0.07 s pythonfmu (docs/native.md)
MAX_DELAY_SAMPLES = 4096

SAMPLED = Parameters(
    Param("beta", default=1.0, range=NON_NEGATIVE, tunable=True, equation="eq. 33",
          description="bilateral coupling gain: each axis' error carries beta (partner - self)"),
    Param("delay", INTEGER, default=10, range=Range(0, MAX_DELAY_SAMPLES), equation="eq. 22",
          description="total loop delay of the position measurement in samples = prediction horizon j ({eq}) "
                      "/ Smith predictor delay"),
    Param("encoder_delay", INTEGER, default=0, range=Range(0, MAX_DELAY_SAMPLES),
          description="extra samples of delay on the encoder path added by the master (e.g. 1 under Jacobi "
                      "coupling); the observers delay their input history by as much"),
    Param("dt", default=0.002, range=POSITIVE, unit="s",
          description="sample period T; the communication step must equal it"),
    Param("divergence_bound", default=1e6, range=POSITIVE,
          description="|u|, |u_f|, |s| or |y_hat| above this (or non-finite) means diverged"),
)
