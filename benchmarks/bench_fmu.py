#!/usr/bin/env python3
"""Cost of one co-simulation step of each FMU, next to the same model in plain Python.

    python benchmarks/bench_fmu.py [--dist dist/] [--steps 20000]

For every entry of ``BENCHES`` it measures, in the same run:

- ``fmu``: one step through fmpy's FMU2Slave -- setReal of the inputs,
  doStep, getReal of the outputs (what a master pays per FMU and step);
- ``face``: the same three calls on the face object in-process (pythonfmu's
  Python side without the C/ctypes crossing);
- ``model``: the plain-Python model call that the face wraps.

Each figure is the median over single steps (perf_counter_ns per step).
The FMUs are built into a temporary folder when --dist has none.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))  # fmu_host

from bilateral.build import python_edition  # noqa: E402
from bilateral.build.products import load_face  # noqa: E402

H = 0.002


@dataclass
class Bench:
    name: str  # model name (FMU file name)
    script: str  # face script
    inputs: tuple  # input names set every step
    outputs: tuple  # output names read every step
    model: Callable[[], Callable[[int], None]]  # returns a one-step plain-Python call
    #: input values at step k (default: a constant 0.5 on every input)
    inputs_at: Callable[[int], list] | None = None
    params: dict | None = None  # parameters set at initialization


def motor_model():
    from bilateral.plants.motor import MotorPlant
    from bilateral.plants.noise import GaussianNoise

    m, enc, meas = MotorPlant(), GaussianNoise(0.0, 1), GaussianNoise(0.01, 2)

    def one(k):
        m.step(0.5, 0.1, H)
        (m.theta, m.omega, m.theta + enc.sample(), m.theta + meas.sample())

    return one


def delay_model():
    from bilateral.plants.delay import TransportDelay

    d = TransportDelay(0.02, H)

    def one(k):
        d.step(0.5)
        d.peek()

    return one


def signal_model():
    from bilateral.plants.signals import Signal

    s = Signal("sine", 1.0, 5.0)

    def one(k):
        s.value(k * H)
        s.value(k * H + H)

    return one


BENCHES = [
    Bench("MotorPlant", "plants/bilateral_motor_plant.py", ("u", "d"),
          ("theta", "omega", "theta_enc", "theta_meas"), motor_model),
    Bench("TransportDelay", "plants/bilateral_transport_delay.py", ("u",), ("y",), delay_model),
    Bench("SignalSource", "plants/bilateral_signal_source.py", (), ("y", "y_next"), signal_model),
    # The controller: one more entry, e.g.
    Bench("BilateralController", "fmu_src/bilateral_controller.py",
          ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I"),
          ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I"),
          lambda: controller_model(), inputs_at=lambda k: controller_inputs(k)),
]


_CONTROLLER_INPUTS: list = []


def controller_inputs(k: int) -> list:
    """The inputs the controller sees at sample k of the paper's bilateral sine run (RDOB, literal fal)."""
    if not _CONTROLLER_INPUTS:
        from bilateral.sim.scenarios import SINE, RunSpec, run

        tr = run(RunSpec(reference=SINE, noise=0.0, duration=200.0))  # long enough for any --steps
        for i in range(len(tr.t) - 1):
            _CONTROLLER_INPUTS.append([float(tr.yr[i]), float(tr.yr[i + 1]), float(tr.y_meas[i, 0]),
                                       float(tr.y_meas[i, 1]), float(tr.enc[i, 0]), float(tr.enc[i, 1])])
    return _CONTROLLER_INPUTS[k]


def controller_model():
    """The core call the FMU wraps: CompoundController.step, both axes, RDOB, joint bilateral solve."""
    from bilateral.sim.scenarios import RunSpec, build

    ctl, _ = build(RunSpec(noise=0.0))
    counter = iter(range(10**9))  # continuous sample index across warm-up and timing

    def one(k):
        x = controller_inputs(next(counter))
        ctl.step(x[0], x[1], x[2:4], x[4:6])
        (ctl.u, ctl.uf, ctl.d_hat, ctl.y_hat, ctl.s)

    return one


def median_us(samples_ns) -> float:
    return statistics.median(samples_ns) / 1000.0


def time_steps(one, n: int) -> float:
    clock = time.perf_counter_ns
    for k in range(min(n, 1000)):  # warm-up
        one(k)
    out = []
    for k in range(n):
        t0 = clock()
        one(k)
        out.append(clock() - t0)
    return median_us(out)


def bench_fmu(path: Path, b: Bench, n: int) -> float:
    from fmu_host import Instance

    inst = Instance(path, logging=False)
    inst.initialize()
    fmu = inst.fmu
    vin = [inst.vr(x) for x in b.inputs]
    vout = [inst.vr(x) for x in b.outputs]
    vals = [0.5] * len(vin)
    state = {"t": 0.0, "k": 0}
    feed = b.inputs_at

    def one(k):
        if vin:
            fmu.setReal(vin, feed(state["k"]) if feed else vals)
        fmu.doStep(state["t"], H)
        state["t"] += H
        state["k"] += 1
        fmu.getReal(vout)

    try:
        return time_steps(one, n)
    finally:
        inst.free()


def bench_face(b: Bench, n: int) -> float:
    face_cls = load_face(ROOT / b.script)
    f = face_cls(instance_name="bench", resources=None)
    f.setup_experiment(0.0, None, None)
    f.enter_initialization_mode()
    f.exit_initialization_mode()
    vin = [face_cls.variables.vr(x) for x in b.inputs]
    vout = [face_cls.variables.vr(x) for x in b.outputs]
    vals = [0.5] * len(vin)
    state = {"t": 0.0, "k": 0}
    feed = b.inputs_at

    def one(k):
        if vin:
            f.set_real(vin, feed(state["k"]) if feed else vals)
        ok = f.do_step(state["t"], H)
        state["t"] += H
        state["k"] += 1
        f.get_real(vout)
        if not ok:
            raise RuntimeError("step refused")

    return time_steps(one, n)


FLOOR_SCRIPT = '''
try:
    import bilateral_fmu_boot
except ImportError:
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()
from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare

INPUTS = {inputs!r}
OUTPUTS = {outputs!r}


class BilateralBenchFloor(FmuFace):
    model_name = "BilateralBenchFloor"
    description = "no-op FMU with the controller's inputs and outputs (benchmark floor)"
    variables = declare(*(Var(n, "input", start=0.0) for n in INPUTS), *(Var(n, "output") for n in OUTPUTS))

    def start(self):
        for n in OUTPUTS:
            self.values[n] = 0.0

    def step(self, t, h):
        pass
'''


def build_floor(like: Bench, workdir: Path) -> Bench:
    """The host-side floor: a no-op FMU on the same face layer with ``like``'s inputs and outputs.

    Built before any FMU is instantiated: after that, ``import pythonfmu`` finds an FMU's
    bundled copy (no binaries) and the build would produce an FMU without binaries."""
    script = workdir / "bilateral_bench_floor.py"  # a unique module name
    script.write_text(FLOOR_SCRIPT.format(inputs=like.inputs, outputs=like.outputs))
    python_edition.build_one(python_edition.FmuSpec(str(script)), workdir, verbose=False)
    return Bench("BilateralBenchFloor", str(script), like.inputs, like.outputs, lambda: (lambda k: None))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", default=str(ROOT / "dist"))
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args(argv)
    dist = Path(args.dist)
    tmp = None
    if not all((dist / f"{b.name}.fmu").is_file() for b in BENCHES):
        tmp = tempfile.TemporaryDirectory(prefix="bench_fmu_")
        dist = Path(tmp.name)
        scripts = {b.script for b in BENCHES}
        for spec in python_edition.FMUS:
            if spec.script in scripts:
                python_edition.build_one(spec, dist, verbose=False)
    ctl = next(b for b in BENCHES if b.name == "BilateralController")
    work = tempfile.TemporaryDirectory(prefix="bench_floor_")
    floor = build_floor(ctl, Path(work.name))
    rows = []
    for b in BENCHES:
        fmu_us = bench_fmu(dist / f"{b.name}.fmu", b, args.steps)
        face_us = bench_face(b, args.steps)
        model_us = time_steps(b.model(), args.steps)
        rows.append((b.name, len(b.inputs), len(b.outputs), fmu_us, face_us, model_us))
    print(f"median us per step, {args.steps} steps of {H} s (setReal inputs + doStep + getReal outputs)")
    print(f"{'FMU':<16}{'in':>3}{'out':>4}{'fmu (fmpy)':>12}{'face (py)':>11}{'model (py)':>12}{'fmu/model':>11}")
    for name, ni, no, a, f, m in rows:
        print(f"{name:<16}{ni:>3}{no:>4}{a:>12.2f}{f:>11.2f}{m:>12.2f}{a / m:>10.1f}x")
    floor_us = bench_fmu(Path(work.name) / f"{floor.name}.fmu", floor, args.steps)
    work.cleanup()
    print(f"floor: a no-op FMU with the controller's {len(ctl.inputs)} inputs and {len(ctl.outputs)} outputs "
          f"costs {floor_us:.2f} us through fmpy (same layer, same run)")
    if tmp:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
