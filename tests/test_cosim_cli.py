"""``bilateral simulate``: one-line errors and exit codes, CSV + units sidecar, plots,
FMU errors with the FMU's log message, status != 0, Ctrl-C (hook and real SIGINT)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bilateral.cosim import (Diverged, FMUError, Interrupted, load_system, read_csv, register_layout,
                             simulate_system)
from bilateral.cosim.progress import ProgressBar
from cosim_fixtures import SSDBuilder, build_test_fmus, default_stop_signals, one_line_error, ssv_xml
from cosim_fixtures import run_simulate as run

R = "Real"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("fmus"), ["Source", "Gain", "Filter", "Guard"])


def builder(stop=1.0, step=0.1, guard=True):
    b = SSDBuilder("cli")
    b.component("src", "resources/Source.fmu", [("y", "output", R)])
    b.component("gain", "resources/Gain.fmu", [("u", "input", R), ("y", "output", R)])
    b.connect("src", "y", "gain", "u")
    if guard:
        b.component("guard", "resources/Guard.fmu", [("u", "input", R), ("y", "output", R)])
        b.connect("gain", "y", "guard", "u")
    b.binding("gain", [("k", R, 2.0)])
    b.experiment(start=0.0, stop=stop, step=step)
    return b


def files(fmus):
    return {f"resources/{n}.fmu": p for n, p in fmus.items()}


def test_csv_and_units_sidecar(tmp_path, fmus, capsys):
    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    out = tmp_path / "out.csv"
    code, _, err = run(capsys, ssp, "--output", out, "--record", "gain.k", "--stop-time", "0.5",
                       "--coupling", "jacobi")
    assert code == 0, err
    assert "5 steps of 0.1 s (jacobi, 3 FMUs)" in err
    lines = out.read_text().splitlines()
    assert lines[0] == "time,src.y,gain.k,gain.y,guard.y,guard.status"
    assert len(lines) == 7
    t, src, k, gy, guy, st = lines[3].split(",")
    assert (float(t), float(src), float(k), float(gy), float(guy), st) == (0.2, 0.2, 2.0, 0.2, 0.0, "0")
    side = json.loads((tmp_path / "out.csv.json").read_text())
    assert side["units"] == {"time": "s", "src.y": "rad", "gain.k": None, "gain.y": "V", "guard.y": "rad",
                             "guard.status": None}
    assert side["run"]["coupling"] == "jacobi" and side["run"]["stopped"] is None
    assert side["run"]["order"] == ["src", "gain", "guard"]
    back = read_csv(out)
    assert back.dtype["guard.status"] == np.int32
    np.testing.assert_allclose(back["gain.y"], [0, 0, 0.2, 0.4, 0.6, 0.8], atol=1e-12)


def test_plot_default_and_registered_layout(tmp_path, fmus, capsys):
    d = builder(guard=False).write_dir(tmp_path / "d", files(fmus))
    png = tmp_path / "p.png"
    code, _, err = run(capsys, d, "--plot", png)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    seen = {}

    def layout(fig, result, units):
        seen["cols"] = result.dtype.names
        ax = fig.subplots()
        ax.plot(result["time"], result["gain.y"] - result["src.y"])

    register_layout("test-sync", layout)
    code, _, err = run(capsys, d, "--plot", tmp_path / "q.png", "--plot-layout", "test-sync")
    assert code == 0 and "gain.y" in seen["cols"]
    panels = tmp_path / "layout.json"
    panels.write_text(json.dumps([{"title": "error", "signals": ["gain.y - src.y"]}]))
    code, _, err = run(capsys, d, "--plot", tmp_path / "r.png", "--plot-layout", panels)
    assert code == 0 and (tmp_path / "r.png").stat().st_size > 1000
    panels.write_text(json.dumps([{"signals": ["gain.y - nope.y"]}]))
    code, _, err = run(capsys, d, "--plot", tmp_path / "s.png", "--plot-layout", panels)
    assert code == 2 and "no column 'nope.y'" in one_line_error(err)


def _guarded(tmp_path, fmus, param: str, t: float) -> Path:
    """The test system with its guard told ``param = t`` (fail_at, diverge_at, refuse_at)."""
    b = builder()
    b.binding("guard", [(param, R, t)])
    return b.write_dir(tmp_path / "d", files(fmus))


def _one_line_stop(capsys, d, out) -> tuple:
    """``bilateral simulate d -o out`` that stops: its exit code and its one line on stderr."""
    code, _, err = run(capsys, d, "-o", out)
    return code, one_line_error(err)


def test_fmu_error_names_component_time_and_log_message(tmp_path, fmus, capsys):
    d = _guarded(tmp_path, fmus, "fail_at", 0.3)
    out = tmp_path / "o.csv"
    code, line = _one_line_stop(capsys, d, out)
    assert code == 3
    assert "component 'guard'" in line and "t = 0.3" in line and "fmi2Discard" in line
    assert "guard: refusing the step at t=0.3" in line  # the FMU's own log message
    r = read_csv(out)
    np.testing.assert_allclose(r["time"], [0.0, 0.1, 0.2, 0.3], atol=1e-12)  # valid up to t = 0.3
    assert json.loads((tmp_path / "o.csv.json").read_text())["run"]["stopped"] == "fmu-error"
    with load_system(d) as s:
        with pytest.raises(FMUError) as ei:
            simulate_system(s)
    assert ei.value.component == "guard" and ei.value.function == "fmi2DoStep" and ei.value.status == 2
    assert abs(ei.value.time - 0.3) < 1e-12 and len(ei.value.result) == 4


def test_status_output_nonzero_stops_the_run(tmp_path, fmus, capsys):
    d = _guarded(tmp_path, fmus, "diverge_at", 0.5)
    out = tmp_path / "o.csv"
    code, line = _one_line_stop(capsys, d, out)
    assert code == 4
    assert "guard.status = 1 at t = 0.5" in line and "diverged" in line and "wrote 6 rows" in line
    r = read_csv(out)
    assert list(r["guard.status"]) == [0, 0, 0, 0, 0, 1]
    with load_system(d) as s:
        with pytest.raises(Diverged) as ei:
            simulate_system(s)
    assert ei.value.component == "guard" and ei.value.value == 1 and len(ei.value.result) == 6


def test_step_refused_with_status_nonzero_is_reported_as_divergence(tmp_path, fmus, capsys):
    d = _guarded(tmp_path, fmus, "refuse_at", 0.4)
    code, line = _one_line_stop(capsys, d, tmp_path / "o.csv")
    assert code == 4
    assert "guard.status = 2 in the step from t = 0.4 s" in line and "guard: diverged at t=0.4" in line
    assert len(read_csv(tmp_path / "o.csv")) == 5


def test_keyboard_interrupt_hook_gives_truncated_valid_csv(tmp_path, fmus, capsys, monkeypatch):
    d = builder(stop=100.0, step=0.01).write_dir(tmp_path / "d", files(fmus))
    with load_system(d) as s:
        def cb(k, n, t):
            if k >= 100:
                raise KeyboardInterrupt

        with pytest.raises(Interrupted) as ei:
            simulate_system(s, callback=cb)
        assert isinstance(ei.value, KeyboardInterrupt)
        r = ei.value.result
        assert 100 < len(r) < 10001 and abs(r["time"][-1] - ei.value.time) < 1e-12
        np.testing.assert_allclose(np.diff(r["time"]), 0.01)

    calls = []

    def fake_bar(self, k, n, t, t1):
        calls.append(k)
        if len(calls) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(ProgressBar, "__call__", fake_bar)
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, d, "-o", out, "--progress")
    assert code == 130
    line = one_line_error(err)
    assert "interrupted at t = " in line and "(truncated)" in line
    r = read_csv(out)
    assert len(r) == calls[-1] + 1 and r["time"][-1] == pytest.approx(calls[-1] * 0.01)
    assert json.loads((tmp_path / "o.csv.json").read_text())["run"]["stopped"] == "interrupted"


@pytest.mark.parametrize("attempt", [1, 2])
def test_real_sigint_in_a_subprocess(tmp_path, fmus, attempt):
    """A real Ctrl-C: deferred to between FMU calls (a KeyboardInterrupt inside a pythonfmu
    FMU's Python code would make pythonfmu free the instance twice and crash the process)."""
    d = builder(stop=2000.0, step=0.001).write_dir(tmp_path / "d", files(fmus))
    out = tmp_path / "o.csv"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, "-m", "bilateral", "simulate", str(d), "-o", str(out), "--progress"],
                         stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
                         preexec_fn=default_stop_signals)  # not an ignored SIGINT inherited from a background run
    # wait for the progress bar: the run is under way
    buf = ""
    t_end = time.time() + 30
    while "%" not in buf and time.time() < t_end:
        buf += p.stderr.read(1)
    p.send_signal(signal.SIGINT)
    _, rest = p.communicate(timeout=30)
    err = buf + rest
    assert p.returncode == 130, err
    assert "interrupted at t = " in err and "(truncated)" in err
    r = read_csv(out)
    assert 1000 < len(r) < 2_000_001
    np.testing.assert_allclose(np.diff(r["time"]), 0.001, rtol=1e-6)
    np.testing.assert_allclose(r["gain.y"][1:], 2 * r["src.y"][1:])


def test_progress_bar_draws_on_stderr(tmp_path, fmus, capsys, monkeypatch):
    monkeypatch.setattr(ProgressBar, "DELAY", 0.0)
    d = builder(stop=20.0, step=0.01, guard=False).write_dir(tmp_path / "d", files(fmus))
    code, _, err = run(capsys, d, "--progress")
    assert code == 0 and "100.0%" in err and "[####" in err


@pytest.mark.parametrize("case", ["missing", "not-zip", "bad-xml", "bad-schema", "missing-fmu",
                                  "unknown-connector", "unknown-element", "bad-ssv", "invalid-ssv",
                                  "no-set", "no-step", "odd-steps", "type-mismatch", "step-disagree"])
def test_input_errors_are_one_line_and_exit_2(tmp_path, fmus, capsys, case):
    b = builder(guard=False)
    args = []
    expect = {
        "missing": "no such SSP archive or directory",
        "not-zip": "not an SSP archive",
        "bad-xml": "malformed XML",
        "bad-schema": "not a valid SSP 1.0 SSD",
        "missing-fmu": "FMU resources/Gain.fmu not found",
        "unknown-connector": "element 'gain' has no connector 'w' declared in the SSD",
        "unknown-element": "unknown element 'gian'",
        "bad-ssv": "p.ssv: malformed XML",
        "invalid-ssv": "p.ssv: not a valid SSP 1.0 parameter set",
        "no-set": "parameter set 'nope'",
        "no-step": "no step size",
        "odd-steps": "not a whole number of steps",
        "type-mismatch": "SSD type Integer but the FMU variable is Real",
        "step-disagree": "step sizes disagree",
    }[case]
    fm = files(fmus)
    extra = {}
    if case == "missing-fmu":
        del fm["resources/Gain.fmu"]
    if case == "unknown-connector":
        b.connect("src", "y", "gain", "w")
    if case == "unknown-element":
        b.connect("src", "y", "gian", "u")
    if case in ("bad-ssv", "invalid-ssv"):
        b.binding("gain", source="resources/p.ssv")
        extra["resources/p.ssv"] = ("<ssv:ParameterSet" if case == "bad-ssv" else
                                    ssv_xml([("k", R, 1.0)]).replace("value=", "val="))
    if case == "no-set":
        args = ["--parameter-set", "nope"]
    if case == "no-step":
        b.experiment(start=0.0, stop=1.0)
    if case == "odd-steps":
        args = ["--step", "0.3"]
    if case == "type-mismatch":
        b.components[1] = ("gain", "resources/Gain.fmu", [("u", "input", "Integer"), ("y", "output", R)])
    if case == "step-disagree":
        b.experiment(start=0.0, stop=1.0, step=0.1, osp_step=0.2)
    path = b.write_ssp(tmp_path / "s.ssp", fm, extra)
    if case == "missing":
        path = tmp_path / "nope.ssp"
    if case == "not-zip":
        path.write_text("hello")
    if case in ("bad-xml", "bad-schema"):
        xml = b.xml()
        xml = xml.replace("</ssd:System>", "</ssd:Sys>") if case == "bad-xml" else xml.replace(
            'name="root"', "")
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("SystemStructure.ssd", xml)
    code, _, err = run(capsys, path, *args)
    assert code == 2, err
    line = one_line_error(err)
    assert line.startswith("bilateral: error: ") and expect in line, line


def test_step_from_osp_annotation_and_info(tmp_path, fmus, capsys):
    b = builder(guard=False)
    b.experiment(start=0.0, stop=1.0, osp_step=0.25)
    d = b.write_dir(tmp_path / "d", files(fmus))
    with load_system(d) as s:
        assert s.step_size == 0.25 and "opensimulationplatform" in s.step_origin
        assert len(simulate_system(s)) == 5
    code, out, err = run(capsys, d, "--info")
    assert code == 0
    assert "gauss-seidel order: src -> gain" in out
    assert "connection src.y -> gain.u: 0 sample(s)" in out
    assert "start k = 2.0" in out


LOGGER_SCRIPT = r"""
import gc, sys
from ctypes import byref
from fmpy import extract, read_model_description, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)
from fmpy.logging import addLoggerProxy
from bilateral.cosim import load_system, simulate_system, FMUError

got = []
def other_logger(env, inst, status, cat, msg):   # another module's process-wide proxied logger
    got.append(msg.decode())
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(other_logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(cb))

ssp, guard = sys.argv[1], sys.argv[2]
for _ in range(3):
    with load_system(ssp) as s:
        try:
            simulate_system(s)
        except FMUError as e:
            assert "guard: refusing" in str(e), e
    gc.collect()
    md = read_model_description(guard)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(guard),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="other")
    fmu.instantiate(callbacks=cb, loggingOn=True)
    fmu.setReal([1], [0.0])                        # fail_at = 0: the first step logs and refuses
    fmu.setupExperiment(startTime=0.0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
    try:
        fmu.doStep(0.0, 0.1)
    except Exception:
        pass
    fmu.terminate(); fmu.freeInstance()
    gc.collect()
assert sum("guard: refusing" in m for m in got) == 3, got
print("ok")
"""


def test_fmu_logging_leaves_other_fmpy_loggers_alone(tmp_path, fmus):
    """A run must not re-point fmpy's global logger proxy at a logger it frees afterwards."""
    d = _guarded(tmp_path, fmus, "fail_at", 0.2)
    p = subprocess.run([sys.executable, "-c", LOGGER_SCRIPT, str(d), str(fmus["Guard"])],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "ok", (p.returncode, p.stderr[-1500:])


START_UP_PROBE = """
import sys
from bilateral.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:  # --help
    code = exc.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"dask", "distributed", "matplotlib", "control", "slycot",
                                                           "pandas", "scipy"} | {"numpy.ma"} & set(sys.modules))
print(code, " ".join(heavy) or "-")
"""


def test_help_and_a_one_step_simulate_import_none_of_the_heavy_packages(tmp_path, fmus):
    """Start-up: ``bilateral --help`` and a 1-step ``bilateral simulate`` (without output, with a CSV,
    with Parquet) leave dask, distributed, matplotlib, control, slycot, pandas, scipy and numpy.ma
    (10 ms) unimported (the modules after the run, in a fresh interpreter: not a timing test)."""
    ssp = builder().write_ssp(tmp_path / "s.ssp", files(fmus))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    for args in (["--help"], ["simulate", str(ssp), "--stop-time", "0.1"],
                 ["simulate", str(ssp), "--stop-time", "0.1", "-o", str(tmp_path / "o.csv")],
                 ["simulate", str(ssp), "--stop-time", "0.1", "-o", str(tmp_path / "o.parquet")]):
        r = subprocess.run([sys.executable, "-c", START_UP_PROBE, *args], capture_output=True, text=True,
                           env=env, timeout=120)
        assert r.stdout.splitlines()[-1] == "0 -", (args, r.stdout[-300:], r.stderr[-500:])
    assert len((tmp_path / "o.csv").read_text().splitlines()) == 3
