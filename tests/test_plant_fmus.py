"""The plant FMUs (MotorPlant, TransportDelay, SignalSource) through fmpy.

The FMUs are built once per module into a temporary folder with build_fmu.py.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bilateral.build import python_edition  # noqa: E402
from fmu_host import Instance  # noqa: E402


NAMES = ("MotorPlant", "TransportDelay", "SignalSource")
H = 0.002


PLANT_SPECS = [s for s in python_edition.FMUS if s.script.startswith("plants/")]


def build_plants(out):
    """Only the plant FMUs (other entries of bilateral.build.python_edition.FMUS are tested by their owners)."""
    return [python_edition.build_one(spec, out, verbose=False) for spec in PLANT_SPECS]


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    build_plants(out)
    return out


def fmu(dist, name):
    return str(dist / f"{name}.fmu")


# ----------------------------------------------------------------- validity
@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problem(dist, name):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu(dist, name)) == []


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_complete(dist, name):
    from lxml import etree

    with zipfile.ZipFile(fmu(dist, name)) as zf:
        root = etree.fromstring(zf.read("modelDescription.xml"))
        names = zf.namelist()
    assert "generationDateAndTime" not in root.attrib
    assert root.get("guid").startswith("{")
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true" and cs.get("canSerializeFMUstate") == "true"
    svs = root.findall("ModelVariables/ScalarVariable")
    assert all(sv.get("description") for sv in svs)
    outputs = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"]
    unknowns = root.findall("ModelStructure/Outputs/Unknown")
    assert [int(u.get("index")) for u in unknowns] == outputs
    assert all(u.get("dependencies") == "" for u in unknowns)  # no direct feedthrough anywhere
    assert [int(u.get("index")) for u in root.findall("ModelStructure/InitialUnknowns/Unknown")] == outputs
    units = {u.get("name") for u in root.findall("UnitDefinitions/Unit")}
    used = {t.get("unit") for sv in svs for t in sv if t.get("unit")}
    assert used <= units
    assert "resources/bilateral/__init__.py" in names and "resources/bilateral_fmu_boot.py" in names
    assert not any("__pycache__" in n for n in names)
    with zipfile.ZipFile(fmu(dist, name)) as zf:
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in zf.infolist())


def test_motor_declares_units_ranges_and_enumeration(dist):
    md = fmpy.read_model_description(fmu(dist, "MotorPlant"))
    v = {x.name: x for x in md.modelVariables}
    # u, d: normalised torque (K is in rad/s per unit torque), dimensionless
    assert v["theta"].unit == "rad" and v["omega"].unit == "rad/s" and v["u"].unit == "1" == v["d"].unit
    assert v["tau"].unit == "s" and float(v["tau"].min) == 0.0
    # an Enumeration is written as an Integer with min/max and its items in the description
    # (libcosim drops Enumeration variables; bilateral.build.modeldesc.xml_type)
    assert (v["model"].type, int(v["model"].min), int(v["model"].max)) == ("Integer", 1, 2)
    assert "1 = continuous" in v["model"].description and "2 = printed-discrete" in v["model"].description


@pytest.mark.slow
def test_rebuild_is_byte_identical(tmp_path):
    # two builds back to back (the sources must not change in between)
    first = build_plants(tmp_path / "a")
    second = build_plants(tmp_path / "b")
    assert [p.name for p in first] == [f"{n}.fmu" for n in NAMES]
    for a, b in zip(first, second):
        assert a.read_bytes() == b.read_bytes(), a.name


# --------------------------------------------------------------- standalone
@pytest.mark.parametrize("name", NAMES)
def test_simulate_standalone_with_defaults(dist, name):
    res = fmpy.simulate_fmu(fmu(dist, name), stop_time=0.1, output_interval=H)
    assert len(res) == 51
    assert np.allclose(np.diff(res["time"]), H)
    for col in res.dtype.names:
        assert np.all(np.isfinite(res[col])), col


# ------------------------------------------------------------------- motor
def _drive(m, n, seed=3, h=H):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n)
    d = 0.1 * np.sin(5 * np.pi * np.arange(n) * h)
    theta = [m.get("theta")[0]]
    for k in range(n):
        m.set(u=float(u[k]), d=float(d[k]))
        assert m.step(h) == 0, m.text()
        theta.append(m.get("theta")[0])
    return u, d, np.array(theta)


def test_printed_discrete_equals_difference_equation(dist):
    a1, a2, b0, b1 = -1.607, 0.6065, 0.2983, 0.2526
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize(model=2)
        u, d, y = _drive(m, 300)
    v = u + d
    ref = np.zeros(301)
    y_prev, v_prev = 0.0, 0.0
    for k in range(300):
        ref[k + 1] = -a1 * ref[k] - a2 * y_prev + b0 * v[k] + b1 * v_prev
        y_prev, v_prev = ref[k], v[k]
    assert np.array_equal(y, ref)


@pytest.mark.parametrize("h", [0.002, 0.0005])
def test_continuous_equals_zoh_discretisation(dist, h):
    from scipy.signal import cont2discrete

    K, tau = 700.0, 0.004
    A = np.array([[0.0, 1.0], [0.0, -1.0 / tau]])
    B = np.array([[0.0], [K / tau]])
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), h, method="zoh")
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize()
        u, d, theta = _drive(m, 400, h=h)
    x = np.zeros(2)
    ref = [0.0]
    for vk in u + d:
        x = Ad @ x + Bd[:, 0] * vk
        ref.append(x[0])
    ref = np.array(ref)
    assert np.max(np.abs(theta - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_outputs_are_state_at_t_no_feedthrough(dist):
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize(theta0=0.5, omega0=0.0, meas_noise_std=0.0)
        before = m.get("theta", "omega", "theta_enc", "theta_meas")
        m.set(u=100.0)
        assert m.get("theta", "omega", "theta_enc", "theta_meas") == before == [0.5, 0.0, 0.5, 0.5]


def test_two_motor_instances_keep_independent_state(dist):
    a = Instance(fmu(dist, "MotorPlant"))
    b = Instance(fmu(dist, "MotorPlant"))
    try:
        a.initialize(meas_noise_seed=7)
        b.initialize(meas_noise_seed=7)
        for k in range(50):
            a.set(u=1.0)
            assert a.step(H) == 0
            if k % 2:
                b.set(u=-1.0)
                assert b.step(H) == 0
        ta, tb = a.get("theta")[0], b.get("theta")[0]
        assert ta > 0 > tb
        # b alone, from scratch, gives the same: a did not disturb it
        with Instance(fmu(dist, "MotorPlant")) as c:
            c.initialize(meas_noise_seed=7)
            for _ in range(25):
                c.set(u=-1.0)
                c.step(H)
            assert c.get("theta", "theta_meas") == b.get("theta", "theta_meas")
    finally:
        a.free()
        b.free()


# ------------------------------------------------------------------- state
STATE_CASES = {
    "MotorPlant": dict(init=dict(enc_noise_std=0.001, meas_noise_std=0.01, coulomb=0.5, imbalance=0.3),
                       inputs=("u", "d"), outputs=("theta", "omega", "theta_enc", "theta_meas")),
    "TransportDelay": dict(init=dict(D=0.02, initial=0.25), inputs=("u",), outputs=("y",)),
    "SignalSource": dict(init=dict(kind=3, amplitude=2.0, frequency=5.0), inputs=(), outputs=("y", "y_next")),
}


def _run(m, case, k0, k1):
    rows = []
    for k in range(k0, k1):
        m.set(**{name: math.sin(0.1 * k + i) for i, name in enumerate(case["inputs"])})
        assert m.step(H) == 0, m.text()
        rows.append(m.get(*case["outputs"]))
    return rows


@pytest.mark.parametrize("name", NAMES)
def test_get_set_fmu_state_restores_everything(dist, name):
    case = STATE_CASES[name]
    with Instance(fmu(dist, name)) as m:
        m.initialize(**case["init"])
        _run(m, case, 0, 20)
        state = m.fmu.getFMUstate()
        t1 = m.time
        first = _run(m, case, 20, 60)
        m.fmu.setFMUstate(state)
        m.time = t1
        again = _run(m, case, 20, 60)
        m.fmu.freeFMUstate(state)
    assert first == again  # bitwise: floats compared exactly, noise included


@pytest.mark.parametrize("name", NAMES)
def test_serialized_state_restores_in_another_instance(dist, name):
    case = STATE_CASES[name]
    with Instance(fmu(dist, name)) as m:
        m.initialize(**case["init"])
        _run(m, case, 0, 15)
        state = m.fmu.getFMUstate()
        blob = m.fmu.serializeFMUstate(state)
        m.fmu.freeFMUstate(state)
        t1 = m.time
        first = _run(m, case, 15, 50)
    with Instance(fmu(dist, name)) as other:  # never initialized: the state brings everything
        st = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(st)
        other.fmu.freeFMUstate(st)
        other.time = t1
        again = _run(other, case, 15, 50)
    assert first == again


# --------------------------------------------------------------- refusals
@pytest.mark.parametrize("name,var", [("MotorPlant", "u"), ("MotorPlant", "d"), ("TransportDelay", "u")])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_refused_with_its_name(dist, name, var, bad):
    with Instance(fmu(dist, name)) as m:
        m.initialize()
        assert m.step(H) == 0
        before = m.get(var)
        m.set(**{var: bad})
        assert m.get(var) == before  # not taken
        assert m.step(H) == 2  # fmi2Discard
        errors = [t for s, c, t in m.messages if s == 3]
        assert any(t.startswith(f"{var} = ") and "refused" in t for t in errors), m.text()
        assert any("doStep" in t and f"{var} = " in t for t in errors), m.text()


@pytest.mark.parametrize("name,params,reason", [
    ("MotorPlant", dict(K=0.0), "K = 0.0 refused: must be > 0.0"),
    ("MotorPlant", dict(K=-700.0), "K = -700.0 refused: must be > 0.0"),
    ("MotorPlant", dict(tau=0.0), "tau = 0.0 refused: must be > 0.0"),
    ("MotorPlant", dict(tau=-1e-3), "tau = -0.001 refused: must be > 0.0"),
    ("MotorPlant", dict(enc_noise_std=-1.0), "enc_noise_std = -1.0 refused: must be >= 0.0"),
    ("TransportDelay", dict(D=-0.002), "D = -0.002 refused: must be > 0.0"),
    ("TransportDelay", dict(D=0.0), "D = 0.0 refused: must be > 0.0"),  # the declared (exclusive) minimum
    ("TransportDelay", dict(D=0.005), "D = 0.005 s is not a whole number of communication steps"),
    ("SignalSource", dict(frequency=-1.0), "frequency = -1.0 refused: must be >= 0.0"),
])
def test_out_of_range_parameter_is_refused_with_the_reason(dist, name, params, reason):
    with Instance(fmu(dist, name)) as m:
        m.initialize(**params)
        assert m.step(H) == 2
        assert any(reason in t and s == 3 for s, c, t in m.messages), m.text()
        assert m.step(H) == 2  # and it stays refused


def test_fixed_parameter_set_after_initialization_is_refused(dist):
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize()
        assert m.step(H) == 0
        m.set(K=1.0)
        assert m.get("K") == [700.0]
        assert m.step(H) == 2
        assert any("K is a fixed parameter" in t for s, c, t in m.messages), m.text()


def test_tunable_parameter_set_after_initialization_is_applied(dist):
    with Instance(fmu(dist, "SignalSource")) as m:
        m.initialize(kind=1, offset=1.0)
        assert m.step(H) == 0 and m.get("y") == [1.0]
        m.set(offset=2.0)
        assert m.step(H) == 0 and m.get("y") == [2.0]


def test_wrong_step_is_refused(dist):
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize(model=2)
        assert m.step(0.001) == 2
        assert any("differs from the fixed sample period dt = 0.002 s" in t for s, c, t in m.messages)
    with Instance(fmu(dist, "TransportDelay")) as m:
        m.initialize()
        assert m.step(H) == 0
        assert m.step(2 * H) == 2
        assert any("differs from the first step" in t for s, c, t in m.messages)
    with Instance(fmu(dist, "MotorPlant")) as m:  # continuous mode takes any step
        m.initialize()
        assert m.step(0.001) == 0 and m.step(0.003) == 0


def test_messages_are_silent_without_logging_but_refusal_still_happens(dist):
    m = Instance(fmu(dist, "MotorPlant"), logging=False)
    try:
        m.initialize(K=-1.0)
        assert m.step(H) == 2
        assert m.messages == []  # pythonfmu drops messages when logging is off
    finally:
        m.free()


# ------------------------------------------------------------- no crash
CRASH_SCRIPT = textwrap.dedent("""
    import gc, math, sys
    dist, case = sys.argv[1], sys.argv[2]
    sys.path.insert(0, sys.argv[3])  # the test host, tests/fmu_host.py
    from fmu_host import Instance
    H = 0.002

    def seq():
        if case == "nan_input":
            m = Instance(dist + "/MotorPlant.fmu"); m.initialize(); m.set(u=math.nan)
        elif case == "inf_input":
            m = Instance(dist + "/TransportDelay.fmu"); m.initialize(); m.set(u=math.inf)
        elif case == "bad_parameter":
            m = Instance(dist + "/MotorPlant.fmu"); m.initialize(K=0.0, tau=-1.0)
        elif case == "bad_delay":
            m = Instance(dist + "/TransportDelay.fmu"); m.initialize(D=0.003)
        elif case == "fixed_after_init":
            m = Instance(dist + "/MotorPlant.fmu"); m.initialize(); m.step(H); m.set(tau=0.01)
        elif case == "wrong_step":
            m = Instance(dist + "/MotorPlant.fmu"); m.initialize(model=2); m.step(H); m.step(0.003)
        elif case == "bad_state":
            m = Instance(dist + "/SignalSource.fmu"); m.initialize()
            st = m.fmu.deSerializeFMUstate(b"not json")
            m.fmu.setFMUstate(st); m.fmu.freeFMUstate(st)
            m.fmu.getReal([99])  # unknown value reference
        status = m.step(H)
        assert status == 2, (case, status, m.text())
        try:
            m.fmu.terminate()
        except Exception:
            pass
        m.free()

    for _ in range(3):
        seq()
        gc.collect()
    ok = Instance(dist + "/MotorPlant.fmu"); ok.initialize(); ok.set(u=1.0)
    assert ok.step(H) == 0
    ok.free()
    gc.collect()
    print("done", case, flush=True)
    # end as the project's hosts end (bilateral.cli, the test session): pythonfmu 0.7's library
    # destructor reads freed memory at process exit (fmi-facts), after all of the work checked here
    import os
    os._exit(0)
""")

CRASH_CASES = ("nan_input", "inf_input", "bad_parameter", "bad_delay", "fixed_after_init", "wrong_step", "bad_state")


@pytest.mark.slow
def test_bad_sequences_never_crash_the_host(dist):
    runs = 3
    procs = []
    for case in CRASH_CASES:
        for _ in range(runs):
            procs.append((case, subprocess.Popen(
                [sys.executable, "-c", CRASH_SCRIPT, str(dist), case, str(ROOT / "tests")],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(ROOT),
            )))
    failures = []
    for case, p in procs:
        out, err = p.communicate(timeout=120)
        if p.returncode != 0 or f"done {case}" not in out:
            failures.append((case, p.returncode, err[-800:]))
    assert not failures, failures


def test_fmus_run_after_an_earlier_fmu_folder_was_deleted(dist, tmp_path):
    """fmpy.simulate_fmu deletes its extraction folder; the next FMU must still import
    its modules (bilateral_fmu_boot), and the package it runs comes from the FMU."""
    script = textwrap.dedent("""
        import sys, fmpy
        dist = sys.argv[1]
        for name in ["MotorPlant", "TransportDelay", "SignalSource", "MotorPlant"]:
            r = fmpy.simulate_fmu(f"{dist}/{name}.fmu", stop_time=0.02, output_interval=0.002)
            assert len(r) == 11, name
        import bilateral
        print("BILATERAL", bilateral.__file__)
    """)
    env = dict(os.environ)
    env["PYTHONNOUSERSITE"] = "1"
    p = subprocess.run([sys.executable, "-c", script, str(dist)], capture_output=True, text=True,
                       cwd=str(tmp_path), env=env, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    line = [x for x in p.stdout.splitlines() if x.startswith("BILATERAL")][0]
    # resources/ is put FIRST on sys.path: the host's later `import bilateral` got an FMU's copy
    assert "/resources/bilateral/" in line, line


def test_reset_after_a_refusal_gives_a_fresh_instance(dist):
    with Instance(fmu(dist, "MotorPlant")) as m:
        m.initialize(K=-1.0)
        assert m.step(H) == 2
        m.fmu.reset()  # pythonfmu constructs a new Python instance
        m.initialize()
        m.set(u=1.0)
        assert m.step(H) == 0 and m.get("theta")[0] > 0.0
