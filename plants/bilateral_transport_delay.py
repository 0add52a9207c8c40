"""TransportDelay FMU: y(t) = u(t - D) on the communication grid.

A thin face over bilateral.plants.delay.TransportDelay, a FIFO of
n = D / h samples where h is the communication step (latched at the first
doStep; the step must stay constant and D must be a whole number n >= 1 of
steps).

Within doStep(t_k, h): the input value held over the step, u(t_k), enters
the FIFO; the oldest sample leaves; the output after the step is
y(t_{k+1}) = u(t_{k+1-n}) = u(t_{k+1} - D).  Before the first D has passed,
y = initial (y(t_j) = initial for j < n).  The output at a communication
point never depends on the input set at that point (no direct feedthrough),
so a Jacobi master adds no extra step: the loop sees exactly D.
"""

try:  # must come first: see bilateral/fmi/boot.py (a dead cached 'bilateral' package)
    import bilateral_fmu_boot
except ImportError:  # running outside an FMU
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()

from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare, from_param
from bilateral.parameters.delay import DELAY
from bilateral.plants.delay import TransportDelay, delay_samples


class BilateralTransportDelay(FmuFace):
    model_name = "TransportDelay"
    description = "Transport delay y(t) = u(t - D), D a whole number of communication steps"
    constant_step = True

    variables = declare(
        Var("u", "input", start=0.0, description="delayed signal (input)"),
        Var("y", "output", description="u(t - D); 'initial' before the first D"),
        *(from_param(p) for p in DELAY),
    )

    def setup(self):
        self.fifo = None  # built at the first step, when h is known

    def start(self):
        self.values["y"] = self.values["initial"]

    def check_step(self, h):
        D = self.values["D"]
        try:
            n = delay_samples(D, h)
        except ValueError as exc:
            raise ValueError(f"D = {D!r} s is not a whole number of communication steps h = {h!r} s ({exc})")
        if n < 1:
            raise ValueError(f"D = {D!r} s is shorter than one communication step h = {h!r} s")
        self.fifo = TransportDelay(D, h, self.values["initial"])

    def step(self, t, h):
        self.fifo.step(self.values["u"])  # u(t_k) enters, u(t_k - D) leaves
        self.values["y"] = self.fifo.peek()  # u(t_{k+1} - D)

    def get_state(self):
        if self.fifo is None:
            return None
        return {"D": self.fifo.n, "buffer": self.fifo.get_state()}

    def set_state(self, s):
        if s is None:
            self.fifo = None
            return
        h = self.latched_step
        self.fifo = TransportDelay(self.values["D"], h, self.values["initial"])
        self.fifo.set_state(s["buffer"])
