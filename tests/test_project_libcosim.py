"""A second FMI engine: the project's SSP (dist/bilateral.ssp) in libcosim, AS SHIPPED, against
the master's ``jacobi`` coupling (the same fixed-step Jacobi algorithm).

libcosim runs in subprocesses (:mod:`bilateral.cosim.libcosim`, the user's command); libcosimpy
is in the test extra: a missing one fails the import.  Nothing is set from outside and nothing is rewritten: libcosim
reads the archive's ``SystemStructure.ssd`` (the default set) or, for every other set, the
archive's variant ``<set>.ssd`` (the set bound inline, component by component: all libcosim
applies), the step from the OSP annotation, the Enumeration parameters as the Integers the FMUs
declare (libcosim drops Enumeration variables), and ``controller.delay`` / ``encoder_delay`` as the
shipped sets count them, for Jacobi coupling.  The master runs the same archive with
``--parameter-set``.
"""

from __future__ import annotations

import io
import subprocess
import sys
import zipfile

import libcosimpy  # noqa: F401  (the test extra: a missing one must fail)
import numpy as np
import pytest

from benchmarks.bench_cosim import libcosim_difference, run_libcosim, start_value_table
from bilateral.cosim import Diverged, load_system, read_csv, simulate_system
from bilateral import project
from cosim_fixtures import SSDBuilder

pytestmark = pytest.mark.slow  # libcosim over the 10 s project runs

H = 0.002
TOL = 1e-9
LONG = {"robust-bilateral": 5000}  # 10 s; every other set: 0.5 s
STEPS = 250


@pytest.fixture(scope="module")
def archive(built_fmus):
    return built_fmus / "bilateral.ssp"


@pytest.fixture(scope="module")
def extracted(archive, tmp_path_factory):
    d = tmp_path_factory.mktemp("shipped")
    zipfile.ZipFile(archive).extractall(d)
    return d


def _master(archive, parameter_set, steps):
    with load_system(archive, parameter_set=parameter_set) as s:
        try:
            return simulate_system(s, coupling="jacobi", stop=steps * H), None
        except Diverged as exc:
            return exc.result, exc


# ------------------------------------------------------------------- the files
def test_the_archive_carries_one_variant_per_set(archive):
    """``SystemStructure.ssd`` binds the default set inline; ``<set>.ssd`` binds each set; the master
    resolves exactly the same start values from every variant as from ``--parameter-set``, under
    both couplings, and the FMUs declare no Enumeration (libcosim would drop it)."""
    with zipfile.ZipFile(archive) as zf:
        names = set(zf.namelist())
        assert {f"{n}.ssd" for n in project.PARAMETER_SETS} <= names
        assert zf.read("SystemStructure.ssd") == project.variant_ssd(project.default_set())
        for fmu in project.FMUS:
            md = zf.read(f"resources/{fmu}.fmu")
            with zipfile.ZipFile(io.BytesIO(md)) as inner:
                assert b"<Enumeration" not in inner.read("modelDescription.xml")


@pytest.mark.parametrize("name", sorted(project.PARAMETER_SETS))
def test_each_variant_resolves_as_the_parameter_set(archive, extracted, name):
    """(A set that leaves parameters out, robust-bilateral: the paper preset's, leaves them at the FMU's
    defaults in its variant, and at the default set's values in ``archive + --parameter-set``.)"""
    names = project.parameter_set_parameters(name)
    with load_system(extracted / f"{name}.ssd") as v, load_system(archive, parameter_set=name) as p:
        for coupling in ("jacobi", "gauss-seidel"):
            a, b = v.start_values(coupling), p.start_values(coupling)
            flat = [{f"{c}.{k}": x[0] for c, d in sv.items() for k, x in d.items()} for sv in (a, b)]
            assert {k: flat[0][k] for k in names} == {k: flat[1][k] for k in names}
        spec = project.PARAMETER_SETS[name][0]
        # the shipped files count the delays for Jacobi; the master's Gauss-Seidel takes one sample off
        assert v.start_values("jacobi")["controller"]["delay"][0] == spec.delay + 1
        assert v.start_values("jacobi")["controller"]["encoder_delay"][0] == 1
        assert v.start_values("gauss-seidel")["controller"]["delay"][0] == spec.delay


# --------------------------------------------------------------- the closed loop
@pytest.mark.parametrize("name", sorted(project.PARAMETER_SETS))
def test_every_set_as_shipped_equals_the_master_in_jacobi(archive, extracted, name):
    """libcosim on ``<set>.ssd`` as shipped, no value set from outside = the master's jacobi run of
    ``--parameter-set <set>``: every output of every FMU at every step (0.5 s; 10 s for robust-bilateral),
    up to the master's divergence stop where a set diverges (the paper's sets with noise)."""
    steps = LONG.get(name, STEPS)
    ours, stopped = _master(archive, name, steps)
    theirs = run_libcosim(extracted / f"{name}.ssd", {}, len(ours) - 1)
    assert theirs["error"] is None and theirs["ok"], theirs["error"]
    diff = libcosim_difference(ours, theirs)  # also checks the step numbers 0 .. n
    worst = max(diff, key=diff.get)
    print(f"\n{name}: {len(ours) - 1} steps{' (master: diverged)' if stopped else ''}: "
          f"max |libcosim - master jacobi| = {diff[worst]:.2e} ({worst})")
    assert diff[worst] <= TOL
    assert len(theirs["series"]) == len(ours.dtype.names) - 1  # every recorded output
    t_ns = np.asarray(theirs["series"]["controller.u_s"]["time_ns"])
    assert np.array_equal(t_ns, np.arange(len(ours)) * 2_000_000)
    assert float(np.ptp(ours["scan_mirror.theta"])) > 0.0


def test_the_default_experiment_from_the_archive_itself(archive, tmp_path):
    """The user's command on the archive file (no set named, no extraction): libcosim runs
    SystemStructure.ssd = the default set, as the master's jacobi run of the archive as it is."""
    ours, stopped = _master(archive, None, 50)
    assert stopped is not None  # paper-bilateral (noise 0.01) diverges at 0.052 s, in every engine
    out = tmp_path / "lc.csv"
    p = subprocess.run([sys.executable, "-m", "bilateral.cosim.libcosim", str(archive), "--stop-time", "0.1",
                        "--output", str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 3, p.stderr  # libcosim stops at the diverged step (fmi2Discard) too
    assert "wrote" in p.stderr
    theirs = read_csv(out)
    assert len(theirs) == len(ours)
    for k in theirs.dtype.names:
        assert np.max(np.abs(theirs[k].astype(float) - ours[k].astype(float))) <= TOL, k


def test_the_command_runs_a_named_set(archive, tmp_path):
    out = tmp_path / "robust.csv"
    p = subprocess.run([sys.executable, "-m", "bilateral.cosim.libcosim", str(archive), "--parameter-set",
                        "robust-bilateral", "--stop-time", "0.2", "--output", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    ours, _ = _master(archive, "robust-bilateral", 100)
    theirs = read_csv(out)
    assert len(theirs) == 101 and np.array_equal(theirs["controller.u_s"], ours["controller.u_s"])
    bad = subprocess.run([sys.executable, "-m", "bilateral.cosim.libcosim", str(archive), "--parameter-set", "nope"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "no variant nope.ssd" in bad.stderr


@pytest.fixture(scope="module")
def time_source(built_fmus, tmp_path_factory):
    # (built_fmus first: pythonfmu must be imported from site-packages before any FMU runs)
    from cosim_fixtures import build_test_fmus

    return build_test_fmus(tmp_path_factory.mktemp("source"), ["Source"])["Source"]


def test_the_time_arguments_of_each_engine(time_source, tmp_path):
    """The test Source (``y = t + h`` after ``doStep(t, h)``) shows the time arguments:

    - the master calls doStep(t0 + k*h, h);
    - libcosim calls doStep(t_k, t_{k+1} - t_k) with t_j = (j * 2000000 ns) / 1e9 in double: the
      step size is the difference of two integer-nanosecond time points (t + h is exactly
      t_{k+1} at every step, t_k + 0.002 is not).

    They differ by an ulp at some steps.  An FMU whose outputs evaluate a function of its time
    argument therefore differs between the engines by ~1e-13 relative; the project's SignalSource
    counts its sample times (t0 + n h) instead, which is why the closed loop is bit for bit."""
    b = SSDBuilder("ramp")
    b.component("src", "resources/Source.fmu", [("y", "output", "Real")])
    b.experiment(start=0.0, stop=1.0, step=H, osp_step=H)
    d = b.write_dir(tmp_path / "ramp", {"resources/Source.fmu": time_source})
    n = 500
    with load_system(d) as s:
        ours = simulate_system(s, coupling="jacobi")
    theirs = run_libcosim(d, {}, n)
    assert theirs["ok"], theirs["error"]
    y = np.asarray(theirs["series"]["src.y"]["values"])
    k = np.arange(1, n + 1)
    t_end, t_start = k * 2_000_000 / 1e9, (k - 1) * 2_000_000 / 1e9
    assert np.array_equal(y[1:], t_end)                       # libcosim: t + h = t_{k+1}
    assert np.count_nonzero(y[1:] != t_start + H) > 0          # ... so h is not the constant 0.002
    assert np.array_equal(ours["src.y"][1:], (0.0 + (k - 1) * H) + H)  # the master
    mismatches = int(np.count_nonzero(y != ours["src.y"]))
    print(f"\nlibcosim vs master time arguments: t + h differs at {mismatches} of {n} steps, "
          f"by at most {np.max(np.abs(y - ours['src.y'])):.1e} s")
    assert 0 < mismatches < n


# ----------------------------------------------------------------- each FMU alone
# model: (SSD connectors, start values, steps); the controller alone has no plant to close its
# loop, so a constant reference makes it integrate without bound (it diverges at 0.072 s): 20 steps
ALONE = {
    "SignalSource": ([("y", "output"), ("y_next", "output")], {"amplitude": 0.5, "start_time": 0.5}, 500),
    "MotorPlant": ([("u", "input"), ("d", "input"), ("theta", "output"), ("omega", "output"),
                    ("theta_enc", "output"), ("theta_meas", "output")], {"u": 0.1, "d": 0.02}, 500),
    "TransportDelay": ([("u", "input"), ("y", "output")], {"u": 1.0}, 500),
    "BilateralController": ([("yr", "input"), ("yr_next", "input"), ("u_s", "output"), ("u_I", "output"),
                             ("status", "output")], {"yr": 0.1, "yr_next": 0.1}, 20),
}


@pytest.mark.parametrize("model", sorted(ALONE))
def test_each_fmu_alone_in_libcosim(built_fmus, tmp_path, model):
    """The FMU exactly as built (not the copy), alone in a one-component SSP: libcosim steps it
    without an error and gets the master's numbers."""
    connectors, values, steps = ALONE[model]
    b = SSDBuilder(model)
    b.component("x", f"resources/{model}.fmu",
                [(n, k, "Integer" if n == "status" else "Real") for n, k in connectors])
    b.experiment(start=0.0, stop=steps * H, step=H, osp_step=H)
    d = b.write_dir(tmp_path / model, {f"resources/{model}.fmu": built_fmus / f"{model}.fmu"})
    with load_system(d, overrides={f"x.{k}": v for k, v in values.items()}) as s:
        ours = simulate_system(s, coupling="jacobi")
        starts = start_value_table(s, "jacobi")
    theirs = run_libcosim(d, starts, steps)
    assert theirs["error"] is None and theirs["ok"], theirs["error"]
    diff = libcosim_difference(ours, theirs)
    assert diff and max(diff.values()) <= 1e-12, diff
    moved = [k for k in diff if np.ptp(ours[k]) > 0]
    assert moved, "nothing moved: the check would be vacuous"
