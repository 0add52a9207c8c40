"""The transport delay y(t) = u(t - D) (:class:`bilateral.plants.delay.TransportDelay`)."""

from bilateral.parameters.declaration import POSITIVE, Param, Parameters

DELAY = Parameters(
    Param("D", default=0.02, range=POSITIVE, unit="s",
          description="delay, > 0: a whole number (>= 1) of communication steps (paper: 20 ms = 10 steps of "
                      "2 ms); D = 0 would be direct feedthrough, which this FMU does not declare: connect u "
                      "directly instead"),
    Param("initial", default=0.0, description="output before the first D has passed"),
)
