"""Test FMU Guard (built by tests/cosim_fixtures.build_test_fmus): ``y = u`` after each step;
``status`` (Integer) becomes 1 at the end of the step that reaches ``diverge_at``; doStep returns
fmi2Discard (after logging an error) when ``t >= fail_at``, and also sets ``status = 2`` when ``t >=
refuse_at`` (a controller that refuses a diverged step).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

IN = Fmi2Causality.input
OUT = Fmi2Causality.output
PAR = Fmi2Causality.parameter
FIXED = Fmi2Variability.fixed
DISCRETE = Fmi2Variability.discrete


class CosimTestGuard(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.u = 0.0
        self.y = 0.0
        self.fail_at = 1e9
        self.diverge_at = 1e9
        self.refuse_at = 1e9
        self.status = 0
        self.register_variable(Real("u", causality=IN))
        self.register_variable(Real("fail_at", causality=PAR, variability=FIXED))
        self.register_variable(Real("diverge_at", causality=PAR, variability=FIXED))
        self.register_variable(Real("refuse_at", causality=PAR, variability=FIXED))
        self.register_variable(Real("y", causality=OUT))
        self.register_variable(Integer("status", causality=OUT, variability=DISCRETE))

    def do_step(self, t, h):
        try:
            if t >= self.fail_at - 1e-9:
                self.log("guard: refusing the step at t=%.6g (u=%.6g)" % (t, self.u), Fmi2Status.error)
                return False
            if t >= self.refuse_at - 1e-9:
                self.status = 2
                self.log("guard: diverged at t=%.6g" % t, Fmi2Status.error)
                return False
            self.y = self.u
            if t + h >= self.diverge_at - 1e-9:
                self.status = 1
            return True
        except Exception:
            return False
