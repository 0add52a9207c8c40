"""The project's closed loop with the native FMUs: dist/bilateral-native.ssp (all four native) and
the pythonfmu archive with only the native controller swapped in, through the project's master
and libcosim, against the pythonfmu archive."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

from bilateral.cosim import load_system, simulate_system

H = 0.002
N = 2500  # 5 s


@pytest.fixture(scope="module")
def archives(built_fmus, tmp_path_factory):
    py, nat = built_fmus / "bilateral.ssp", built_fmus / "bilateral-native.ssp"
    mixed = tmp_path_factory.mktemp("mixed") / "bilateral-native-controller.ssp"
    with zipfile.ZipFile(py) as zin, zipfile.ZipFile(mixed, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "resources/BilateralController.fmu":
                data = (built_fmus / "native" / "BilateralController.fmu").read_bytes()
            zout.writestr(item, data)
    return {"pythonfmu": py, "native": nat, "native-controller": mixed}


def _run(archive, parameter_set, coupling="jacobi"):
    """The rows of the run (up to the divergence, where the paper's literal design diverges)."""
    from bilateral.cosim.errors import Diverged

    with load_system(archive, parameter_set=parameter_set) as s:
        try:
            return simulate_system(s, coupling=coupling, stop=N * H, logging_on=False)
        except Diverged as exc:
            return exc.result


def test_native_archive_holds_the_native_fmus(archives, built_fmus):
    with zipfile.ZipFile(archives["native"]) as zn, zipfile.ZipFile(archives["pythonfmu"]) as zp:
        assert sorted(zn.namelist()) == sorted(zp.namelist())
        for name in zn.namelist():
            if name.endswith(".fmu"):
                md = zipfile.ZipFile(io.BytesIO(zn.read(name))).read("modelDescription.xml")
                assert b'needsExecutionTool="false"' in md, name
            else:
                assert zn.read(name) == zp.read(name), name  # the same SSD and parameter sets


@pytest.mark.parametrize("parameter_set", ["noise-free", "paper-bilateral"])
@pytest.mark.parametrize("which", ["native", "native-controller"])
def test_master_runs_the_native_loop_with_the_pythonfmu_results(archives, which, parameter_set):
    ref = _run(archives["pythonfmu"], parameter_set)
    got = _run(archives[which], parameter_set)
    assert got.dtype.names == ref.dtype.names and len(got) == len(ref)
    assert len(ref) == N + 1 if parameter_set == "noise-free" else len(ref) > 20
    assert float(np.ptp(ref["scan_mirror.theta"])) > (0.5 if parameter_set == "noise-free" else 0.0)
    worst = max(float(np.max(np.abs(got[n] - ref[n]))) for n in ref.dtype.names)
    assert worst == 0.0, worst


@pytest.mark.parametrize("parameter_set", ["noise-free", "robust-bilateral"])
def test_libcosim_runs_the_native_archive_with_the_masters_results(archives, tmp_path, parameter_set):
    """libcosim on the native archive's ``<set>.ssd`` as shipped (nothing set from outside) = the
    master's Jacobi run of ``--parameter-set <set>`` (tests/test_project_libcosim.py does the same for
    the pythonfmu archive)."""
    from benchmarks.bench_cosim import libcosim_difference, run_libcosim

    zipfile.ZipFile(archives["native"]).extractall(tmp_path)
    ours = _run(archives["native"], parameter_set)
    theirs = run_libcosim(tmp_path / f"{parameter_set}.ssd", {}, len(ours) - 1)
    assert theirs["error"] is None and theirs["ok"], theirs["error"]
    diff = libcosim_difference(ours, theirs)
    assert max(diff.values()) <= 1e-9, max(diff, key=diff.get)
