"""Test FMU Gain (built by tests/cosim_fixtures.build_test_fmus): ``y = k * u``, *direct
feedthrough* (y follows u without a step).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

IN = Fmi2Causality.input
OUT = Fmi2Causality.output
PAR = Fmi2Causality.parameter
FIXED = Fmi2Variability.fixed


class CosimTestGain(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.u = 0.0
        self.k = 1.0
        self.register_variable(Real("u", causality=IN))
        self.register_variable(Real("k", causality=PAR, variability=FIXED))
        self.register_variable(Real("y", causality=OUT, getter=lambda: self.k * self.u))

    def do_step(self, t, h):
        return True
