"""dist/BilateralLoop.fmu: the closed loop as one FMU (bilateral.fmi.loop, built by build_fmu.py with
fmu-manipulation-toolbox), run by ``fmpy simulate`` as a user runs it, against the master on the SSP.

The embedded FMUs are the ones of ``built_fmus`` (build_fmu.LOOP_FMUS: the pythonfmu edition until
the native one is built there).  Runs are 1 s (500 steps): the machine is shared.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from benchmarks.bench_loop import embeds_python
from bilateral import project
from bilateral.cosim import Diverged, load_system, simulate_system

pytest.importorskip("fmu_manipulation_toolbox")

STOP = 1.0


@pytest.fixture(scope="module")
def loop(built_fmus):
    import build_fmu

    return build_fmu.build_loop_fmu(built_fmus, verbose=False)


def _fmpy_simulate(loop, tmp_path, name, stop=STOP):
    """``fmpy simulate BilateralLoop.fmu --output-interval 0.002 [--start-values $(cat <set>.txt)]``."""
    from fmpy.util import read_csv

    values = (loop.parent / "BilateralLoop" / f"{name}.txt").read_text().split()
    assert values  # never empty: --start-values needs a pair
    out = tmp_path / f"{name}.csv"
    cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(loop), "--output-interval", "0.002",
           "--stop-time", repr(stop), "--output-file", str(out), "--start-values", *values]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if p.returncode == -6 and embeds_python(loop) and out.is_file():
        # pythonfmu 0.7's library destructor corrupts the heap at process exit, after the CSV is
        # written (fmi-facts; the native edition has no such FMU): the result is complete
        print(f"\n(fmpy simulate aborted at exit after writing {out.name}: pythonfmu's destructor)")
    else:
        assert p.returncode == 0, p.stderr[-2000:]
    return read_csv(str(out))


@pytest.fixture(scope="module")
def reference_ssp(built_fmus):
    """The project's SSP archive of the FMUs the loop embeds (build_fmu.LOOP_FMUS): dist/bilateral.ssp
    for the pythonfmu edition, else the same archive packed with the native FMUs."""
    import build_fmu

    if build_fmu.LOOP_FMUS == ".":
        return built_fmus / "bilateral.ssp"
    return project.write_archive(built_fmus / build_fmu.LOOP_FMUS)


def _master(ssp, name, stop=STOP):
    """``bilateral simulate SSP --parameter-set <name>`` (its default coupling, Gauss-Seidel)."""
    with load_system(ssp, parameter_set=name) as s:
        try:
            return simulate_system(s, stop=stop), None
        except Diverged as exc:
            return exc.result, exc


def test_fmpy_validates_the_loop_fmu(loop):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(loop)) == []


def test_the_interface(loop):
    """Parameters and outputs named as in the SSP; defaults = the robust-bilateral experiment; the
    description it was built from is the project's SSP (same connections)."""
    import fmpy
    from fmpy.ssp.ssd import read_ssd

    md = fmpy.read_model_description(str(loop))
    v = {x.name: x for x in md.modelVariables}
    for name in ("scan_mirror.theta", "detector.theta", "controller.u_s", "controller.u_I", "controller.status",
                 "controller.d_hat_s", "reference.y"):
        assert v[name].causality == "output", name
    for name in ("reference.amplitude", "reference.kind", "disturbance_s.amplitude", "scan_mirror.meas_noise_std",
                 "scan_mirror.K", "detector.tau", "controller.preset", "controller.beta", "controller.k1_s"):
        assert v[name].causality == "parameter", name
    assert not [x for x in md.modelVariables if x.causality == "local"]
    assert v["controller.preset"].start == "2"  # robust
    assert "controller.delay" not in v  # fixed by the loop's delays and its coupling
    assert (md.defaultExperiment.stopTime, md.defaultExperiment.stepSize) == ("10.0", "0.002")
    with zipfile.ZipFile(loop) as zf:
        desc = json.loads(zf.read("documentation/BilateralLoop.json"))
    ssd = read_ssd(str(loop.parent / "bilateral.ssp"))
    ssp_links = sorted([c.startElement, c.startConnector, c.endElement, c.endConnector] for c in ssd.system.connections)
    assert sorted([a[:-4], b, c[:-4], d] for a, b, c, d in desc["link"]) == ssp_links
    assert desc["sequential"] is True


@pytest.mark.parametrize("name,stop", [("robust-bilateral", STOP), ("noise-free", STOP), ("paper-bilateral", 0.05)])
def test_fmpy_simulate_equals_the_master_bit_for_bit(loop, reference_ssp, tmp_path, name, stop):
    """Every output at every step, noisy sets included (robust-bilateral, the default, and paper-bilateral,
    up to 0.05 s: it diverges at 0.052 s)."""
    theirs = _fmpy_simulate(loop, tmp_path, name, stop)
    ours, stopped = _master(reference_ssp, name, stop)
    n = len(ours)
    assert stopped is None and len(theirs) == n
    assert np.array_equal(theirs["time"], ours["time"])
    worst = {k: float(np.max(np.abs(theirs[k][:n].astype(float) - ours[k].astype(float))))
             for k in theirs.dtype.names}
    print(f"\n{name}: {n} rows: max |fmpy simulate loop - master| = {max(worst.values())}")
    assert max(worst.values()) == 0.0, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    assert len(theirs.dtype.names) == 28 and float(np.ptp(ours["scan_mirror.theta"])) > 0.0


def test_a_diverging_set_stops_the_loop_fmu(loop):
    """paper-bilateral diverges at 0.052 s: the controller returns fmi2Discard, which the toolbox's
    container reports as fmi2Error (its runtime; fmpy then raises instead of returning the rows)."""
    import fmpy
    from fmpy.fmi1 import FMICallException

    values = (loop.parent / "BilateralLoop" / "paper-bilateral.txt").read_text().split()
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
        fmpy.simulate_fmu(str(loop), stop_time=0.1, output_interval=0.002,
                          start_values=dict(zip(values[::2], values[1::2])))


def test_every_shipped_set_is_one_start_values_file_away(loop, built_fmus):
    """The loop FMU's defaults plus ``BilateralLoop/<set>.txt`` are the set's values, as the master resolves
    them, for every parameter of the loop FMU (the others are equal in every set: checked at build)."""
    import fmpy

    from bilateral.cosim.system import parse_value

    md = fmpy.read_model_description(str(loop))
    params = {x.name: x for x in md.modelVariables if x.causality == "parameter"}
    for name in project.PARAMETER_SETS:
        values = {k: parse_value(params[k], x, k) for k, x in (line.split() for line in
                  (loop.parent / "BilateralLoop" / f"{name}.txt").read_text().splitlines())}
        with load_system(built_fmus / "bilateral.ssp", parameter_set=name) as s:
            starts = s.start_values("gauss-seidel")
        given = {f"{c}.{k}": x[0] for c, d in starts.items() for k, x in d.items()}
        for k in project.parameter_set_parameters(name):
            if k in params:
                expected = values.get(k, parse_value(params[k], params[k].start, k))
                assert expected == given[k], (name, k)


def test_the_initialization_order_is_checked(built_fmus):
    """The toolbox cuts a loop before its first FMU in the configuration: the SSD's order cuts it before
    the delays and the plants only (their outputs at t0 do not read their inputs), so the controller
    starts on the loop's values; with the controller first, the cut would fall before it."""
    from bilateral.fmi.loop import initialization_cuts

    with load_system(built_fmus / "bilateral.ssp") as s:
        order = [c.name for c in s.order("gauss-seidel")]
        assert order[-1] == "controller"
        assert initialization_cuts(s, order) == ["delay_s", "delay_I", "scan_mirror", "detector"]
        assert initialization_cuts(s, ["controller"] + order[:-1])[0] == "controller"


def test_cross_check_material_reproduces(loop):
    """BilateralLoop_ref.csv from the FMU as shipped (its defaults): fmpy's validate_result passes on a re-run."""
    from fmpy.util import read_csv

    from bilateral.fmi.crosscheck import check, write

    write(loop.parent, ["BilateralLoop"])
    ref = read_csv(loop.parent / "BilateralLoop_ref.csv")
    assert 1 <= len(ref.dtype.names) - 1 <= 10 and not (loop.parent / "BilateralLoop_in.csv").exists()
    assert check(loop.parent, "BilateralLoop") == 0.0
