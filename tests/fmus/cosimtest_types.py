"""Test FMU Types (built by tests/cosim_fixtures.build_test_fmus): Integer/Boolean/String: ``count``
(steps done), ``flag`` (count odd), ``text`` ("n<count>"), and ``oi = ni + inc``, ``ob = not nb``,
``os = ns + "!"`` from the inputs held in the step.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, String

IN = Fmi2Causality.input
OUT = Fmi2Causality.output
PAR = Fmi2Causality.parameter
FIXED = Fmi2Variability.fixed
DISCRETE = Fmi2Variability.discrete


class CosimTestTypes(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.ni = 0
        self.nb = False
        self.ns = ""
        self.inc = 1
        self.count = 0
        self.flag = False
        self.text = "n0"
        self.oi = 0
        self.ob = False
        self.os = ""
        self.register_variable(Integer("ni", causality=IN, variability=DISCRETE))
        self.register_variable(Boolean("nb", causality=IN, variability=DISCRETE))
        self.register_variable(String("ns", causality=IN, variability=DISCRETE))
        self.register_variable(Integer("inc", causality=PAR, variability=FIXED))
        self.register_variable(Integer("count", causality=OUT, variability=DISCRETE))
        self.register_variable(Boolean("flag", causality=OUT, variability=DISCRETE))
        self.register_variable(String("text", causality=OUT, variability=DISCRETE))
        self.register_variable(Integer("oi", causality=OUT, variability=DISCRETE))
        self.register_variable(Boolean("ob", causality=OUT, variability=DISCRETE))
        self.register_variable(String("os", causality=OUT, variability=DISCRETE))

    def do_step(self, t, h):
        self.oi = self.ni + self.inc
        self.ob = not self.nb
        self.os = self.ns + "!"
        self.count += 1
        self.flag = bool(self.count % 2)
        self.text = "n%d" % self.count
        return True
