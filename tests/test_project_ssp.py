"""The project's SSP (ssp/SystemStructure.ssd, ssp/parameters/*.ssv, dist/bilateral.ssp) run by the
project's master: the files, the loop-delay accounting under both coupling schemes, the
equivalence with the pure-Python loop of ``bilateral evaluate``, and fmpy's own ``simulate_ssp``
on the same archive (libcosim: tests/test_project_libcosim.py).

Run with ``-s`` to see the measured figures (docs/cosim.md quotes them).
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import replace

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd, read_ssv

from bilateral.cosim import Diverged, load_system, loop_delay_samples, simulate_system
from bilateral import project
from bilateral.project.records import divergence_time, trajectory
from bilateral.sim import scenarios as sc
from bilateral.sim.closed_loop import Trajectory
from bilateral.sim.metrics import closed_loop_record

TOL = 1e-9

AXES = (("scan_mirror", "s", "delay_s", "disturbance_s"), ("detector", "I", "delay_I", "disturbance_I"))


@pytest.fixture(scope="module")
def archive(built_fmus):
    return built_fmus / "bilateral.ssp"


# ----------------------------------------------------------------------- (a) the files
def test_committed_parameter_sets_are_the_generated_ones():
    """No drift between ssp/parameters/*.ssv and the evaluate RunSpecs they come from."""
    generated = project.parameter_set_files()
    committed = {f"parameters/{p.name}": p.read_text() for p in (project.SSP_DIR / "parameters").glob("*.ssv")}
    assert sorted(committed) == sorted(generated), "regenerate with: python -m bilateral.project"
    for rel, text in generated.items():
        assert committed[rel] == text, f"{rel} differs from the generated set (python -m bilateral.project)"


def test_every_parameter_set_is_well_formed():
    # regression: dob-low.ssv once carried "--" inside its XML comment (malformed XML)
    from lxml import etree

    for p in sorted((project.SSP_DIR / "parameters").glob("*.ssv")):
        etree.parse(str(p))


def test_fmpy_validates_the_ssd(archive):
    # the committed SSD against fmpy's SSP 1.0 schema (fmpy reads zips only: an in-memory one of
    # ssp/; fmpy also parses the .ssv that the SSD binds, paper-bilateral)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in sorted(project.SSP_DIR.rglob("*.ss[dv]")):
            zf.write(p, p.relative_to(project.SSP_DIR).as_posix())
    ssd = read_ssd(buf, validate=True)
    assert [e.name for e in ssd.system.elements] == [
        "reference", "disturbance_s", "disturbance_I", "scan_mirror", "detector", "delay_s", "delay_I", "controller"]
    assert len(ssd.system.connections) == 12
    read_ssd(str(archive), validate=True)  # and the packed one


@pytest.mark.parametrize("name", sorted(project.PARAMETER_SETS))
def test_every_parameter_set_loads(archive, name):
    ps = read_ssv(str(project.SSP_DIR / "parameters" / f"{name}.ssv"), validate=True)  # fmpy's schema
    assert ps.parameters
    with load_system(archive, parameter_set=name) as s:  # the master: every name resolves
        starts = s.start_values("gauss-seidel")
        spec = project.PARAMETER_SETS[name][0]
        assert starts["controller"]["delay"][0] == spec.delay
        assert starts["scan_mirror"]["model"][0] == project.MOTOR_MODEL[spec.plant]
        assert s.start_values("jacobi")["controller"]["delay"][0] == spec.delay + 1


def test_archive_is_byte_reproducible(built_fmus, tmp_path):
    from bilateral.build import dist

    # a second, independent build of what the archive holds (the pythonfmu FMUs and ssp/): the native
    # editions' reproducibility, cross builds included, is test_native_cross's and test_native_fmi3's
    dist.build_all(tmp_path, verbose=False, loop=False, native_platforms=())
    first, second = (built_fmus / "bilateral.ssp").read_bytes(), (tmp_path / "bilateral.ssp").read_bytes()
    assert first == second
    with zipfile.ZipFile(io.BytesIO(first)) as zf:
        names = zf.namelist()
    assert names == sorted(names)
    assert "SystemStructure.ssd" in names and "resources/BilateralController.fmu" in names
    assert {n for n in names if n.startswith("parameters/")} == set(project.parameter_set_files())


# ------------------------------------------------------------- (b) loop-delay accounting
def _yhat_error(result) -> float:
    """max |y_hat - theta| over both axes and every row (y_hat of row j predicts theta(t_j))."""
    return max(float(np.max(np.abs(result[f"controller.y_hat_{x}"] - result[f"{plant}.theta"])))
               for plant, x, _, _ in AXES)


def _run(archive, coupling, overrides=(), parameter_set="noise-free"):
    with load_system(archive, parameter_set=parameter_set, overrides=list(overrides)) as s:
        starts = s.start_values(coupling)["controller"]
        used = (starts["delay"][0], starts["encoder_delay"][0])
        try:
            return simulate_system(s, coupling=coupling), used, None
        except Diverged as exc:
            return exc.result, used, exc


NO_DISTURBANCE = ("disturbance_s.amplitude=0", "disturbance_I.amplitude=0")


def test_loop_delays_of_the_project_ssd(archive):
    """The master's samples of delay on the two loops, and the controller parameters they imply."""
    with load_system(archive) as s:
        n = int(round(0.02 / 0.002))
        for coupling, meas, enc in (("gauss-seidel", 2, 1), ("jacobi", 3, 2)):
            for plant, _, delay, _ in AXES:
                assert loop_delay_samples(s, coupling, ["controller", plant, delay, "controller"]) == meas
                assert loop_delay_samples(s, coupling, ["controller", plant, "controller"]) == enc
            # delay = L_meas - 1 with L_meas = sum(s) + (n - 1); encoder_delay = L_enc - 1 = sum(s) - 1
            starts = s.start_values(coupling)["controller"]
            assert starts["delay"][0] == meas + (n - 1) - 1
            assert starts["encoder_delay"][0] == enc - 1


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_reference_loop_gives_the_generated_loops_rows_bit_for_bit(archive, coupling):
    """The plain reference loop (bilateral.cosim.reference) and the compiled one (the C engine,
    bilateral.cosim.compiled) against the generated one on the project's SSP, 1 s: the robust mode
    (noise 0.01) and the paper's set (noisy, diverges at 0.082 s)."""
    def run(s, loop):
        try:
            return simulate_system(s, stop=1.0, coupling=coupling, loop=loop, logging_on=False), None
        except Diverged as exc:
            return exc.result, str(exc)

    for name, rows in (("robust-bilateral", 501), ("paper-bilateral", 42)):
        with load_system(archive, parameter_set=name) as s:
            (gen, why), (ref, ref_why), (com, com_why) = run(s, "generated"), run(s, "reference"), run(s, "compiled")
        assert gen.dtype == ref.dtype == com.dtype and len(gen) == rows and why == ref_why == com_why
        assert gen.tobytes() == ref.tobytes() == com.tobytes(), name  # (all numeric: the bytes are the values)
        assert np.std(gen["scan_mirror.theta_meas"] - gen["scan_mirror.theta"]) > 1e-3  # the noise is on


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_prediction_is_exact_with_the_coupling_offset(archive, coupling):
    """Printed-discrete plants (the controller's own model), no noise, no disturbance: the GPC
    prediction over the whole loop delay is exact only if ``delay`` and ``encoder_delay`` are the
    loop's true samples -- the SSD's values under Gauss-Seidel, plus its CouplingOffset under Jacobi."""
    r, used, stopped = _run(archive, coupling, NO_DISTURBANCE)
    assert stopped is None and len(r) == 5001
    assert used == ((10, 0) if coupling == "gauss-seidel" else (11, 1))
    assert float(np.ptp(r["scan_mirror.theta"])) > 0.5  # the loop moves: the check is not vacuous
    err = _yhat_error(r)
    print(f"\n{coupling}: delay={used[0]} encoder_delay={used[1]}: max |y_hat - theta| = {err:.2e}")
    assert err <= TOL


@pytest.mark.parametrize("coupling, delays", [
    ("jacobi", (10, 0)),        # no CouplingOffset: the Gauss-Seidel values under Jacobi
    ("jacobi", (11, 0)),        # only the measurement path offset
    ("jacobi", (10, 1)),        # only the encoder path offset
    ("gauss-seidel", (11, 1)),  # the Jacobi values under Gauss-Seidel
])
def test_prediction_is_wrong_without_the_matching_offset(archive, coupling, delays):
    overrides = NO_DISTURBANCE + (f"controller.delay={delays[0]}", f"controller.encoder_delay={delays[1]}")
    r, used, stopped = _run(archive, coupling, overrides)  # --set values are final: no offset added
    assert used == delays
    err = _yhat_error(r)
    print(f"\n{coupling}: delay={used[0]} encoder_delay={used[1]}: max |y_hat - theta| = {err:.3g}"
          f"{f', diverged at t = {stopped.time + 0.002:.3f} s' if stopped else ''}")
    assert err > 1e-3


# -------------------------------------------------------- (c) equivalence with the core
def cosim_trajectory(result, stopped, axes=("scan_mirror", "detector"), dt=0.002) -> Trajectory:
    """A :class:`Trajectory` from a Gauss-Seidel run of the project's SSD.

    With the SSD's order, row j holds sample j of the pure-Python loop: the reference, the plant
    angles and the controller's outputs at t_j, the delayed measurement the controller read then.
    A divergence stops the run with the step in which the controller's sample diverged: that
    sample is at the end of the step (t_j + h, the row that was not written), unless ``status``
    is already 1 in the last row (a divergence at the end of initialization, t0).
    """
    n = len(result) if stopped is not None else len(result) - 1  # the pure loop records samples 0 .. N-1
    t_div = divergence_time(result, dt) if stopped is not None else None
    return trajectory(result, len(axes), n, t_div)


def record_difference(ours: dict, theirs: dict) -> float:
    """Largest difference between two records; inf if flags, keys or missing figures differ."""
    if ours.keys() != theirs.keys():
        return math.inf
    worst = 0.0
    for k in ours:
        a, b = ours[k], theirs[k]
        if isinstance(a, bool) or a is None or b is None:
            if a != b:
                return math.inf
            continue
        worst = max(worst, abs(a - b))
    return worst


@pytest.fixture(scope="module")
def evaluate_records():
    return {name: sc.evaluate(name, (0.0, 0.01), "printed") for name in ("bilateral-step", "bilateral-sine")}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bilateral-step", "bilateral-sine"])
def test_cosim_reproduces_evaluate(archive, evaluate_records, tmp_path, name):
    """Every variant and noise level of the scenario: the co-simulated loop (Gauss-Seidel,
    printed-discrete plants, a parameter set made from the very RunSpec) gives the same record
    as ``bilateral evaluate`` -- every figure, the diverged flags and the times."""
    worst = {}
    for variant, (kind, base) in sc.SCENARIOS[name].items():
        for noise in (0.0, 0.01):
            spec = replace(base, noise=noise, plant="printed")
            ssv = tmp_path / f"{variant}-{noise:g}.ssv"
            ssv.write_text(project.ssv_text(ssv.stem, project.shipped(project.parameters_for(spec))))
            with load_system(archive, parameter_set=ssv) as s:
                try:
                    result, stopped = simulate_system(s, stop=spec.duration, coupling="gauss-seidel"), None
                except Diverged as exc:
                    result, stopped = exc.result, exc
            traj = cosim_trajectory(result, stopped)
            ours = closed_loop_record(traj)
            theirs = evaluate_records[name][variant][f"noise-{noise:g}"]
            core = sc.run(spec)  # the trajectories too, sample for sample
            if traj.diverged:  # the same last sample (the diverged one, not written by the master)
                assert core.n == int(round(traj.t_diverged / spec.dt)) + 1, (variant, noise)
            else:
                assert traj.n == core.n, (variant, noise)
            m = traj.n  # relative: a diverging run's last samples are large (u ~ 1e5 at 0.05 s)
            d_traj = max(float(np.max(np.abs(getattr(traj, f)[:m] - getattr(core, f)[:m])
                                      / np.maximum(1.0, np.abs(getattr(core, f)[:m]))))
                         for f in ("yr", "theta", "y_meas", "enc", "u", "d", "d_hat", "y_hat"))
            worst[(variant, noise)] = (record_difference(ours, theirs), d_traj, theirs["t_diverged"])
            assert ours["diverged"] == theirs["diverged"], (variant, noise)
            assert record_difference(ours, theirs) <= TOL, (variant, noise, ours, theirs)
            assert d_traj <= TOL, (variant, noise)
    print(f"\n{name}: (variant, noise): (max record difference, max relative trajectory difference, t_diverged)")
    for key, v in worst.items():
        print(f"  {key}: {v[0]:.2e} {v[1]:.2e} {v[2]}")
    assert any(v[2] is not None for v in worst.values()) and any(v[2] is None for v in worst.values())


# ------------------------------------------------------------ fmpy's simulate_ssp
def _simulate_ssp_pair(archive, ssv):
    """(master jacobi, simulate_ssp) on one parameter set (a file, or a member of the archive);
    simulate_ssp gets the set read with fmpy's read_ssv as it is (it applies neither SSD bindings
    nor annotations; the shipped sets count controller.delay for Jacobi)."""
    from benchmarks.bench_cosim import run_simulate_ssp, simulate_ssp_parameter_set

    member = isinstance(ssv, str)
    with load_system(archive, parameter_set=ssv) as s:
        ours = simulate_system(s, coupling="jacobi")
        assert not s.coupling_offsets("jacobi")  # nothing to add for a Jacobi tool
        ps = simulate_ssp_parameter_set(archive if member else ssv, resource=ssv if member else None, system=s)
    assert {p.name: p.value for p in ps.parameters}["controller.delay"] == "11"
    theirs, _ = run_simulate_ssp(archive, ps)
    return ours, theirs


def _step_set(tmp_path, **changes):
    spec = replace(sc.SCENARIOS["bilateral-step"]["bilateral"][1], noise=0.0, **changes)
    ssv = tmp_path / "step.ssv"
    ssv.write_text(project.ssv_text("step", project.shipped(project.parameters_for(spec))))
    return ssv


@pytest.mark.slow
def test_simulate_ssp_equals_the_master_when_every_output_starts_at_zero(archive, tmp_path):
    """simulate_ssp starts every connector at 0.0 and stamps a row with its step's start time.
    With a loop whose outputs are all 0 after initialization (step reference at 0.1 s, no noise,
    the paper's sine disturbances start at sin 0 = 0), its row k is the master's row k+1, every
    output, bit for bit."""
    from benchmarks.bench_cosim import simulate_ssp_difference

    ours, theirs = _simulate_ssp_pair(archive, _step_set(tmp_path))
    assert not any(ours[n][0] for n in ours.dtype.names[1:] if not n.endswith(".y_next"))
    assert len(theirs) == len(ours) - 1  # rows stamped t_0 .. t_{N-1}
    diff = simulate_ssp_difference(ours, theirs)
    print(f"\nsimulate_ssp vs master (all outputs 0 at t0): time stamps {diff.pop('time'):.1e} s, "
          f"values {max(diff.values()):.1e}")
    # its time stamps accumulate t += h: 6.6e-13 s off t0 + k h after 5000 steps (the project's
    # SignalSource counts its own sample times, so the values do not see that)
    assert np.max(np.abs(theirs["time"] - ours["time"][:-1])) < 1e-11
    assert max(diff.values()) == 0.0
    assert float(np.ptp(ours["scan_mirror.theta"])) > 0.5


@pytest.mark.slow
def test_simulate_ssp_differs_only_in_the_first_rows_when_outputs_start_nonzero(archive):
    """The noise-free set (sine reference): reference.y_next and the controller's u are non-zero
    after initialization.  simulate_ssp never hands them over: the controller's sample at the
    end of initialization sees y_next = 0 (no input is set before initialization) and in the
    first step every input is 0.0.  That perturbs the first samples; the closed loop forgets it.
    Measured: up to 3.1 rad/s in omega and 1.2e-2 rad in theta in the first samples, 8e-12 from
    t = 1 s on."""
    from benchmarks.bench_cosim import simulate_ssp_difference

    ours, theirs = _simulate_ssp_pair(archive, "parameters/noise-free.ssv")  # the set as shipped
    nonzero = [n for n in ours.dtype.names[1:] if ours[n][0] != 0.0]
    assert "reference.y_next" in nonzero and "controller.u_s" in nonzero
    early = simulate_ssp_difference(ours, theirs)
    early.pop("time")
    late = simulate_ssp_difference(ours, theirs, skip=int(round(1.0 / 0.002)))
    late.pop("time")
    theta = max(early[f"{p}.theta"] for p in ("scan_mirror", "detector"))
    print(f"\nsimulate_ssp vs master (noise-free): first rows {max(early.values()):.2g} "
          f"(theta {theta:.2g} rad), from t = 1 s on {max(late.values()):.2g}")
    assert theta > 1e-3  # the difference is real ...
    assert max(late.values()) <= TOL  # ... and gone after the transient
