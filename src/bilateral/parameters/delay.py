"""The transport delay y(t) = u(t - D) (:class:`bilateral.plants.delay.TransportDelay`)."""

from bilateral.parameters.declaration import Param, Parameters, Range

#: the longest delay the TransportDelay takes, s: its buffer holds D / h samples (D = 1e6 s allocated
#: 3.9 GB, issue 28); 60 s is 30 000 samples at 2 ms (docs/native.md)
MAX_D = 60.0

DELAY = Parameters(
    Param("D", default=0.02, range=Range(0.0, MAX_D, min_open=True), unit="s",
          description="delay, > 0: a whole number (>= 1) of communication steps (paper: 20 ms = 10 steps of "
                      "2 ms); D = 0 would be direct feedthrough, which this FMU does not declare: connect u "
                      "directly instead"),
    Param("initial", default=0.0, description="output before the first D has passed"),
)
