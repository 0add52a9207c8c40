"""SignalSource FMU: y(t) and y_next = y(t + h) for a reference preview.

A thin face over bilateral.plants.signals.Signal.  At every communication
point t the outputs are y = value(t) and y_next = value(t + h), where h is
the step of the last doStep and t is counted as t0 + n h (see _outputs) (before the first step: the DefaultExperiment
step, 2 ms, or the parameter preview_step when > 0).  The signal parameters
are tunable: a change after initialization takes effect at the next step.
"""

try:  # must come first: see bilateral/fmi/boot.py (a dead cached 'bilateral' package)
    import bilateral_fmu_boot
except ImportError:  # running outside an FMU
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare, from_param
from bilateral.parameters.signal import SIGNAL
from bilateral.plants.signals import KINDS, Signal


class BilateralSignalSource(FmuFace):
    model_name = "SignalSource"
    description = "Reference / disturbance signal: constant, step, sine or ramp, with a one-step preview"

    variables = declare(
        Var("y", "output", description="signal value at the communication point t"),
        Var("y_next", "output", description="signal value one communication step ahead, at t + h"),
        *(from_param(p, enum_type="SignalKind" if p.items else None) for p in SIGNAL),
    )

    def setup(self):
        p = self.values
        self.signal = Signal(
            kind=KINDS[p["kind"] - 1], amplitude=p["amplitude"], frequency=p["frequency"],
            phase=p["phase"], offset=p["offset"], start_time=p["start_time"],
        )
        if not hasattr(self, "h"):
            self.h = p["preview_step"] or type(self).default_experiment.step_size

    # Times are counted, not accumulated: the n-th point of a run of equal steps h
    # from t0 is t0 + n h (as a sampled loop computes k T), so y and y_next carry no
    # rounding drift of t + h + h + ...; a new step size starts a new run.
    def _outputs(self):
        t0, h, n = self.t0, self.h, self.n
        self.values["y"] = self.signal.value(t0 + n * h)
        self.values["y_next"] = self.signal.value(t0 + (n + 1) * h)

    def start(self):
        self.t0, self.n = self.time, 0
        self._outputs()

    def step(self, t, h):
        if abs(h - self.h) > 1e-12 * self.h:  # a new run of steps
            self.t0, self.n, self.h = t, 0, h
        self.n += 1
        self._outputs()

    def retune(self, names):
        clock = (self.t0, self.n, self.h)
        self.setup()  # the signal is a pure function of t: rebuilding loses nothing
        self.t0, self.n, self.h = clock

    def get_state(self):
        return {"h": self.h, "t0": self.t0, "n": self.n}

    def set_state(self, s):
        self.h, self.t0, self.n = float(s["h"]), float(s["t0"]), int(s["n"])
