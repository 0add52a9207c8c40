"""The transport delay y(t) = u(t - D) (:class:`bilateral.plants.delay.TransportDelay`)."""

from bilateral.parameters.declaration import NON_NEGATIVE, Param, Parameters

DELAY = Parameters(
    Param("D", default=0.02, range=NON_NEGATIVE, unit="s",
          description="delay; a whole number (>= 1) of communication steps (paper: 20 ms = 10 steps of 2 ms)"),
    Param("initial", default=0.0, description="output before the first D has passed"),
)
