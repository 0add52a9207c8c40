"""The shared FMI face layer (bilateral.fmi) with a tiny private test model.

In-process tests call the face the way pythonfmu's C++ does (no exception
may come out of any callback); one test builds the test model into an FMU
with bilateral.build.python_edition.build_one to check the build hook, the fixed sample period
and the fault path through fmpy.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bilateral.fmi.face import FmuFace  # noqa: E402
from bilateral.fmi.variables import Var, declare  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402


class Accumulator:
    """A pure-Python model with hidden state: running sum and a history."""

    def __init__(self, gain):
        if gain == 13.0:
            raise ValueError("gain = 13 is unlucky")
        self.gain = gain
        self.total = 0.0
        self.history = []

    def step(self, u):
        if u > 1e6:
            raise RuntimeError("model bug")  # an unexpected exception
        self.total += self.gain * u
        self.history.append(u)


class AccumulatorFace(FmuFace):
    model_name = "Accumulator"
    fixed_step_parameter = "T"
    variables = declare(
        Var("u", "input", start=0.0, description="input"),
        Var("y", "output", description="gain * sum of inputs"),
        Var("n", "output", "Integer", description="number of steps"),
        Var("gain", "parameter", start=1.0, min=0.0, max=100.0, description="gain"),
        Var("T", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s", description="sample period"),
        Var("label", "parameter", "String", start="a%b", description="a label"),
        Var("scale", "parameter", start=1.0, variability="tunable", description="tunable"),
    )

    def setup(self):
        self.m = Accumulator(self.values["gain"])

    def start(self):
        self.values["y"] = 0.0
        self.values["n"] = 0

    def step(self, t, h):
        self.m.step(self.values["u"])
        self.values["y"] = self.m.total * self.values["scale"]
        self.values["n"] = len(self.m.history)

    def retune(self, names):
        pass  # scale is read at every step

    def get_state(self):
        return {"total": self.m.total, "history": list(self.m.history)}

    def set_state(self, s):
        self.m.total = s["total"]
        self.m.history = list(s["history"])


def make(**params):
    f = AccumulatorFace(instance_name="test", resources=None)
    f.setup_experiment(0.0, None, None)
    f.enter_initialization_mode()
    for name, value in params.items():
        vr = f.variables.vr(name)
        kind = f.variables[name].pythonfmu_type
        getattr(f, "set_" + kind.lower())([vr], [value])
    f.exit_initialization_mode()
    return f


def vr(name):
    return AccumulatorFace.variables.vr(name)


def errors(f):
    return [m.msg for m in f.log_queue if m.status == Fmi2Status.error]


# ------------------------------------------------------------ declaration
def test_declaration_rules():
    with pytest.raises(ValueError, match="fixed or tunable"):
        Var("p", "parameter", start=1.0, variability="continuous")
    with pytest.raises(ValueError, match="start value is required"):
        Var("p", "parameter")
    with pytest.raises(ValueError, match="unit"):
        Var("p", "parameter", start=1.0, unit="furlong")
    with pytest.raises(ValueError, match="declared twice"):
        declare(Var("a", "input", start=0.0), Var("a", "input", start=0.0))
    with pytest.raises(ValueError, match="not a declared input"):
        declare(Var("y", "output", depends=("x",)))
    with pytest.raises(ValueError, match="start value"):
        Var("p", "parameter", start=-1.0, min=0.0)
    v = Var("k", "parameter", "Enumeration", start=1, items=("a", "b"))
    assert (v.min, v.max, v.variability, v.initial) == (1, 2, "fixed", "exact")
    assert Var("y", "output").initial == "calculated"
    assert Var("i", "output", "Integer").variability == "discrete"
    assert Var("x", "parameter", start=1.0, min=0.0, min_exclusive=True).check_value(0.0) == "must be > 0.0"
    assert "NaN" in Var("x", "input", start=0.0).check_value(math.nan)


def test_registration_follows_the_declaration():
    f = AccumulatorFace(instance_name="reg", resources=None)
    assert [v.name for v in f.vars.values()] == [v.name for v in AccumulatorFace.variables]
    assert [v.value_reference for v in f.vars.values()] == list(range(len(AccumulatorFace.variables)))


# ------------------------------------------------- nothing escapes, ever
def test_callbacks_never_raise():
    f = make()
    f.set_real([999], [1.0])  # unknown value reference
    f.set_real([vr("n")], [1.0])  # wrong type
    f.set_integer([vr("u")], [1])
    f.set_string([vr("gain")], ["x"])
    f.set_boolean([0], [True])
    assert math.isnan(f.get_real([999])[0])
    assert f.get_integer([vr("u")]) == [0]
    assert f.get_string([vr("label")]) == ["a%b"]
    assert f.do_step(0.0, 0.002) is False  # the errors above are refused at the step
    f.terminate()
    assert f._fmu_state_from_bytes(b"\xff\xfe")["format"] == "invalid"
    assert b"invalid" in f._fmu_state_to_bytes({"x": object()})
    f._set_fmu_state({"format": "nonsense"})
    f._set_fmu_state(None)
    f.do_step(float("nan"), float("nan"))
    assert len(errors(f)) >= 6


def test_unexpected_model_exception_becomes_a_discard():
    f = make()
    f.set_real([vr("u")], [2e6])
    assert f.do_step(0.0, 0.002) is False
    assert f.mode == "error"
    assert any("unexpected RuntimeError: model bug" in m for m in errors(f))
    assert f.do_step(0.0, 0.002) is False  # stays failed


def test_model_value_error_at_setup_is_a_refusal_naming_it():
    f = make(gain=13.0)
    assert f.do_step(0.0, 0.002) is False
    assert any("gain = 13 is unlucky" in m for m in errors(f))


def test_percent_signs_are_escaped_for_the_printf_logger():
    f = make()
    f.set_real([vr("u")], [math.nan])
    f._log(Fmi2Status.error, "100% sure")
    assert any(m.msg == "100%% sure" for m in f.log_queue)


# ------------------------------------------------------ refusals and rules
def test_nan_input_refused_then_cleared_by_a_valid_set():
    f = make()
    f.set_real([vr("u")], [math.nan])
    assert f.values["u"] == 0.0
    assert any(m.startswith("u = nan refused") for m in errors(f))
    f.set_real([vr("u")], [1.0])  # a valid value clears the refusal
    assert f.do_step(0.0, 0.002) is True
    assert f.get_real([vr("y")]) == [1.0]


def test_range_fixed_and_calling_sequence():
    f = make(gain=200.0)
    assert any("gain = 200.0 refused: must be <= 100.0" in m for m in errors(f))
    assert f.do_step(0.0, 0.002) is False

    f = make()
    assert f.do_step(0.0, 0.002) is True
    f.set_real([vr("gain")], [2.0])
    assert f.values["gain"] == 1.0
    assert f.do_step(0.002, 0.002) is False
    assert any("gain is a fixed parameter" in m for m in errors(f))

    f = make()
    f.set_real([vr("scale")], [3.0])  # tunable: applied
    f.set_real([vr("u")], [1.0])
    assert f.do_step(0.0, 0.002) is True and f.values["y"] == 3.0

    f = AccumulatorFace(instance_name="seq", resources=None)
    assert f.do_step(0.0, 0.002) is False  # before initialization
    assert any("not allowed in mode instantiated" in m for m in f.log_queue[-1:] for m in [m.msg])

    f = make()
    assert f.do_step(0.5, 0.002) is False  # a communication point that is not the FMU's time
    assert any("does not match the FMU time" in m for m in errors(f))


def test_fixed_sample_period_is_enforced():
    f = make(T=0.001)
    assert f.do_step(0.0, 0.001) is True
    assert f.do_step(0.001, 0.002) is False
    assert any("communication step 0.002 s differs from the fixed sample period T = 0.001 s" in m
               for m in errors(f))


# ------------------------------------------------------------------- state
def test_state_round_trip_includes_hidden_model_state():
    f = make(gain=2.0)
    for k in range(5):
        f.set_real([vr("u")], [float(k)])
        assert f.do_step(k * 0.002, 0.002)
    blob = f._fmu_state_to_bytes(f._get_fmu_state())
    g = AccumulatorFace(instance_name="other", resources=None)
    g._set_fmu_state(f._fmu_state_from_bytes(blob))
    assert g.m.history == [0.0, 1.0, 2.0, 3.0, 4.0] and g.values == f.values
    assert g.mode == "stepComplete" and g.time == f.time
    for x in (f, g):
        x.set_real([vr("u")], [10.0])
        assert x.do_step(x.time, 0.002)
    assert f.values == g.values and f.m.history == g.m.history
    json.loads(blob)  # serialised as JSON


# -------------------------------------------------------------- as an FMU
SCRIPT = '''
try:
    import bilateral_fmu_boot
except ImportError:
    pass
else:
    bilateral_fmu_boot.ensure_bilateral()
from bilateral.fmi.face import FmuFace
from bilateral.fmi.variables import Var, declare


class TestHookFace(FmuFace):
    model_name = "HookTest{tag}"
    fixed_step_parameter = "T"
    variables = declare(
        Var("u", "input", start=0.0, description="input"),
        Var("y", "output", description="gain * u held"),
        Var("gain", "parameter", start=1.0, description="computed at build time"),
        Var("T", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s", description="period"),
    )

    @classmethod
    def build_hook(cls, ctx):
        return {{"start": {{"gain": 0.1 + 0.2}}, "files": {{"table.json": b"[1, 2, 3]"}}}}

    def setup(self):
        import json, os
        with open(os.path.join(self.resources, "table.json")) as f:
            self.table = json.load(f)

    def start(self):
        self.values["y"] = 0.0

    def step(self, t, h):
        if self.values["u"] > 1e6:
            raise RuntimeError("model bug")
        self.values["y"] = self.values["gain"] * self.values["u"] * len(self.table)
'''


def test_build_hook_fixed_step_and_fault_through_fmpy(tmp_path):
    from bilateral.build import python_edition
    import fmpy
    from fmu_host import Instance
    from fmpy.validation import validate_fmu

    tag = uuid.uuid4().hex[:8]
    script = tmp_path / f"bilateral_test_hook_{tag}.py"  # unique module name
    script.write_text(textwrap.dedent(SCRIPT.format(tag=tag)))
    path = python_edition.build_one(python_edition.FmuSpec(str(script)), tmp_path / "dist", verbose=False)
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    gain = [v for v in md.modelVariables if v.name == "gain"][0]
    assert float(gain.start) == 0.1 + 0.2  # exact (repr), not 16 digits
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    with Instance(path) as m:
        m.initialize()
        assert m.get("gain") == [0.1 + 0.2]
        m.set(u=2.0)
        assert m.step(0.002) == 0
        assert m.get("y") == [(0.1 + 0.2) * 2.0 * 3]
        assert m.step(0.004) == 2
        assert any("fixed sample period T = 0.002 s" in t for s, c, t in m.messages)
    with Instance(path) as m:
        m.initialize()
        m.set(u=1e7)
        assert m.step(0.002) == 2
        assert any("unexpected RuntimeError: model bug" in t for s, c, t in m.messages)


def test_the_run_time_layer_and_the_faces_import_nothing_of_the_build():
    """What an FMU runs (bilateral.fmi and the face scripts) never needs bilateral.build, which makes them."""
    import subprocess

    scripts = ["plants/bilateral_motor_plant.py", "plants/bilateral_transport_delay.py",
               "plants/bilateral_signal_source.py", "fmu_src/bilateral_controller.py"]
    code = ("import runpy, sys; import bilateral.fmi, bilateral.fmi.face, bilateral.fmi.controller.declarations, bilateral.fmi.controller.from_fmu, "
            "bilateral.fmi.controller.to_fmu, bilateral.fmi.controller.fingerprints, "
            "bilateral.fmi.boot, bilateral.fmi.preload, bilateral.fmi.bundle; "
            f"[runpy.run_path(str(sys.argv[1] + '/' + s)) for s in {scripts!r}]; "
            "print(sorted(m for m in sys.modules if m == 'bilateral.build' or m.startswith('bilateral.build.')))")
    out = subprocess.run([sys.executable, "-c", code, str(ROOT)], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout
