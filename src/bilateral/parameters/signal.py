"""The reference / disturbance signal (:class:`bilateral.plants.signals.Signal`).

The defaults are the SignalSource FMU's (a unit step at t = 0); :class:`~bilateral.plants.signals.Signal`
itself defaults to the constant 0, the neutral signal of the scenarios.
"""

from bilateral.parameters.declaration import ENUMERATION, NON_NEGATIVE, Param, Parameters

SIGNAL = Parameters(
    Param("kind", ENUMERATION, default="step", items=("constant", "step", "sine", "ramp"), tunable=True,
          description="1 = constant (offset), 2 = step (offset, then offset + amplitude from start_time), "
                      "3 = sine, 4 = ramp (amplitude = slope)"),
    Param("amplitude", default=1.0, tunable=True, description="step height, sine amplitude or ramp slope (per s)"),
    Param("frequency", default=0.0, range=NON_NEGATIVE, unit="Hz", tunable=True, description="sine frequency"),
    Param("phase", default=0.0, unit="rad", tunable=True, description="sine phase"),
    Param("offset", default=0.0, tunable=True, description="value before start_time"),
    Param("start_time", default=0.0, unit="s", tunable=True, description="step time / start of the sine or ramp"),
    Param("preview_step", default=0.0, range=NON_NEGATIVE, unit="s",
          description="h for y_next before the first step (0: the DefaultExperiment step, 2 ms)"),
)
