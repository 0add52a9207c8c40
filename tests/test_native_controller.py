"""The native BilateralController FMU (C) in a plain C host and through fmpy, against the pythonfmu
edition: the same modelDescription, the same numbers, the FMI discipline (bad input, calling
sequence, state, memory), tool checks."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from native_host import H, SANITIZE, WARNINGS, Fmu, init_lines, python_replay, replay_lines, \
    replay_results, run_host

fmpy = pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I")
OUTPUTS = ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I", "status")
N = 260  # samples of the recorded run (the step at 0.1 s, the disturbances from 0.2 s)

CASES = {
    "paper": {},
    "unilateral": {"structure": 2},
    "decentralised-sat": {"solve": 2, "switching": 2, "beta": 0.5},
    "dob-nopreview": {"observer": 2, "preview": False},
    "none-sgn-delay3": {"observer": 3, "switching": 3, "delay": 3, "encoder_delay": 1},
    "nmrl": {"predictor": 2},
    "robust": {"preset": 2},
    "robust-enc1-pole": {"preset": 2, "encoder_delay": 1, "robust_mismatch_pole": 0.5},
    "robust-noobs-h3": {"preset": 2, "robust_observer": False, "robust_horizon": 3, "beta": 2.0},
    "adaptive": {"preset": 3},
    "adaptive-enc1-beta": {"preset": 3, "encoder_delay": 1, "beta": 0.5},
}


@pytest.fixture(scope="module")
def pyfmu(built_fmus) -> Path:
    return built_fmus / "BilateralController.fmu"


@pytest.fixture(scope="module")
def cfmu_path(built_fmus) -> Path:
    return built_fmus / "native" / "BilateralController.fmu"


@pytest.fixture(scope="module")
def cfmu(cfmu_path, tmp_path_factory) -> Fmu:
    return Fmu.open(cfmu_path, tmp_path_factory.mktemp("ctrl"))


def recorded(noise: bool) -> list:
    """The controller's inputs in the project's closed loop (bilateral.build.crosscheck), optionally
    with seeded measurement noise added: one {input: value} per sample."""
    from bilateral.build.crosscheck import _controller_inputs

    cols = {k: np.array(v[:N], dtype=float) for k, v in _controller_inputs().items()}
    if noise:
        rng = np.random.default_rng(2023)
        for k in ("y_s", "y_I", "enc_s", "enc_I"):
            cols[k] = cols[k] + rng.normal(0.0, 2e-5, N)
    return [{k: float(cols[k][i]) for k in INPUTS} for i in range(N)]


# ----------------------------------------------------------------------------- modelDescription
def _tree(e) -> tuple:
    """An element as (tag, sorted attributes, text, children): attribute order carries no meaning."""
    return (e.tag, sorted(e.attrib.items()), (e.text or "").strip(), [_tree(c) for c in e])


def _canonical(xml: bytes) -> tuple:
    root = etree.fromstring(xml)
    for key in ("guid", "generationTool"):
        root.attrib.pop(key, None)
    cs = root.find("CoSimulation")
    for key in ("needsExecutionTool", "canNotUseMemoryManagementFunctions"):
        cs.attrib.pop(key, None)
    for sf in cs.findall("SourceFiles"):
        cs.remove(sf)
    return _tree(root)


def test_model_description_is_the_pythonfmu_editions(pyfmu, cfmu_path):
    with zipfile.ZipFile(pyfmu) as a, zipfile.ZipFile(cfmu_path) as b:
        pa, pb = a.read("modelDescription.xml"), b.read("modelDescription.xml")
    assert _canonical(pa) == _canonical(pb)
    cs = etree.fromstring(pb).find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    files = [f.get("name") for f in cs.find("SourceFiles")]
    assert "bl_core.c" in files and "bl_fmi2.c" in files  # the neutral core and its FMI 2.0 face
    assert "BilateralController.c" in files and "bilateral_controller.c" in files
    algorithm = Path(__file__).resolve().parents[1] / "native" / "models" / "controller"
    assert {p.name for p in algorithm.glob("*.c")} <= set(files)  # every C file of the algorithm's folder


def test_fmpy_validates_it(cfmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(cfmu_path)) == []


def test_fmu_manipulation_toolbox_checker_passes(cfmu_path):
    fmutool = Path(sys.executable).parent / "fmutool"
    proc = subprocess.run([str(fmutool), "-input", str(cfmu_path), "-check"], capture_output=True, text=True,
                          timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "seems to be compliant with FMI-2.0" in text and "No semantic error" in text, text


# ------------------------------------------------------------------------------ the C host
def test_host_has_no_python_in_its_process(c_host, cfmu):
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", "maps"])
    assert ans.results == ["loaded", "none"], ans.stdout
    assert ans.returncode == 0


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
@pytest.mark.parametrize("case", list(CASES))
def test_host_replay_equals_the_pythonfmu_edition(c_host, cfmu, pyfmu, case, noise):
    rows = recorded(noise)
    params = CASES[case]
    ans = run_host(c_host, replay_lines(cfmu, params, rows, OUTPUTS))
    assert ans.returncode == 0 and ans.allocs == 0, ans.stderr
    got = np.array(replay_results(ans, OUTPUTS, cfmu))
    ref = np.array(python_replay(pyfmu, params, rows, OUTPUTS))
    # the noisy replay is open loop (the recorded plant does not answer): the paper's controller may
    # diverge on it; both editions then stop at the same sample
    assert got.shape == ref.shape and len(ref) >= (N if case in ("paper", "robust") and not noise else 30)
    assert np.abs(ref[:, 0]).max() > 1e-3  # the loop does something
    assert np.array_equal(got, ref), np.abs(got - ref).max()


def test_host_closed_loop_of_its_own_equals_the_pythonfmu_edition(c_host, cfmu, pyfmu):
    """The host closes the loop itself (the printed plants, eq. 4, a 10-sample measurement delay);
    the same loop in Python around the pythonfmu FMU gives the same numbers."""
    from bilateral.control.plant import DETECTOR, SCAN_MIRROR
    from fmu_host import Instance

    steps, delay = 400, 10
    p = [SCAN_MIRROR.a[1], SCAN_MIRROR.a[2], SCAN_MIRROR.b[0], SCAN_MIRROR.b[1],
         DETECTOR.a[1], DETECTOR.a[2], DETECTOR.b[0], DETECTOR.b[1]]
    vrs = [cfmu.vr(n) for n in (*INPUTS, "u_s", "u_I")]
    lines = init_lines(cfmu, {}, {})
    lines.append(f"loop 0 {steps} {H!r} {' '.join(map(str, vrs))} {' '.join(repr(float(x)) for x in p)} {delay} 0")
    ans = run_host(c_host, lines)
    assert ans.results[-1] == "0", ans.stdout[-2000:]
    got = np.array(ans.rows)[:, 1:]

    ref = []
    y = [[0.0] * 3 for _ in range(2)]
    u = [[0.0] * 3 for _ in range(2)]
    hist = [[], []]
    with Instance(pyfmu) as m:
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        for k in range(steps + 1):
            for a in range(2):
                q = p[4 * a:4 * a + 4]
                if k > 0:
                    y[a][0] = -q[0] * y[a][1] - q[1] * y[a][2] + q[2] * u[a][1] + q[3] * u[a][2]
                hist[a].append(y[a][0])
            yr, yr_next = (1.0 if k >= 50 else 0.0), (1.0 if k + 1 >= 50 else 0.0)
            meas = [hist[a][k - delay] if k >= delay else 0.0 for a in range(2)]
            m.set(yr=yr, yr_next=yr_next, y_s=meas[0], y_I=meas[1], enc_s=y[0][0], enc_I=y[1][0])
            if k == 0:
                m.fmu.exitInitializationMode()
            else:
                m.time = (k - 1) * H
                assert m.step(H) == 0
            out = m.get("u_s", "u_I")
            ref.append([y[0][0], y[1][0], *out])
            for a in range(2):
                y[a][2], y[a][1] = y[a][1], y[a][0]
                u[a][2], u[a][1] = u[a][1], out[a]
    ref = np.array(ref)
    assert np.abs(ref[:, 0]).max() > 0.5  # the motors follow the step
    assert np.array_equal(got, ref), np.abs(got - ref).max()


def test_instances_in_parallel_threads_are_independent(c_host, cfmu):
    """Four instances, each in its own thread running the host's closed loop, end where one instance
    alone ends (no shared state)."""
    from bilateral.control.plant import DETECTOR, SCAN_MIRROR

    p = [SCAN_MIRROR.a[1], SCAN_MIRROR.a[2], SCAN_MIRROR.b[0], SCAN_MIRROR.b[1],
         DETECTOR.a[1], DETECTOR.a[2], DETECTOR.b[0], DETECTOR.b[1]]
    vrs = " ".join(str(cfmu.vr(n)) for n in (*INPUTS, "u_s", "u_I"))
    coeffs = " ".join(repr(float(x)) for x in p)
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"threads 0 1 300 {H!r} {vrs} {coeffs} 10 {cfmu.guid} {cfmu.uri}",
                            f"threads 0 4 300 {H!r} {vrs} {coeffs} 10 {cfmu.guid} {cfmu.uri}"])
    alone, *parallel = ans.results[1:]
    assert alone.startswith("0 ") and float(alone.split()[1]) != 0.0, ans.results
    assert parallel == [alone] * 4, ans.results
    assert ans.allocs == 0


def test_state_get_set_serialize_is_exact(c_host, cfmu):
    rows = recorded(True)
    outs = " ".join(str(cfmu.vr(n)) for n in OUTPUTS[:-1])
    lines = init_lines(cfmu, {}, rows[0]) + ["exit 0"]
    t = 0.0
    times = []
    for row in rows[1:200]:
        lines += [cfmu.set_line(0, k, v) for k, v in row.items()] + [f"step 0 {t!r} {H!r}"]
        times.append(t)
        t += H
    lines += ["save 0 1", "roundtrip 0 1"]
    tail = []
    t1 = t
    for row in rows[200:240]:
        tail += [cfmu.set_line(0, k, v) for k, v in row.items()] + [f"step 0 {t1!r} {H!r}", f"getr 0 {outs}"]
        t1 += H
    lines += tail + ["restore 0 1"] + tail + ["free 0"]
    ans = run_host(c_host, lines)
    gets = [r for r in ans.results if r.startswith("0 ") and len(r.split()) == len(OUTPUTS)]
    assert len(gets) == 80
    assert gets[:40] == gets[40:]
    assert ans.allocs == 0 and ans.returncode == 0


# ------------------------------------------------------------------------------ bad input
def _expect(ans, status, text=None):
    assert ans.returncode == 0, ans.stderr
    assert ans.results[-1].split()[0] == str(status), (ans.results, ans.logs)
    if text:
        assert any(text in m for _, _, m in ans.logs), (text, ans.logs)


@pytest.fixture(scope="module")
def odd_folder(cfmu, tmp_path_factory) -> Path:
    """A copy of the resources in a folder whose name needs percent-encoding."""
    folder = tmp_path_factory.mktemp("uri") / "r\u00e9s dir #1"
    shutil.copytree(cfmu.unzipdir / "resources", folder)
    return folder


def test_every_legal_file_uri_is_accepted(c_host, cfmu, odd_folder):
    res = str(cfmu.unzipdir / "resources")
    for uri in (cfmu.uri, "file:" + res, "file://localhost" + res, "file:///" + res.lstrip("/") + "/",
                odd_folder.as_uri()):
        ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {uri} 0", "free 0"])
        assert ans.results == ["loaded", "instance", "freed"], (uri, ans.logs)
        assert ans.allocs == 0


@pytest.mark.parametrize("uri, why", [
    ("EMPTY", "fmuResourceLocation is empty"),
    ("NULL", "fmuResourceLocation is NULL"),
    ("http://example.org/r", "is not a file: URI"),
    ("file://otherhost/tmp", "only a local file: URI"),
    ("file:relative/path", "has no absolute path"),
    ("file:///no/such/folder/resources", "does not exist"),
    ("file:///tmp/%zz", "bad percent-encoding"),
])
def test_an_unusable_resource_location_is_refused(c_host, cfmu, uri, why):
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {uri} 0"])
    assert ans.results == ["loaded", "NULL"] and ans.returncode == 0
    assert any(why in m and s == 3 for s, _, m in ans.logs), ans.logs


def test_wrong_guid_and_missing_callbacks_are_refused(c_host, cfmu):
    for guid in ("{00000000-0000-0000-0000-000000000000}", "NULL"):
        ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {guid} {cfmu.uri} 0"])
        assert ans.results[-1] == "NULL" and any("GUID" in m for _, _, m in ans.logs)
    for kind, logged in (("nocallbacks", False), ("nologger", False), ("noalloc", True)):
        ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 0 {kind}"])
        assert ans.results[-1] == "NULL" and ans.returncode == 0
        assert bool(ans.logs) == logged
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 EMPTY {cfmu.guid} {cfmu.uri} 0"])
    assert ans.results[-1] == "NULL"


SEQUENCES = [
    (["step 0 0.0 0.002"], 3, "doStep is not allowed in mode instantiated"),
    (["exit 0"], 3, "exitInitializationMode is not allowed in mode instantiated"),
    (["enter 0", "enter 0"], 3, "enterInitializationMode is not allowed in mode initializationMode"),
    (["enter 0", "setup 0 0.0"], 3, "setupExperiment is not allowed"),
    (["getr 0 6"], 3, "getReal is not allowed in mode instantiated"),
    (["terminate 0"], 3, "terminate is not allowed"),
    (["enter 0", "exit 0", "terminate 0", "step 0 0.0 0.002"], 3, "doStep is not allowed in mode terminated"),
    (["enter 0", "exit 0", "step 0 0.0 0.001", "step 0 0.0 0.002"], 3, "doStep is not allowed in mode stepFailed"),
    (["enter 0", "exit 0", "reset 0", "enter 0", "exit 0", "step 0 0.0 0.002"], 0, None),
]


@pytest.mark.parametrize("calls, status, text", SEQUENCES)
def test_calling_sequence_is_checked(c_host, cfmu, calls, status, text):
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 0", "setup 0 0.0",
                            *calls])
    _expect(ans, status, text)


def _in_run(cfmu, *lines, params=None, at_init=()):
    return [*init_lines(cfmu, params or {}, {}), *at_init, "exit 0", "step 0 0.0 0.002", *lines]


BAD = [  # (lines after a first step, or at initialization), status, message (the pythonfmu edition's)
    (dict(lines=["setr 0 {y_s} nan"]), 3, "y_s = nan refused: NaN is not a valid value"),
    (dict(lines=["setr 0 {enc_I} -inf"]), 3, "enc_I = -inf refused: -inf is not finite"),
    (dict(lines=["step 0 0.002 0.001"]), 2,
     "refused: communication step 0.001 s differs from the fixed sample period dt = 0.002 s"),
    (dict(lines=["step 0 0.002 0.0"]), 3, "communication step size 0.0 must be > 0"),
    (dict(lines=["step 0 0.5 0.002"]), 3, "communication point 0.5 does not match the FMU time 0.002"),
    (dict(at_init=["setr 0 {k1_s} 0.0"]), 3, "k1_s = 0.0 refused: must be > 0.0"),
    (dict(at_init=["setr 0 {rho_I} 1.0"]), 3, "rho_I = 1.0 refused: must be < 1.0"),
    (dict(at_init=["seti 0 {preset} 4"]), 3, "preset = 4 refused: must be <= 3"),
    (dict(at_init=["seti 0 {delay} -1"]), 3, "delay = -1 refused: must be >= 0"),
    (dict(lines=["seti 0 {delay} 5"]), 3,
     "delay = 5 refused: delay is a fixed parameter; it cannot be changed after initialization (it stays 10)"),
    (dict(lines=["setr 0 {u_s} 1.0"]), 3, "u_s = 1.0 refused: it is an output and cannot be set"),
    (dict(lines=["geti 0 {u_s}"]), 3, "getInteger: value reference"),
    (dict(lines=["setr 0 {status} 1.0"]), 3, "is not a Real variable"),
    (dict(lines=["getr 0 99999"]), 3, "value reference 99999 is not a Real variable"),
    (dict(at_init=["setr 0 {dt} -0.002"]), 3, "dt = -0.002 refused: must be > 0.0"),
    (dict(lines=["setr 0 {divergence_bound} 1e-9"]), 3, "divergence_bound is a fixed parameter"),
]


@pytest.mark.parametrize("spec, status, text", BAD, ids=[b[2][:40] for b in BAD])
def test_bad_input_is_refused_with_the_reason(c_host, cfmu, spec, status, text):
    vr = {n: v.valueReference for n, v in cfmu.vars.items()}
    lines = [s.format(**vr) for s in spec.get("lines", [])]
    at_init = [s.format(**vr) for s in spec.get("at_init", [])]
    ans = run_host(c_host, _in_run(cfmu, *lines, at_init=at_init) if lines else
                   [*init_lines(cfmu, {}, {}), *at_init])
    _expect(ans, status, text)
    assert all(s >= 2 for s, _, m in ans.logs), ans.logs  # logging off: only the refusals arrive


def test_refusals_read_as_the_pythonfmu_editions(pyfmu):
    """The table's messages are the pythonfmu edition's, word for word (where it gives one)."""
    from fmu_host import Instance

    with Instance(pyfmu) as m:
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        m.set(k1_s=0.0, rho_I=1.0, preset=4, delay=-1, dt=-0.002)
        text = m.text()
    for _, _, msg in BAD[5:9] + BAD[14:15]:
        assert msg in text, (msg, text)
    with Instance(pyfmu) as m:
        m.initialize()
        m.set(y_s=float("nan"), enc_I=float("-inf"), delay=5, u_s=1.0)
        text = m.text()
    for _, _, msg in BAD[0:2] + BAD[9:11]:
        assert msg in text, (msg, text)
    with Instance(pyfmu) as m:
        m.initialize()
        assert m.step(H) == 0 and m.step(0.001) != 0
        assert BAD[2][2] in m.text(), m.text()


def test_refused_values_are_not_stored_and_the_run_goes_on(c_host, cfmu):
    vr = cfmu.vr("y_s")
    ans = run_host(c_host, _in_run(cfmu, f"setr 0 {vr} 0.25", f"setr 0 {vr} nan", f"getr 0 {vr}",
                                   "step 0 0.002 0.002"))
    assert ans.results[-2:] == ["0 0.25", "0"], ans.results


def test_parameter_combination_is_refused_at_initialization(c_host, cfmu, pyfmu):
    """A rule across parameters (the algorithm's): fmi2Error at exitInitializationMode, the reason
    as the pythonfmu edition words it."""
    from fmu_host import Instance

    params = {"preset": 2, "robust_horizon": 1, "beta": 1.0}  # horizon 1 needs beta = 0
    ans = run_host(c_host, init_lines(cfmu, params, {}) + ["exit 0", "step 0 0.0 0.002"])
    assert ans.results[-2:] == ["3", "3"], ans.results
    native = [m for s, _, m in ans.logs if "model setup refused the parameters" in m]
    assert native, ans.logs
    with Instance(pyfmu) as m:
        m.initialize(**params)
        text = m.text()
    reason = native[0].split("model setup refused the parameters: ", 1)[1]
    assert reason in text, (reason, text)


def test_host_runs_the_adaptive_bench_as_the_pythonfmu_edition(c_host, cfmu, pyfmu):
    """preset = 3 on 2 s of the adaptive bench's recorded inputs (noise 0.01: the tracker locks, the
    gate opens), through the plain C host and through fmpy on the pythonfmu FMU: every output equal."""
    from bilateral.sim import bench

    b = bench.Bench(noise=0.01, duration=2.0)
    tr = bench.run("adaptive", b)
    rows = [{"yr": float(tr.yr[k]), "yr_next": float(b.reference.value((k + 1) * H)),
             "y_s": float(tr.y_meas[k, 0]), "y_I": float(tr.y_meas[k, 1]),
             "enc_s": float(tr.enc[k, 0]), "enc_I": float(tr.enc[k, 1])} for k in range(len(tr.t))]
    ans = run_host(c_host, replay_lines(cfmu, {"preset": 3}, rows, OUTPUTS))
    assert ans.returncode == 0 and ans.allocs == 0, ans.stderr
    got = np.array(replay_results(ans, OUTPUTS, cfmu))
    ref = np.array(python_replay(pyfmu, {"preset": 3}, rows, OUTPUTS))
    assert got.shape == ref.shape == (len(rows), len(OUTPUTS))
    assert np.array_equal(got, ref), np.abs(got - ref).max()


def test_adaptive_preset_ignores_the_paper_presets_parameters(c_host, cfmu, pyfmu):
    from fmu_host import Instance

    params = {"preset": 3, "k1_s": 3.5}
    ans = run_host(c_host, init_lines(cfmu, params, {}) + ["exit 0", "step 0 0.0 0.002"])
    assert ans.results[-2:] == ["0", "0"], (ans.results, ans.logs)
    warn = [m for s, _, m in ans.logs if s == 1]
    assert warn == ["ignored in the adaptive preset (parameters of the other preset): k1_s = 3.5"], ans.logs
    with Instance(pyfmu) as m:
        m.initialize(**params)
        assert warn[0] in m.text()


def test_divergence_sets_status_and_discards(c_host, cfmu):
    vr = {n: v.valueReference for n, v in cfmu.vars.items()}
    lines = init_lines(cfmu, {"divergence_bound": 1e-6}, {}) + ["exit 0", "step 0 0.0 0.002"]
    lines += [f"setr 0 {vr['yr']} 1.0", f"setr 0 {vr['yr_next']} 1.0", "step 0 0.002 0.002",
              f"geti 0 {vr['status']}", "step 0 0.004 0.002"]
    ans = run_host(c_host, lines)
    assert ans.results[-3:] == ["2", "0 1", "3"], ans.results
    assert any("controller diverged at t = " in m and s == 2 for s, _, m in ans.logs), ans.logs


def test_ignored_parameters_warn_as_the_pythonfmu_edition(c_host, cfmu, pyfmu):
    from fmu_host import Instance

    params = {"preset": 2, "k1_s": 3.5, "observer": 2}
    ans = run_host(c_host, init_lines(cfmu, params, {}) + ["exit 0"])
    warn = [m for s, _, m in ans.logs if s == 1]
    assert warn == ["ignored in the robust preset (parameters of the other preset): observer = 2, k1_s = 3.5"]
    # the adaptive preset's own parameters are ignored by the robust preset too
    ans = run_host(c_host, init_lines(cfmu, {"preset": 2, "adaptive_rho": 0.8}, {}) + ["exit 0"])
    assert [m for s, _, m in ans.logs if s == 1] == [
        "ignored in the robust preset (parameters of the other preset): adaptive_rho = 0.8"], ans.logs
    with Instance(pyfmu) as m:
        m.initialize(**params)
        assert warn[0] in m.text()


def test_debug_messages_only_when_logging_is_on(c_host, cfmu):
    on = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 1", "setup 0 0.0",
                           "enter 0", "exit 0"])
    assert any(s == 0 for s, _, _ in on.logs)
    off = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 0", "setup 0 0.0",
                            "enter 0", "exit 0", "step 0 0.0 0.001"])
    assert not any(s == 0 for s, _, _ in off.logs) and any(s == 2 for s, _, _ in off.logs)
    later = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 0", "debug 0 1 logAll",
                              "setup 0 0.0", "enter 0", "exit 0"])
    assert any(s == 0 and "exitInitializationMode" in m for s, _, m in later.logs)
    bad = run_host(c_host, [f"load 0 {cfmu.binary}", f"inst 0 c {cfmu.guid} {cfmu.uri} 1", "debug 0 1 nonsense"])
    _expect(bad, 3, "unknown log category 'nonsense'")


# ------------------------------------------------------------------------- memory, processes
def test_thousand_instantiate_free_cycles_keep_memory_flat(c_host, cfmu):
    ans = run_host(c_host, [f"load 0 {cfmu.binary}", f"cycles 0 1000 {cfmu.guid} {cfmu.uri}"])
    before, after = map(int, ans.results[-1].split())
    assert after - before < 256, (before, after)  # kB, after the allocator's warm-up
    assert ans.allocs == 0


def test_twenty_host_processes_exit_normally(c_host, cfmu):
    rows = recorded(False)[:60]
    lines = replay_lines(cfmu, {}, rows, ("u_s", "u_I"))
    with_bad = lines[:-2] + ["setr 0 2 nan", "step 0 1.0 0.002", "terminate 0", "free 0"]
    import os
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write("\n".join(with_bad) + "\n")
    try:
        procs = [subprocess.Popen([str(c_host), f.name], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for _ in range(20)]
        results = [(p.wait(timeout=120), p.communicate()) for p in procs]
    finally:
        os.unlink(f.name)
    assert [rc for rc, _ in results] == [0] * 20, [err for _, (_, err) in results][:2]
    assert all("allocs 0" in out for _, (out, _) in results)


def test_host_runs_clean_under_address_and_undefined_sanitizers(cfmu, asan_host, tmp_path):
    """The FMU's own sources/ and the host, both built with -fsanitize=address,undefined: the
    bad-input table, a state round trip and a replay, no report."""
    so = tmp_path / "BilateralController.so"
    src = cfmu.unzipdir / "sources"
    subprocess.run(["cc", "-std=c99", "-O1", "-g", "-fPIC", "-shared", *WARNINGS, *SANITIZE, "-ffp-contract=off",
                    "-I", str(src), *map(str, sorted(src.glob("*.c"))), "-o", str(so), "-lm"],
                   check=True, capture_output=True, text=True)
    host = asan_host
    fmu = Fmu(cfmu.path, cfmu.unzipdir, so, cfmu.guid, cfmu.uri, cfmu.vars)
    vr = {n: v.valueReference for n, v in fmu.vars.items()}
    lines = replay_lines(fmu, {"preset": 2}, recorded(True)[:80], ("u_s", "u_I", "status"))
    for spec, _, _ in BAD:
        lines += [*init_lines(fmu, {}, {}), *[s.format(**vr) for s in spec.get("at_init", [])], "exit 0",
                  "step 0 0.0 0.002", *[s.format(**vr) for s in spec.get("lines", [])], "save 0 0", "roundtrip 0 0",
                  "restore 0 0", "free 0"]
    for uri in ("EMPTY", "file:///tmp/%zz", "file://localhost" + str(cfmu.unzipdir / "resources")):
        lines += [f"inst 0 c {fmu.guid} {uri} 0", "free 0"]
    lines += [f"cycles 0 50 {fmu.guid} {fmu.uri}"]
    ans = run_host(host, lines, env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
                                     "UBSAN_OPTIONS": "print_stacktrace=1"}, timeout=300)
    assert ans.returncode == 0, ans.stderr[-3000:]
    assert "runtime error" not in ans.stderr and "AddressSanitizer" not in ans.stderr, ans.stderr[-3000:]
    assert ans.allocs == 0


# ------------------------------------------------------------------------------- fmpy
def test_fmpy_runs_it_bit_for_bit_with_the_pythonfmu_edition(cfmu_path, pyfmu):
    rows = recorded(True)[:150]
    for params in ({}, {"preset": 2}, {"preset": 3}):
        a = python_replay(cfmu_path, params, rows, OUTPUTS)
        b = python_replay(pyfmu, params, rows, OUTPUTS)
        assert a == b


def test_fmpy_simulate_cli_with_the_cross_check_inputs(cfmu_path, built_fmus, tmp_path):
    """``fmpy simulate`` on the native FMU with the pythonfmu edition's cross-check input file
    gives its reference result."""
    from bilateral.build import crosscheck

    ins, outs = crosscheck.cases()["BilateralController"]
    inputs = crosscheck._sampled_inputs(ins)
    from fmpy.util import read_csv, write_csv

    write_csv(tmp_path / "in.csv", inputs)
    fmpy_cli = Path(sys.executable).parent / "fmpy"
    out = tmp_path / "out.csv"
    proc = subprocess.run([str(fmpy_cli), "simulate", str(cfmu_path), "--input-file", str(tmp_path / "in.csv"),
                           "--output-interval", repr(crosscheck.STEP), "--stop-time", repr(crosscheck.STOP),
                           "--output-variables", *outs, "--output-file", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = read_csv(out)
    ref = crosscheck.simulate(built_fmus / "BilateralController.fmu", "BilateralController", inputs)
    assert len(got) == len(ref)
    for n in outs:
        assert np.abs(got[n] - ref[n]).max() <= 1e-12 * max(1.0, np.abs(ref[n]).max()), n


def test_fmpy_compile_builds_it_from_its_sources(cfmu_path, c_host, tmp_path):
    """The FMU's sources/ alone build a working binary (``fmpy compile``: cmake + cc, all warnings
    as errors)."""
    copy = tmp_path / "BilateralController.fmu"
    with zipfile.ZipFile(cfmu_path) as zin, zipfile.ZipFile(copy, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item))
    proc = subprocess.run([str(Path(sys.executable).parent / "fmpy"), "compile", "--all-warnings",
                           "--warning-as-error", str(copy)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    fmu = Fmu.open(copy, tmp_path / "x")
    rows = recorded(False)[:120]
    ans = run_host(c_host, replay_lines(fmu, {}, rows, ("u_s", "u_I")))
    ref = python_replay(cfmu_path, {}, rows, ("u_s", "u_I"))
    assert replay_results(ans, ("u_s", "u_I"), fmu) == ref
