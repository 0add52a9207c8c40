"""Test FMU Filter (built by tests/cosim_fixtures.build_test_fmus): ``y <- a * y + b * u`` in each
doStep (no feedthrough); y = y0 from initialization mode on.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

IN = Fmi2Causality.input
OUT = Fmi2Causality.output
PAR = Fmi2Causality.parameter
FIXED = Fmi2Variability.fixed


class CosimTestFilter(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.u = 0.0
        self.a = 1.0
        self.b = 1.0
        self.y0 = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=IN))
        self.register_variable(Real("a", causality=PAR, variability=FIXED))
        self.register_variable(Real("b", causality=PAR, variability=FIXED))
        self.register_variable(Real("y0", causality=PAR, variability=FIXED))
        self.register_variable(Real("y", causality=OUT))

    def enter_initialization_mode(self):
        self.y = self.y0

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, t, h):
        self.y = self.a * self.y + self.b * self.u
        return True
