"""Test FMU Source (built by tests/cosim_fixtures.build_test_fmus): no inputs; ``y = offset + slope
* t`` at every communication point (and in initialization mode).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

OUT = Fmi2Causality.output
PAR = Fmi2Causality.parameter
FIXED = Fmi2Variability.fixed


class CosimTestSource(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.offset = 0.0
        self.slope = 1.0
        self.y = 0.0
        self.t0 = 0.0
        self.register_variable(Real("offset", causality=PAR, variability=FIXED))
        self.register_variable(Real("slope", causality=PAR, variability=FIXED))
        self.register_variable(Real("y", causality=OUT))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t0 = start_time

    def enter_initialization_mode(self):
        self.y = self.offset + self.slope * self.t0

    def exit_initialization_mode(self):
        self.y = self.offset + self.slope * self.t0

    def do_step(self, t, h):
        self.y = self.offset + self.slope * (t + h)
        return True
