"""The native MotorPlant, TransportDelay and SignalSource FMUs (C) in the plain C host and through
fmpy, against the pythonfmu edition: the same modelDescription, the same numbers (noise included),
bad input refused with the reason, memory flat, sanitizers clean, tool checks."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from native_host import SANITIZER_ENV, Fmu, init_lines, python_replay, replay_lines, \
    replay_results, run_host, sanitized_copy
from test_native_controller import _canonical

fmpy = pytest.importorskip("fmpy")

MODELS = ("MotorPlant", "TransportDelay", "SignalSource")
CASES = {  # model -> parameter sets of the replay
    "MotorPlant": [{}, {"model": 2}, {"coulomb": 0.05, "imbalance": 0.02, "enc_noise_std": 1e-4}],
    "TransportDelay": [{}, {"D": 0.006, "initial": 0.5}],
    "SignalSource": [{}, {"kind": 3, "amplitude": 0.5, "frequency": 1.0, "phase": 0.3},
                     {"kind": 4, "amplitude": 2.0, "start_time": 0.1, "preview_step": 0.001}],
}


@pytest.fixture(scope="module", params=MODELS)
def model(request):
    return request.param


@pytest.fixture(scope="module")
def pair(model, built_fmus, tmp_path_factory):
    native = built_fmus / "native" / f"{model}.fmu"
    return built_fmus / f"{model}.fmu", native, Fmu.open(native, tmp_path_factory.mktemp(model))


def _rows(model):
    from bilateral.build.crosscheck import cases

    ins, outs = cases()[model]
    n = 300
    rows = [{k: float(v[i]) for k, v in (ins or {}).items()} for i in range(n)]
    return rows, outs


def test_model_description_is_the_pythonfmu_editions(pair):
    py, native, _ = pair
    with zipfile.ZipFile(py) as a, zipfile.ZipFile(native) as b:
        assert _canonical(a.read("modelDescription.xml")) == _canonical(b.read("modelDescription.xml"))


def test_fmpy_validate_and_the_fmutool_checker(pair):
    from fmpy.validation import validate_fmu

    _, native, _ = pair
    assert validate_fmu(str(native)) == []
    proc = subprocess.run([str(Path(sys.executable).parent / "fmutool"), "-input", str(native), "-check"],
                          capture_output=True, text=True, timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "No semantic error" in text and "seems to be compliant" in text, text


def test_host_replay_equals_the_pythonfmu_edition(c_host, pair, model):
    py, _, fmu = pair
    rows, outs = _rows(model)
    spread = 0.0
    for params in CASES[model]:
        ans = run_host(c_host, ["maps", *replay_lines(fmu, params, rows, outs)])
        assert ans.results[0] == "none" and ans.returncode == 0 and ans.allocs == 0, ans.stderr
        got = replay_results(ans, outs, fmu)
        ref = python_replay(py, params, rows, outs)
        assert len(got) == len(ref) == len(rows), (params, ans.logs[-3:])
        assert np.array_equal(np.array(got), np.array(ref)), (params, np.abs(np.array(got) - np.array(ref)).max())
        spread = max(spread, float(np.ptp(np.array(ref))))
    assert spread > 0  # the outputs move


def test_fmpy_cross_check_files(pair, model, built_fmus):
    """The pythonfmu edition's cross-check reference (<Model>_ref.csv from <Model>_in.csv) is the
    native FMU's result."""
    from bilateral.build import crosscheck
    from fmpy.util import read_csv

    _, native, _ = pair
    ins = built_fmus / f"{model}_in.csv"
    got = crosscheck.simulate(native, model, read_csv(ins) if ins.is_file() else None)
    ref = read_csv(built_fmus / f"{model}_ref.csv")
    for n in ref.dtype.names:
        assert np.array_equal(got[n], ref[n]), n


BAD = {
    "MotorPlant": [
        (["setr 0 {u} 1e308", "step 0 0.0 0.002"], "2", "1e+308"),
        (["setr 0 {d} nan"], "3", "d = nan refused: NaN is not a valid value"),
        (["setr 0 {K} -1.0"], "3", "K = -1.0 refused: must be > 0.0"),
        (["seti 0 {model} 2", "step 0 0.0 0.001"], "2", "differs from the fixed sample period dt = 0.002 s"),
        (["seti 0 {meas_noise_seed} -1"], "3", "meas_noise_seed = -1 refused: must be >= 0"),
    ],
    "TransportDelay": [
        (["setr 0 {D} 0.0"], "3", "D = 0.0 refused: must be > 0.0"),  # the declaration: D > 0
        (["setr 0 {D} 0.003", "step 0 0.0 0.002"], "2", "is not a whole number of communication steps"),
        (["step 0 0.0 0.002", "step 0 0.002 0.001"], "2", "differs from the first step 0.002 s"),
        (["setr 0 {u} inf"], "3", "u = inf refused: inf is not finite"),
    ],
    "SignalSource": [
        (["seti 0 {kind} 5"], "3", "kind = 5 refused: must be <= 4"),
        (["setr 0 {frequency} -1.0"], "3", "frequency = -1.0 refused: must be >= 0.0"),
        (["setr 0 {amplitude} 1e400"], "3", "amplitude = inf refused: inf is not finite"),
    ],
}


def test_bad_input_is_refused_with_the_reason(c_host, pair, model):
    _, _, fmu = pair
    vr = {n: v.valueReference for n, v in fmu.vars.items()}
    for lines, status, text in BAD[model]:
        lines = [s.format(**vr) for s in lines]
        at_init = [s for s in lines if not s.startswith(("step", "exit"))]
        if any(s.startswith("step") for s in lines) and not lines[0].startswith("set"):
            script = init_lines(fmu, {}, {}) + ["exit 0", *lines]
        elif any(s.startswith("step") for s in lines):
            script = init_lines(fmu, {}, {}) + at_init[:1] + ["exit 0"] + [s for s in lines if s.startswith("step")]
        else:
            script = init_lines(fmu, {}, {}) + lines
        ans = run_host(c_host, script)
        assert ans.returncode == 0 and ans.results[-1] == status, (lines, ans.results, ans.logs)
        assert any(text in m for _, _, m in ans.logs), (text, ans.logs)


def test_thousand_cycles_and_sanitizers(c_host, asan_host, pair, model, tmp_path):
    _, _, fmu = pair
    ans = run_host(c_host, [f"load 0 {fmu.binary}", f"cycles 0 1000 {fmu.guid} {fmu.uri}"])
    before, after = map(int, ans.results[-1].split())
    assert after - before < 256 and ans.allocs == 0, (before, after)
    asan = sanitized_copy(fmu, tmp_path)
    host = asan_host
    rows, outs = _rows(model)
    vr = {n: v.valueReference for n, v in fmu.vars.items()}
    lines = replay_lines(asan, CASES[model][-1], rows[:100], outs)
    for bad, _, _ in BAD[model]:
        lines += init_lines(asan, {}, {}) + ["exit 0", "step 0 0.0 0.002", "save 0 0", "roundtrip 0 0",
                                              *[s.format(**vr) for s in bad], "restore 0 0", "free 0"]
    lines += [f"cycles 0 50 {asan.guid} {asan.uri}"]
    ans = run_host(host, lines, env=SANITIZER_ENV, timeout=300)
    assert ans.returncode == 0 and "runtime error" not in ans.stderr and "Sanitizer" not in ans.stderr, \
        ans.stderr[-3000:]
    assert ans.allocs == 0


def test_the_status_getters(built_fmus):
    """fmi2Get*Status (FMI 2.0 section 4.2.3), one function over a table in bl_fmi2.c: each type's
    one status kind answered (before and after a refused step), every other kind refused by name."""
    from ctypes import byref, c_char_p, c_double, c_int

    from fmpy.fmi1 import FMICallException
    from fmu_host import Instance

    with Instance(built_fmus / "native" / "MotorPlant.fmu") as m:
        m.initialize()
        assert m.step(0.002) == 0
        f, c = m.fmu, m.fmu.component

        def status(getter, kind, value):
            try:
                getattr(f, getter)(c, kind, byref(value))
            except FMICallException as exc:
                return exc.status
            return 0

        def answers():
            s, t, b, p = c_int(-1), c_double(-1.0), c_int(-1), c_char_p(b"x")
            assert [status("fmi2GetStatus", 0, s), status("fmi2GetRealStatus", 2, t),
                    status("fmi2GetBooleanStatus", 3, b), status("fmi2GetStringStatus", 1, p)] == [0] * 4
            return s.value, t.value, b.value, p.value

        assert answers() == (0, 0.002, 0, b"")
        m.set(u=1e308)
        assert m.step(0.002) == 2  # fmi2Discard
        assert answers() == (2, 0.002, 1, b"")  # Discard, the last successful time, terminated
        assert status("fmi2GetIntegerStatus", 3, c_int()) == 3
        assert status("fmi2GetRealStatus", 0, c_double()) == 3
        errors = [t for s, _, t in m.messages if s == 3]
        assert "getIntegerStatus: no status kind of type fmi2Integer is defined" in errors, errors
        assert "getRealStatus: only fmi2LastSuccessfulTime is a status kind of type fmi2Real" in errors, errors
