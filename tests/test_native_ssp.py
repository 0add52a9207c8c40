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


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_three_loops_give_the_same_bits_on_the_native_archive(archives, coupling):
    """The compiled, generated and reference loops on the native archive, 1 s: the noise-free set,
    the robust mode (noise) and the paper's set (diverges): the same rows, the same stop."""
    from bilateral.cosim.errors import Diverged

    for name in ("noise-free", "robust-bilateral", "paper-bilateral"):
        runs = []
        with load_system(archives["native"], parameter_set=name) as s:
            for loop in ("compiled", "generated", "reference"):
                try:
                    r, why = simulate_system(s, stop=1.0, coupling=coupling, loop=loop, logging_on=False), None
                except Diverged as exc:
                    r, why = exc.result, str(exc)
                runs.append((r.dtype, r.tobytes(), why))
        assert runs[0] == runs[1] == runs[2], name
        assert (runs[0][2] is None) == (name != "paper-bilateral")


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


def test_loaded_libraries_are_kept_between_runs_of_a_system_and_change_no_bit(archives, monkeypatch):
    """cosim.instances keeps every FMU's loaded library for the next run of its system: the second
    run of the native archive loads no library, and its rows equal, bit for bit, the first run's
    and a run that loads and unloads every library (KEEP_LOADED_LIBRARIES off); a run between them
    with other start values leaves nothing behind in the libraries; close unloads the pool."""
    from bilateral.cosim import instances
    from bilateral.sweep.worker import _Applied

    loads, load = [], instances.FMU2Slave

    def counted(**kw):
        loads.append(kw["instanceName"])
        return load(**kw)

    monkeypatch.setattr(instances, "FMU2Slave", counted)
    stop = 200 * H
    with load_system(archives["native"], parameter_set="robust-bilateral") as s:
        first = simulate_system(s, stop=stop, logging_on=False)
        n = len(loads)
        assert n == len(s.components)
        with _Applied(s, {"scan_mirror.model": 1, "scan_mirror.K": 0.8}):  # a campaign's sample
            other = simulate_system(s, stop=stop, logging_on=False)
        again = simulate_system(s, stop=stop, logging_on=False)
        assert len(loads) == n  # no library loaded for the later runs
        assert not np.array_equal(other["scan_mirror.theta"], first["scan_mirror.theta"])
        monkeypatch.setattr(instances, "KEEP_LOADED_LIBRARIES", False)
        reloaded = simulate_system(s, stop=stop, logging_on=False)
        assert len(loads) == n  # (the pooled ones first)
        reloaded2 = simulate_system(s, stop=stop, logging_on=False)
        assert len(loads) == 2 * n
        assert s in instances._POOLS
    assert s not in instances._POOLS  # close unloaded them
    for rows in (again, reloaded, reloaded2):
        assert rows.tobytes() == first.tobytes()
