"""The parameter declarations (bilateral.parameters) are the one source: the core and the FMUs follow them."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import pytest

from bilateral.control import presets
from bilateral.control.nsmp import AxisGains, ControllerConfig
from bilateral.control.adaptive import AdaptiveParameters
from bilateral.control.robust import RobustParameters
from bilateral.fmi.controller.names import ADAPTIVE_NAMES, adaptive_name, paper_name, robust_name
from bilateral.parameters import Param, Range, adaptive, paper, robust
from bilateral.parameters.delay import DELAY
from bilateral.parameters.motor import MOTOR, NOISE, noise_seeds
from bilateral.parameters.signal import SIGNAL
from bilateral.plants.motor import MotorPlant
from bilateral.plants.signals import Signal


def _imported(code: str, names) -> str:
    out = subprocess.run([sys.executable, "-c", f"import sys, {code}; print(','.join(m for m in {tuple(names)!r} "
                          "if m in sys.modules))"], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_declarations_import_neither_numpy_nor_fmi():
    mods = "bilateral.parameters.paper, bilateral.parameters.robust, bilateral.parameters.adaptive, " \
           "bilateral.parameters.motor, bilateral.parameters.delay, bilateral.parameters.signal"
    assert _imported(mods, ("numpy", "pythonfmu", "fmpy", "bilateral.fmi", "bilateral.control")) == ""


def test_control_knows_no_fmi():
    mods = "bilateral.control.nsmp, bilateral.control.robust, bilateral.control.adaptive, " \
           "bilateral.control.observers, bilateral.control.presets"
    assert _imported(mods, ("pythonfmu", "fmpy", "bilateral.fmi", "control", "slycot", "scipy")) == ""


def test_core_dataclasses_are_the_declarations():
    assert tuple(f.name for f in dataclasses.fields(AxisGains)) == paper.AXIS_GAINS.names
    assert tuple(f.name for f in dataclasses.fields(RobustParameters)) == robust.ROBUST.names
    assert {f.name for f in dataclasses.fields(ControllerConfig)} - {"axes"} == set(paper.CONTROLLER.names)
    cfg = ControllerConfig(axes=())
    for p in paper.CONTROLLER:
        assert getattr(cfg, p.name) == p.default
    assert dataclasses.asdict(RobustParameters()) == robust.ROBUST.defaults()
    assert tuple(f.name for f in dataclasses.fields(AdaptiveParameters)) == ("robust",) + adaptive.ADAPTIVE.names
    assert {f: v for f, v in dataclasses.asdict(AdaptiveParameters()).items() if f != "robust"} == \
           adaptive.ADAPTIVE.defaults()


def test_range_text_and_bounds():
    assert str(Range(0.0, 1.0, max_open=True)) == "in [0, 1)"
    assert str(Range(0.0, min_open=True)) == "> 0"
    assert str(Range(1)) == ">= 1"
    r = Range(0.0, 1.0, min_open=True)
    assert not r.contains(0.0) and r.contains(1.0) and r.contains(1e-300)
    with pytest.raises(ValueError, match="x = 2.0 must be in"):
        Param("x", range=Range(0.0, 1.0)).check(2.0)
    with pytest.raises(ValueError, match="must be finite"):
        Param("x").check(math.inf)
    with pytest.raises(ValueError, match="whole number"):
        Param("n", "Integer", range=Range(0)).check(1.5)
    with pytest.raises(ValueError, match="one of"):
        paper.STRUCTURE.check("trilateral")


def _outside(p: Param):
    """Values just outside (or on the open end of) each bound of ``p``'s range."""
    r = p.range
    out = []
    if r.min is not None:
        out.append(r.min if r.min_open else r.min - 1e-9)
    if r.max is not None:
        out.append(r.max if r.max_open else r.max + 1e-9)
    return out


@pytest.mark.parametrize("gain", paper.AXIS_GAINS.names)
def test_axis_gains_refuse_what_the_declaration_refuses(gain):
    p = paper.AXIS_GAINS[gain]
    assert _outside(p), gain
    for bad in _outside(p) + [math.nan]:
        with pytest.raises(ValueError, match=rf"scan_mirror\.{gain} = "):
            dataclasses.replace(presets.NSMP_SCAN_MIRROR, **{gain: bad}).validate("scan_mirror")


def test_robust_and_plants_refuse_what_the_declarations_refuse():
    for p in robust.ROBUST:
        for bad in _outside(p):
            with pytest.raises(ValueError, match=p.name):
                RobustParameters(**{p.name: bad}).validate()
    for name in ("K", "tau", "dt", "coulomb", "imbalance", "max_substep"):
        for bad in _outside(MOTOR[name]):
            with pytest.raises(ValueError, match=name):
                MotorPlant(**{name: bad})
    for p in adaptive.ADAPTIVE:
        for bad in _outside(p):
            with pytest.raises(ValueError, match=p.name):
                AdaptiveParameters(**{p.name: bad}).validate()
    with pytest.raises(ValueError, match="signal frequency"):
        Signal("sine", frequency=_outside(SIGNAL["frequency"])[0])


def _face(path):
    from pathlib import Path

    from bilateral.build import products

    return products.load_face(Path(__file__).resolve().parents[1] / path)


def _same(var, p: Param, name: str):
    r = p.range
    assert (var.type, var.min, var.max, var.min_exclusive, var.max_exclusive, var.unit) == \
           (p.type, r.min if r.min is not None else (1 if p.items else None),
            r.max if r.max is not None else (len(p.items) if p.items else None),
            r.min_open, r.max_open, p.unit), name
    assert var.variability == ("tunable" if p.tunable else "fixed"), name
    assert var.items == p.items, name
    assert p.description.split("{eq}")[0] in var.description, name


def test_fmu_variables_are_the_declarations():
    controller = _face("fmu_src/bilateral_controller.py").variables
    for axis, gains in enumerate((presets.NSMP_SCAN_MIRROR, presets.NSMP_DETECTOR)):
        for p in paper.AXIS_GAINS:
            v = controller[paper_name(p.name, axis)]
            _same(v, p, v.name)
            assert v.start == getattr(gains, p.name)
    for p in paper.OPTIONS:
        _same(controller[p.name], p, p.name)
        assert controller[p.name].start == (p.items.index(p.default) + 1 if p.items else p.default)
    for f in robust.RUN_TIME:
        p = robust.ROBUST[f]
        _same(controller[robust_name(f)], p, f)
        assert controller[robust_name(f)].start == p.default
    for f in adaptive.RUN_TIME:
        p = adaptive.ADAPTIVE[f]
        _same(controller[adaptive_name(f)], p, f)
        assert controller[adaptive_name(f)].start == p.default
    for path, decl in (("plants/bilateral_motor_plant.py", MOTOR + NOISE),
                       ("plants/bilateral_transport_delay.py", DELAY),
                       ("plants/bilateral_signal_source.py", SIGNAL)):
        variables = _face(path).variables
        for p in decl:
            _same(variables[p.name], p, f"{path}: {p.name}")


def test_adaptive_relations_name_the_fmu_parameters():
    """What one range cannot say (f_min < f_max < 1/(2 dt), rho_acquire <= rho, ...), with the FMU's names."""
    for change, name in ((dict(f_min=50.0), "adaptive_f_min"), (dict(f_max=300.0), "adaptive_f_max"),
                         (dict(f_init=45.0), "adaptive_f_init"), (dict(bp_low_hz=40.0), "adaptive_bp_low_hz"),
                         (dict(rho_acquire=0.95), "adaptive_rho_acquire"), (dict(gate_on=0.3), "adaptive_gate_on")):
        with pytest.raises(ValueError, match=rf"^{name} = "):
            AdaptiveParameters(**change).validate(names=ADAPTIVE_NAMES)
    with pytest.raises(ValueError, match="robust_k1"):
        AdaptiveParameters(robust=RobustParameters(k1=-1.0)).validate(names=ADAPTIVE_NAMES)


def test_noise_seed_rule():
    assert noise_seeds(0, 0) == (1, 2) and noise_seeds(3, 1) == (3011, 3012)
    assert (NOISE["enc_noise_seed"].default, NOISE["meas_noise_seed"].default) == (1, 2)


def test_one_controller_interface():
    import inspect

    from bilateral.control import adaptive as ad, interface, lqg, nsmp, observers, pid_smith
    from bilateral.control import robust as rb

    classes = (nsmp.CompoundController, rb.RobustController, ad.AdaptiveController, pid_smith.PIDSmithController,
               lqg.LQGController)
    for cls in classes:
        assert issubclass(cls, interface.AxisController), cls
        for method in ("set_gains", "set_beta", "step", "get_state", "set_state"):
            assert inspect.signature(getattr(cls, method)) == inspect.signature(
                getattr(interface.AxisController, method)), (cls, method)
    assert not any(hasattr(nsmp, n) for n in ("OK", "DIVERGED"))  # one definition: bilateral.control.interface
    assert nsmp.NoObserver is observers.NoObserver


def test_the_paper_controller_latches_as_every_controller():
    from bilateral.control.interface import DIVERGED
    from bilateral.sim.scenarios import RunSpec, build

    ctl, _ = build(RunSpec(noise=0.0, observer="none"))
    assert ctl.step(0.0, 0.0, [float("nan"), 0.0], [0.0, 0.0]) == DIVERGED
    assert all(math.isfinite(v) for v in ctl.u + ctl.uf + ctl.y_hat + ctl.s)  # a host never reads a NaN
    assert ctl.step(0.0, 0.0, [0.0, 0.0], [0.0, 0.0]) == DIVERGED


def test_run_spec_and_controller_config_are_the_declaration():
    from bilateral.sim.scenarios import RunSpec, controller_config

    assert {f.name for f in dataclasses.fields(RunSpec)} >= set(paper.CONTROLLER.names)
    changed = {"encoder_delay": 1, "divergence_bound": 5.0, "beta": 0.5, "solve": "decentralised"}
    cfg = controller_config(RunSpec(**changed))
    assert {n: getattr(cfg, n) for n in changed} == changed


def test_one_axis_table():
    from bilateral.control import lqg, pid_smith
    from bilateral.fmi.controller import declarations, names
    from bilateral.parameters import axes, baselines

    assert declarations.AXES is axes.AXES and names.SUFFIXES is axes.SUFFIXES == ("s", "I")
    for decl in (robust.ROBUST, baselines.PID_SMITH, baselines.LQG):  # per-axis names end in _s / _I only
        assert not [n for n in decl.names if n.endswith("_i")], decl.names
    # the nominal motors and the RDOB weights: one declaration shared by the robust mode and the baselines
    for decl in (baselines.PID_SMITH, baselines.LQG):
        assert all(decl[n] is robust.NOMINAL_MOTORS[n] for n in robust.NOMINAL_MOTORS.names)
    assert all(baselines.PID_SMITH[n] is robust.RDOB_WEIGHTS[n] for n in robust.RDOB_WEIGHTS.names)
    assert dataclasses.asdict(pid_smith.PIDSmithParameters()) == baselines.PID_SMITH.defaults()
    assert dataclasses.asdict(lqg.LQGParameters()) == baselines.LQG.defaults()
