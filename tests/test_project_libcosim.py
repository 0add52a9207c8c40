"""A second FMI engine: the project's SSP (dist/bilateral.ssp) in libcosim, against the master's
``jacobi`` coupling (the same fixed-step Jacobi algorithm).

libcosim runs in subprocesses (benchmarks/bench_cosim.py: ``run_libcosim``); libcosimpy is in the
test extra: a missing one fails the import.  What libcosim needs, found here (docs/cosim.md, "libcosim"):

- it takes an ``xmlns:osp`` declaration on ``osp:Algorithm`` for an algorithm ("Unknown
  algorithm: <xmlattr>"), so the committed SSD declares the namespace on its root element;
- it leaves Enumeration variables out of its model, so the enumeration parameters (plant model,
  signal kinds, controller options) cannot be set;
- it applies only component-level bindings with bare names (not our system-level binding and
  not our CouplingOffset).

So the tests run a libcosim-friendly copy of the archive (``libcosim_copy``: the namespace
declared on the root, Enumeration declared as Integer in each modelDescription, binaries and
everything else untouched) and hand libcosim the master's resolved start values for Jacobi
(``System.start_values("jacobi")``) through its initial-value API.  That API rather than
component-level .ssv files: the values are then exactly the ones the master sets (bindings,
parameter set, --set and CouplingOffset resolved once, by the code under comparison), and the
copy changes nothing but what libcosim cannot read.
"""

from __future__ import annotations

from dataclasses import replace

import libcosimpy  # noqa: F401  (the test extra: a missing one must fail)
import numpy as np
import pytest

from benchmarks.bench_cosim import (libcosim_copy, libcosim_difference, libcosim_fmu, libcosim_ssd,
                                    run_libcosim, start_value_table)
from bilateral.cosim import load_system, simulate_system
from bilateral.cosim import project
from bilateral.cosim.testing import SSDBuilder
from bilateral.sim import scenarios as sc

pytestmark = pytest.mark.slow  # libcosim over the 10 s project runs

H = 0.002
N = 5000  # 10 s
TOL = 1e-9


@pytest.fixture(scope="module")
def archive(built_fmus):
    return built_fmus / "bilateral.ssp"


@pytest.fixture(scope="module")
def copy(archive, tmp_path_factory):
    return libcosim_copy(archive, tmp_path_factory.mktemp("libcosim") / "ssp")


def _both(archive, copy, parameter_set, steps=N):
    with load_system(archive, parameter_set=parameter_set) as s:
        ours = simulate_system(s, coupling="jacobi", stop=steps * H)
        starts = start_value_table(s, "jacobi")
    theirs = run_libcosim(copy, starts, steps)
    assert theirs["error"] is None and theirs["ok"], theirs["error"]
    return ours, theirs


# ------------------------------------------------------------------- the copy
def test_the_copy_changes_only_what_libcosim_cannot_read(archive, copy):
    import zipfile

    with zipfile.ZipFile(archive) as zf:
        members = sorted(i.filename for i in zf.infolist() if not i.is_dir())
        ssd = zf.read("SystemStructure.ssd").decode()
        fmu = zf.read("resources/MotorPlant.fmu")
    assert sorted(p.relative_to(copy).as_posix() for p in copy.rglob("*") if p.is_file()) == members
    fixed = (copy / "SystemStructure.ssd").read_text()
    assert fixed == ssd  # the committed SSD already declares the osp namespace on its root
    assert libcosim_ssd(fixed) == fixed
    _, retyped = libcosim_fmu(fmu)
    assert retyped == ["model"]
    with load_system(copy, parameter_set="noise-free") as a, load_system(archive, parameter_set="noise-free") as b:
        # the master reads the copy as the archive: same start values (the retyped variables as Integer)
        va, vb = a.start_values("jacobi"), b.start_values("jacobi")
        assert {c: {k: v[0] for k, v in d.items()} for c, d in va.items()} == \
            {c: {k: v[0] for k, v in d.items()} for c, d in vb.items()}


def test_the_committed_ssd_loads_in_libcosim(archive, tmp_path):
    import zipfile

    d = tmp_path / "orig"
    zipfile.ZipFile(archive).extractall(d)
    r = run_libcosim(d, {}, 1)
    assert r["error"] is None, r["error"]


# --------------------------------------------------------------- the closed loop
@pytest.mark.parametrize("parameter_set", ["noise-free", "paper-unilateral"])
def test_libcosim_equals_the_master_in_jacobi(archive, copy, parameter_set):
    """10 s at 2 ms, every output of every FMU at every step: libcosim = the master's jacobi."""
    ours, theirs = _both(archive, copy, parameter_set)
    assert len(theirs["series"]) == len(ours.dtype.names) - 1  # every recorded output
    diff = libcosim_difference(ours, theirs)  # also checks the step numbers 0 .. N
    worst = max(diff, key=diff.get)
    print(f"\n{parameter_set}: max |libcosim - master jacobi| = {diff[worst]:.2e} ({worst})")
    assert diff[worst] <= TOL
    # the same time stamps: step j at t_j; and the same row 0 (initialization) bit for bit
    t_ns = np.asarray(theirs["series"]["controller.u_s"]["time_ns"])
    assert np.array_equal(t_ns, np.arange(N + 1) * 2_000_000)
    assert np.max(np.abs(t_ns * 1e-9 - ours["time"])) < 1e-12
    assert all(theirs["series"][k]["values"][0] == ours[k][0] for k in theirs["series"])
    assert float(np.ptp(ours["scan_mirror.theta"])) > 0.5


def test_libcosim_is_bit_for_bit_on_a_time_independent_loop(archive, copy, tmp_path):
    """A step reference, no disturbance, noise 0.01 (seeded): nothing in the loop evaluates a
    function of t, and libcosim and the master agree bit for bit."""
    spec = replace(sc.SCENARIOS["bilateral-step"]["bilateral"][1], noise=0.01, structure="unilateral",
                   disturbances=(sc.ZERO, sc.ZERO))
    ssv = tmp_path / "step-no-disturbance.ssv"
    ssv.write_text(project.ssv_text(ssv.stem, project.parameters_for(spec)))
    ours, theirs = _both(archive, copy, ssv)
    diff = libcosim_difference(ours, theirs)
    assert max(diff.values()) == 0.0
    assert float(np.ptp(ours["scan_mirror.theta"])) > 0.5


@pytest.fixture(scope="module")
def time_source(built_fmus, tmp_path_factory):
    # (built_fmus first: pythonfmu must be imported from site-packages before any FMU runs)
    from bilateral.cosim.testing import build_test_fmus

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
