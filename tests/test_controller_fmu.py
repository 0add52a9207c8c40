"""The BilateralController FMU through fmpy, number for number against bilateral.control."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import fmpy
import pytest

from fmu_host import Instance, assert_state_round_trip
from bilateral.parameters import paper
from bilateral.sim.scenarios import SINE, STEP, RunSpec, build, rdob_design, run
from bilateral.control.plant import DETECTOR, SCAN_MIRROR

ROOT = Path(__file__).resolve().parents[1]
H = 0.002
OUTPUTS = ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I")
ENUM = {key: {item: i + 1 for i, item in enumerate(paper.OPTIONS[key].items)}
        for key in ("switching", "observer", "structure")}


@pytest.fixture(scope="module")
def fmu(built_fmus):
    return str(built_fmus / "BilateralController.fmu")


def test_validates_and_declares_every_knob(fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu) == []
    md = fmpy.read_model_description(fmu)
    names = {v.name: v for v in md.modelVariables}
    for n in ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I") + OUTPUTS + ("status",):
        assert n in names
    for n in ("structure", "beta", "predictor", "switching", "observer", "delay", "dt", "preview"):
        assert names[n].causality == "parameter"
    for g in ("alpha", "c", "k1", "k2", "k3", "alpha1", "alpha2", "rho"):
        for sfx in ("s", "I"):
            assert names[f"{g}_{sfx}"].variability == "tunable"
    assert names["delay"].variability == "fixed" and names["beta"].variability == "tunable"
    assert names["rho_s"].min == "0.0" and names["rho_s"].max == "1.0"
    assert md.coSimulation.canGetAndSetFMUstate and not md.coSimulation.canHandleVariableCommunicationStepSize


def test_rdob_coefficients_are_the_build_time_design(fmu):
    md = fmpy.read_model_description(fmu)
    start = {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("rdob_")}
    for sfx, model in (("s", SCAN_MIRROR), ("I", DETECTOR)):
        design = rdob_design(model, 0.98)
        for poly in ("q_num", "q_den", "ks_num", "ks_den"):
            coeffs = getattr(design, poly)
            got = [start[f"rdob_{poly}_{sfx}_{i}"] for i in range(len(coeffs))]
            assert got == [float(c) for c in coeffs]


def _fmu_params(spec: RunSpec) -> dict:
    return dict(switching=ENUM["switching"][spec.switching], observer=ENUM["observer"][spec.observer],
                structure=ENUM["structure"][spec.structure], beta=spec.beta, delay=spec.delay)


def _inputs(spec, traj, k):
    yr_next = traj.yr[k + 1] if k + 1 < len(traj.t) else spec.reference.value((k + 1) * H)
    return dict(yr=traj.yr[k], yr_next=yr_next, y_s=traj.y_meas[k, 0], y_I=traj.y_meas[k, 1],
                enc_s=traj.enc[k, 0], enc_I=traj.enc[k, 1])


def _replay(fmu, spec, traj, changes=None):
    """Drive the FMU with the inputs the core saw in ``traj``; return its outputs per sample.

    Sample 0 is taken at the end of initialization (inputs set in initialization mode),
    sample k >= 1 by the doStep that follows setting the inputs of sample k."""
    rows = []
    with Instance(fmu) as m:
        m.initialize(**_fmu_params(spec), **_inputs(spec, traj, 0))
        rows.append(m.get(*OUTPUTS))
        for k in range(1, len(traj.t)):
            if changes and k in changes:
                m.set(**changes[k])
            m.set(**_inputs(spec, traj, k))
            assert m.step(H) == 0, m.text()
            rows.append(m.get(*OUTPUTS))
    return np.array(rows)


def _core(traj):
    return np.column_stack([traj.u[:, 0], traj.u[:, 1], traj.uf[:, 0], traj.uf[:, 1], traj.d_hat[:, 0],
                            traj.d_hat[:, 1], traj.y_hat[:, 0], traj.y_hat[:, 1], traj.s[:, 0], traj.s[:, 1]])


@pytest.mark.parametrize("spec", [
    RunSpec(reference=SINE, noise=0.01, switching="saturation", duration=1.0),
    RunSpec(reference=STEP, noise=0.0, duration=1.0),
    RunSpec(reference=SINE, noise=0.01, observer="dob", structure="unilateral", switching="saturation", duration=1.0),
], ids=["rdob-bilateral-noisy", "rdob-bilateral-step", "dob-unilateral"])
def test_fmu_equals_the_core_number_for_number(fmu, spec):
    traj = run(spec)
    assert not traj.diverged
    # the core's yr preview is reference((k+1) T); pass exactly that
    out = _replay(fmu, spec, traj)
    np.testing.assert_allclose(out, _core(traj), rtol=0, atol=1e-12)


def test_tunable_gain_takes_effect_at_the_next_step(fmu):
    spec = RunSpec(reference=SINE, noise=0.0, switching="saturation", duration=0.2)
    traj = run(spec)
    base = _replay(fmu, spec, traj)
    changed = _replay(fmu, spec, traj, changes={50: {"k1_s": 50.0, "beta": 0.5}})
    assert np.array_equal(base[:50], changed[:50])
    assert not np.allclose(base[50], changed[50])
    # and it is the same change the core makes
    ctl, _ = build(spec)
    u = []
    for k in range(len(traj.t)):
        if k == 50:
            ctl.set_gains(0, k1=50.0)
            ctl.set_beta(0.5)
        ctl.step(float(traj.yr[k]), spec.reference.value((k + 1) * H), list(traj.y_meas[k]), list(traj.enc[k]))
        u.append(ctl.u)
    np.testing.assert_allclose(changed[:, :2], np.array(u), rtol=0, atol=1e-12)


def test_state_save_restore_is_bitwise(fmu):
    spec = RunSpec(reference=SINE, noise=0.01, switching="saturation", duration=0.3)
    traj = run(spec)

    def drive(m, k0, k1):
        return m.drive(lambda k: _inputs(spec, traj, k), k0, k1, OUTPUTS, H)

    with Instance(fmu) as m:
        m.initialize(switching=2, **_inputs(spec, traj, 0))
        drive(m, 1, 40)
        assert_state_round_trip(fmu, m, drive, 40, 140)


def test_wrong_communication_step_is_refused(fmu):
    with Instance(fmu) as m:
        m.initialize()
        assert m.step(0.001) == 2
        assert any("differs from the fixed sample period dt = 0.002 s" in t for s, c, t in m.messages), m.text()


@pytest.mark.parametrize("var", ["yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I"])
def test_non_finite_input_is_refused_with_its_name(fmu, var):
    with Instance(fmu) as m:
        m.initialize()
        assert m.step(H) == 0
        m.set(**{var: math.nan})
        assert m.step(H) == 2
        assert any(t.startswith(f"{var} = ") for s, c, t in m.messages if s == 3), m.text()


@pytest.mark.parametrize("params, reason", [
    (dict(rho_s=1.5), "rho_s = 1.5"),
    (dict(rho_I=0.0), "rho_I = 0.0"),
    (dict(alpha_s=1.0), "alpha_s = 1.0"),
    (dict(delay=-1), "delay = -1"),
    (dict(dt=-0.002), "dt = -0.002"),
    (dict(alpha2_I=2.5), "alpha2_I = 2.5"),
    (dict(rdob_q_den_s_0=0.0), "rdob_q_den_s_0 must be non-zero"),
])
def test_out_of_range_parameter_is_refused_with_the_reason(fmu, params, reason):
    with Instance(fmu) as m:
        m.initialize(**params)
        assert m.step(H) == 2
        assert any(reason in t and s == 3 for s, c, t in m.messages), m.text()


def test_fixed_parameter_after_initialization_is_refused(fmu):
    with Instance(fmu) as m:
        m.initialize()
        assert m.step(H) == 0
        m.set(delay=3)
        assert m.step(H) == 2
        assert any("delay is a fixed parameter" in t for s, c, t in m.messages), m.text()


def test_divergence_sets_status_and_discards(fmu):
    with Instance(fmu) as m:
        m.initialize()
        m.set(yr=1.0, yr_next=1.0)
        statuses = []
        for _ in range(200):  # the measurements never move: the integrating law runs away
            statuses.append(m.step(H))
            if statuses[-1]:
                break
        assert statuses[-1] == 2
        assert m.get("status") == [1]
        assert any("diverged" in t for s, c, t in m.messages), m.text()
        assert m.step(H) == 2  # stays failed


CRASH = textwrap.dedent("""
    import faulthandler, gc, math, sys
    faulthandler.enable()
    fmu, case, tests = sys.argv[1], sys.argv[2], sys.argv[3]
    sys.path.insert(0, tests)  # the test host, tests/fmu_host.py
    from fmu_host import Instance
    for _ in range(3):
        m = Instance(fmu)
        if case == "nan":
            m.initialize(); m.step(0.002); m.set(y_s=math.nan)
        elif case == "param":
            m.initialize(rho_s=2.0, delay=-3)
        elif case == "diverge":
            m.initialize(); m.set(yr=1.0, yr_next=1.0)
            for _ in range(300):
                if m.step(0.002):
                    break
        elif case == "step":
            m.initialize(); m.step(0.004)
        assert m.step(0.002) == 2
        print(m.text()[-400:], file=sys.stderr, flush=True)
        m.free()
        gc.collect()
    ok = Instance(fmu); ok.initialize(); assert ok.step(0.002) == 0; ok.free(); gc.collect()
    print("done", case)
""")


@pytest.mark.slow
def test_bad_input_never_crashes_the_host(fmu):
    procs = [(c, subprocess.Popen([sys.executable, "-c", CRASH, fmu, c, str(ROOT / "tests")], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, cwd=str(ROOT)))
             for c in ("nan", "param", "diverge", "step") for _ in range(2)]
    bad = []
    for c, p in procs:
        out, err = p.communicate(timeout=120)
        if p.returncode != 0 or f"done {c}" not in out:
            bad.append((c, p.returncode, err[-3000:]))
    assert not bad, bad


def test_fmpy_simulate_runs_it_standalone(fmu):
    res = fmpy.simulate_fmu(fmu, stop_time=0.1, output_interval=H)
    assert len(res) >= 50 and np.all(res["status"] == 0)
