"""The BilateralController FMU in its robust preset (preset = 2) and the SSP's robust-bilateral set.

Number for number against :class:`bilateral.control.robust.RobustController` called directly, and
the co-simulated bench-B against the plain-Python bench-B (``bilateral evaluate bench-B``, robust).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap
from pathlib import Path

import fmpy
import numpy as np
import pytest

from bilateral.control import robust as R
from bilateral.fmi.controller.names import ROBUST_TAPS, SHARED, robust_name
from bilateral.fmi.controller.to_fmu import robust_fmu_parameters
from bilateral.project.records import trajectory
from fmu_host import Instance, assert_state_round_trip
from bilateral.sim import bench as B
from bilateral.sim.closed_loop import Trajectory, simulate
from bilateral.sim.metrics import closed_loop_record


ROOT = Path(__file__).resolve().parents[1]
H = 0.002
ROBUST = 2
OUTPUTS = ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I")
METRICS = ("track_s_rms", "track_i_rms", "sync_rms", "track_s_max", "track_i_max", "sync_max", "u_s_rms", "u_i_rms")


@pytest.fixture(scope="module")
def fmu(built_fmus):
    return str(built_fmus / "BilateralController.fmu")


@pytest.fixture(scope="module")
def design(built_fmus):
    # after the build (which synthesised the same design in this process: cached, no slycot call here)
    return R.design_robust()


def _controller(design, **fields):
    """RobustController called directly, with run-time fields changed (the filters do not depend on them)."""
    return R.RobustController(dataclasses.replace(design, params=dataclasses.replace(design.params, **fields)))


def _fmu_params(**fields) -> dict:
    return {"preset": ROBUST, **{robust_name(k): (bool(v) if k == "observer" else v) for k, v in fields.items()}}


def _inputs(bench, traj, k):
    return dict(yr=traj.yr[k], yr_next=bench.reference.value((k + 1) * H), y_s=traj.y_meas[k, 0],
                y_I=traj.y_meas[k, 1], enc_s=traj.enc[k, 0], enc_I=traj.enc[k, 1])


def _replay(fmu, bench, traj, params, changes=None):
    """Drive the FMU with the inputs the plain-Python controller saw; its outputs per sample."""
    rows = []
    with Instance(fmu) as m:
        m.initialize(**params, **_inputs(bench, traj, 0))
        rows.append(m.get(*OUTPUTS))
        for k in range(1, len(traj.t)):
            if changes and k in changes:
                m.set(**changes[k])
            m.set(**_inputs(bench, traj, k))
            assert m.step(H) == 0, m.text()
            rows.append(m.get(*OUTPUTS))
        assert not [t for s, c, t in m.messages if s >= 3], m.text()
    return np.array(rows)


def _core(traj):
    return np.column_stack([traj.u[:, 0], traj.u[:, 1], traj.uf[:, 0], traj.uf[:, 1], traj.d_hat[:, 0],
                            traj.d_hat[:, 1], traj.y_hat[:, 0], traj.y_hat[:, 1], traj.s[:, 0], traj.s[:, 1]])


# -- declaration and defaults ------------------------------------------------------------------
def test_validates_and_declares_the_preset(fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu) == []
    md = fmpy.read_model_description(fmu)
    v = {x.name: x for x in md.modelVariables}
    preset = v["preset"]
    assert (preset.type, preset.causality, preset.variability, preset.start) == ("Integer", "parameter",
                                                                                  "fixed", "1")
    assert (int(preset.min), int(preset.max)) == (1, 3)  # an Enumeration, written as Integer (libcosim)
    assert all(s in preset.description for s in ("1 = paper", "2 = robust", "3 = adaptive"))
    for f in R.TUNABLE_GAINS:
        assert v[robust_name(f)].variability == "tunable"
    for f in ("K_s", "tau_I", "horizon", "mismatch_pole", "observer"):
        assert v[robust_name(f)].variability == "fixed"
    assert v["robust_phi"].min == "0.0" and v["robust_mismatch_pole"].max == "1.0"
    assert v["robust_tau_I"].unit == "s" and v["robust_horizon"].type == "Integer"
    assert v["robust_observer"].type == "Boolean"
    assert all(v[n].description.startswith("robust preset: ") for n in v if n.startswith("robust_"))
    for n in ("k1_s", "rdob_q_num_s_0", "switching", "preview"):
        assert v[n].description.startswith("paper preset: ")
    # the paper's variables keep their value references (the robust ones are appended)
    order = [x.name for x in md.modelVariables]
    assert order.index("preset") > order.index("dob_q_den_3")


def test_every_robust_default_is_the_robust_mode(fmu, design):
    """The FMU's start values of everything the robust preset reads = RobustParameters() and the
    synthesised filters (build time), bit for bit."""
    md = fmpy.read_model_description(fmu)
    start = {x.name: x for x in md.modelVariables}
    want = robust_fmu_parameters(design)
    assert len([n for n in want if n.startswith("robust_rdob_")]) == 2 * 4 * ROBUST_TAPS + 2 * 4  # + design, fp
    for name, value in want.items():
        s = start[name].start
        got = (s == "true") if isinstance(value, bool) else int(s) if isinstance(value, int) else float(s)
        assert got == value, name
    assert set(SHARED) <= set(want)  # shared with the paper preset, same defaults


# -- number for number -------------------------------------------------------------------------------
CASES = {
    "defaults": ({}, B.BENCHES["bench-B"]),
    "knobs": (dict(k1=12.0, k2=2.0, alpha1=0.7, k3=5.0, alpha2=1.2, phi=0.1, c=1.5, beta=0.5, horizon=3,
                   mismatch_pole=0.3), B.BENCHES["bench-B"]),
    "encoder-delay": (dict(encoder_delay=1, delay=11), B.BENCHES["bench-A"]),
    "no-observer": (dict(observer=0, beta=0.0, horizon=1), B.BENCHES["bench-C"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_fmu_equals_the_robust_controller_number_for_number(fmu, design, case):
    fields, bench = CASES[case]
    bench = dataclasses.replace(bench, duration=1.0, delay=fields.get("delay", bench.delay))
    traj = B.run("robust", bench, controller=_controller(design, **fields))
    assert not traj.diverged
    out = _replay(fmu, bench, traj, _fmu_params(**fields))
    np.testing.assert_allclose(out, _core(traj), rtol=0, atol=1e-12)


def test_tunable_gains_and_beta_take_effect_like_the_core(fmu, design):
    bench = dataclasses.replace(B.BENCHES["bench-B"], duration=0.3)
    traj = B.run("robust", bench, controller=_controller(design))
    base = _replay(fmu, bench, traj, _fmu_params())
    changed = _replay(fmu, bench, traj, _fmu_params(),
                      changes={50: {"robust_k1": 30.0, "robust_phi": 0.05, "beta": 2.0}})
    assert np.array_equal(base[:50], changed[:50]) and not np.allclose(base[50:], changed[50:])
    ctl = _controller(design)
    rows = []
    for k in range(len(traj.t)):
        if k == 50:
            ctl.set_gains(k1=30.0, phi=0.05)
            ctl.set_beta(2.0)
        ctl.step(float(traj.yr[k]), bench.reference.value((k + 1) * H), list(traj.y_meas[k]), list(traj.enc[k]))
        rows.append(ctl.u + ctl.uf)
    np.testing.assert_allclose(changed[:, :4], np.array(rows), rtol=0, atol=1e-12)


def test_state_save_restore_is_bitwise(fmu, design):
    bench = dataclasses.replace(B.BENCHES["bench-B"], duration=0.3)
    traj = B.run("robust", bench, controller=_controller(design))

    def drive(m, k0, k1):
        return m.drive(lambda k: _inputs(bench, traj, k), k0, k1, OUTPUTS, H)

    with Instance(fmu) as m:
        m.initialize(**_fmu_params(encoder_delay=1), **_inputs(bench, traj, 0))
        drive(m, 1, 40)
        m.set(robust_k1=9.0)  # a retuned gain is part of the state
        drive(m, 40, 45)
        assert_state_round_trip(fmu, m, drive, 45, 145)


# -- refusals and warnings ---------------------------------------------------------------------------
@pytest.mark.parametrize("params, reason", [
    (dict(robust_phi=0.0), "robust_phi = 0.0"),
    (dict(robust_alpha1=0.0), "robust_alpha1 = 0.0"),
    (dict(robust_alpha2=0.5), "robust_alpha2 = 0.5"),
    (dict(robust_mismatch_pole=1.0), "robust_mismatch_pole = 1.0"),
    (dict(robust_tau_I=-0.004), "robust_tau_I = -0.004"),
    (dict(robust_horizon=0), "robust_horizon = 0"),
    (dict(robust_horizon=1), "robust_horizon = 1 with beta > 0"),
    (dict(robust_K_s=710.0), "robust preset: robust_K_s = 710.0 but robust_rdob_*_s were designed for robust_K_s = "
                             "700.0 (robust_rdob_design_K_s)"),
    (dict(dt=0.001), "robust preset: dt = 0.001 but robust_rdob_*_s were designed for dt = 0.002"),
    (dict(robust_rdob_q_den_I_0=0.0), "robust_rdob_q_den_I_0 must be non-zero"),
    (dict(robust_rdob_q_num_s_0=0.1), "robust_rdob_q_num_s_0 = 0.1 must be 0"),
    (dict(preset=4), "preset = 4"),
])
def test_bad_robust_parameter_is_refused_with_its_name(fmu, params, reason):
    with Instance(fmu) as m:
        m.initialize(**{"preset": ROBUST, **params})
        assert m.step(H) == 2
        assert any(reason in t and s == 3 for s, c, t in m.messages), m.text()


def test_bad_retune_is_refused_with_its_name(fmu):
    with Instance(fmu) as m:
        m.initialize(preset=ROBUST, robust_horizon=1, beta=0.0)
        assert m.step(H) == 0
        m.set(beta=0.5)
        assert m.step(H) == 2
        assert any("robust_horizon = 1 with beta > 0" in t for s, c, t in m.messages if s == 3), m.text()


def test_the_other_presets_parameters_are_ignored_with_a_warning(fmu, design):
    bench = dataclasses.replace(B.BENCHES["bench-B"], duration=0.2)
    traj = B.run("robust", bench, controller=_controller(design))
    rows = []
    with Instance(fmu) as m:
        m.initialize(preset=ROBUST, k1_s=50.0, switching=3, **_inputs(bench, traj, 0))
        rows.append(m.get(*OUTPUTS))
        for k in range(1, len(traj.t)):
            m.set(**_inputs(bench, traj, k))
            if k == 20:
                m.set(alpha_I=0.5)
            assert m.step(H) == 0
            rows.append(m.get(*OUTPUTS))
        warnings = [t for s, c, t in m.messages if s == 1 and "ignored in the robust preset" in t]
    assert len(warnings) == 2 and "k1_s = 50.0" in warnings[0] and "switching = 3" in warnings[0]
    assert "alpha_I = 0.5" in warnings[1]
    np.testing.assert_array_equal(np.array(rows), _core(traj))
    with Instance(fmu) as m:  # and the paper preset ignores robust_*
        m.initialize(robust_k1=50.0)
        assert m.step(H) == 0
        assert any("ignored in the paper preset" in t and "robust_k1 = 50.0" in t for s, c, t in m.messages)


CRASH = textwrap.dedent("""
    import gc, sys
    fmu = sys.argv[1]
    sys.path.insert(0, sys.argv[2])  # the test host, tests/fmu_host.py
    from fmu_host import Instance
    for case in ("param", "filters", "diverge"):
        m = Instance(fmu)
        if case == "param":
            m.initialize(preset=2, robust_phi=-1.0, robust_horizon=1)
        elif case == "filters":
            m.initialize(preset=2, robust_K_I=650.0)
        else:
            m.initialize(preset=2); m.set(y_s=1e9)
            for _ in range(50):
                if m.step(0.002):
                    break
        assert m.step(0.002) == 2
        m.fmu.terminate()  # as a host ends an instance (pythonfmu: freed unterminated, a process can abort at exit)
        m.free()
        gc.collect()
    ok = Instance(fmu); ok.initialize(preset=2); assert ok.step(0.002) == 0
    ok.fmu.terminate(); ok.free(); gc.collect()
    print("done")
""")


def test_bad_robust_input_never_crashes_the_host(fmu):
    procs = [subprocess.Popen([sys.executable, "-c", CRASH, fmu, str(ROOT / "tests")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=str(ROOT)) for _ in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0 and "done" in out, err[-3000:]


# -- the SSP: robust-bilateral on bench-B --------------------------------------------------------------
def test_parameter_set_file_is_generated(design):
    from bilateral import project

    name = "robust-bilateral"
    text = project.parameter_set_files()[f"parameters/{name}.ssv"]
    assert (ROOT / "ssp" / "parameters" / f"{name}.ssv").read_text() == text


@pytest.fixture(scope="module")
def cosim(built_fmus, design):
    from bilateral.cosim import load_system, simulate_system

    with load_system(built_fmus / "bilateral.ssp", parameter_set="robust-bilateral") as s:
        return simulate_system(s, coupling="gauss-seidel")


def _trajectory(r, n) -> Trajectory:
    return trajectory(r, 2, n)


def test_cosim_runs_the_robust_mode_without_diverging(cosim):
    b = B.BENCHES["bench-B"]
    assert len(cosim) == round(b.duration / b.dt) + 1 and np.all(cosim["controller.status"] == 0)
    rec = closed_loop_record(_trajectory(cosim, len(cosim) - 1), t_ss=b.t_ss)
    assert not rec["diverged"]
    assert rec["track_s_rms"] < 0.010 and rec["track_i_rms"] < 0.016 and rec["sync_rms"] < 0.019


def test_cosim_matches_the_plain_python_bench_b(cosim, design):
    """The co-simulated metrics against ``bilateral evaluate bench-B`` (robust), to 1e-9.

    The SignalSource FMUs count their sample times (t0 + n h) as the plain loop does (k T), so the
    reference and the disturbances are the same samples bit for bit; with t accumulated as t + h the
    ulp differences grew to ~1e-7 in the rms metrics through the robust loop's ninth-order RDOB."""
    b = B.BENCHES["bench-B"]
    ref = B.record("robust", b, controller=_controller(design))
    n = int(round(b.duration / b.dt))
    got = closed_loop_record(_trajectory(cosim, n), t_ss=b.t_ss)
    assert not ref["diverged"] and not got["diverged"]
    for key in METRICS:
        assert abs(got[key] - ref[key]) <= 1e-9, (key, got[key], ref[key])
    t = np.arange(n) * b.dt
    sig = np.concatenate([cosim["reference.y"][:n] - [b.reference.value(x) for x in t],
                          cosim["reference.y_next"][:n] - [b.reference.value((k + 1) * b.dt) for k in range(n)],
                          cosim["disturbance_I.y"][:n] - [b.disturbances[1].value(x) for x in t]])
    assert np.max(np.abs(sig)) == 0.0


class _Replayed:
    """A signal that returns recorded samples in call order (the plain loop asks for yr(k), yr(k+1), ...)."""

    def __init__(self, samples):
        self._it = iter(samples)

    def value(self, t):
        return float(next(self._it))


def test_cosim_equals_the_plain_python_loop_with_the_same_signal_samples(cosim, design):
    b = B.BENCHES["bench-B"]
    n = int(round(b.duration / b.dt))
    setups = B.make_setups(b)
    for i, comp in enumerate(("disturbance_s", "disturbance_I")):
        setups[i].disturbance = _Replayed(cosim[f"{comp}.y"][:n])
    ref = _Replayed(np.column_stack([cosim["reference.y"][:n], cosim["reference.y_next"][:n]]).ravel())
    traj = simulate(_controller(design), setups, ref, b.duration, b.dt, b.delay)
    co = _trajectory(cosim, n)
    for name in ("theta", "y_meas", "enc", "u", "uf", "d_hat", "y_hat", "s"):
        np.testing.assert_array_equal(getattr(co, name), getattr(traj, name), err_msg=name)
    a, c = closed_loop_record(co, t_ss=b.t_ss), closed_loop_record(traj, t_ss=b.t_ss)
    assert all(abs(a[k] - c[k]) <= 1e-9 for k in METRICS)


def test_jacobi_run_does_not_diverge(built_fmus):
    """Under Jacobi the loop has one more sample of delay everywhere (the SSD's CouplingOffset adds it to
    delay and encoder_delay); the RDOB then cancels the disturbances a sample late, which costs
    disturbance rejection (docs/robust-mode.md), but the loop stays stable."""
    from bilateral.cosim import load_system, simulate_system

    with load_system(built_fmus / "bilateral.ssp", parameter_set="robust-bilateral") as s:
        r = simulate_system(s, coupling="jacobi")
    assert np.all(r["controller.status"] == 0)
    rec = closed_loop_record(_trajectory(r, len(r) - 1))
    assert rec["sync_rms"] < 0.2


def test_cli_runs_the_robust_parameter_set(built_fmus, tmp_path):
    out = tmp_path / "robust.csv"
    p = subprocess.run([sys.executable, "-m", "bilateral.cli", "simulate", str(built_fmus / "bilateral.ssp"),
                        "--parameter-set", "robust-bilateral", "--stop-time", "1", "--output", str(out)],
                       capture_output=True, text=True, timeout=120, cwd=str(ROOT))
    assert p.returncode == 0, p.stderr[-2000:]
    assert out.is_file() and len(out.read_text().splitlines()) == 502  # header + 501 rows
