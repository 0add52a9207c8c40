"""dist/BilateralLoop.fmu: the closed loop as one FMU (bilateral.build.loop, built by build_fmu.py: the
native models of ``built_fmus/native`` in the generic system engine, native/system), run by ``fmpy
simulate`` as a user runs it and by the plain C test host, against the master on the SSP.

Runs are 1 s (500 steps) or shorter: the machine is shared.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_loop import embeds_python
from bilateral import project
from bilateral.cosim import Diverged, load_system, simulate_system

STOP = 1.0
#: the outputs the C host compares (Real)
HOST_OUTPUTS = ("scan_mirror.theta", "detector.theta", "controller.u_s", "controller.u_I", "controller.d_hat_s")


@pytest.fixture(scope="module")
def loop(loop_fmu):
    return loop_fmu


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
    """The project's SSP archive of the FMUs the loop embeds (bilateral.build.dist.LOOP_FMUS): dist/bilateral.ssp
    for the pythonfmu edition, else the same archive packed with the native FMUs."""
    from bilateral.build import dist

    if dist.LOOP_FMUS == ".":
        return built_fmus / "bilateral.ssp"
    return project.write_archive(built_fmus / dist.LOOP_FMUS)


def _master(ssp, name, stop=STOP):
    """``bilateral simulate SSP --parameter-set <name>`` (its default coupling, Gauss-Seidel)."""
    with load_system(ssp, parameter_set=name) as s:
        try:
            return simulate_system(s, stop=stop), None
        except Diverged as exc:
            return exc.result, exc


def test_fmpy_validates_the_loop_fmu_and_fmutool_checks_it(loop):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(loop)) == []
    fmutool = Path(sys.executable).parent / "fmutool"
    if fmutool.is_file():
        p = subprocess.run([str(fmutool), "-input", str(loop), "-check"], capture_output=True, text=True, timeout=300)
        assert "No semantic error" in p.stdout + p.stderr and "compliant with FMI-2.0" in p.stdout + p.stderr


def test_the_interface(loop, built_fmus, reference_ssp):
    """Parameters and outputs named as in the SSP; defaults = the robust-bilateral experiment; the
    description it was built from is the project's SSP (same connections)."""
    import fmpy
    from fmpy.ssp.ssd import read_ssd

    md = fmpy.read_model_description(str(loop))
    v = {x.name: x for x in md.modelVariables}
    with load_system(reference_ssp) as s:
        s_models = {c.name: c.model_description.modelName for c in s.components}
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
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.canHandleVariableCommunicationStepSize
    # every variable declared as its component declares it (type, range, unit, variability, description)
    for name, x in v.items():
        comp, var = name.split(".", 1)
        model = s_models[comp]
        theirs = {y.name: y for y in fmpy.read_model_description(str(built_fmus / "native" / f"{model}.fmu")).modelVariables}[var]
        assert (x.type, x.min, x.max, x.unit, x.variability, x.description, x.causality) == \
            (theirs.type, theirs.min, theirs.max, theirs.unit, theirs.variability, theirs.description, theirs.causality), name
    ssd = read_ssd(str(loop.parent / "bilateral.ssp"))
    ssp_links = sorted([c.startElement, c.startConnector, c.endElement, c.endConnector] for c in ssd.system.connections)
    from bilateral.build import loop as loop_mod

    with load_system(reference_ssp) as s:  # the table compiled in: the SSP's connections and order
        tab = loop_mod.table(s, [])
        comps = [c["name"] for c in tab["components"]]
        names = {(i, x.valueReference): n for i, c in enumerate(s.components) for n, x in c.variables.items()}
        links = sorted([comps[src], names[(src, svr)], c["name"], names[(i, dvr)]]
                       for i, c in enumerate(tab["components"]) for src, svr, dvr, *_ in c["inputs"])
        assert [comps[i] for i in tab["order"]] == [c.name for c in s.order("gauss-seidel")]
    assert links == ssp_links
    with zipfile.ZipFile(loop) as zf:  # the table compiled in is the one generated from the SSP
        assert "bl_system.c" in {n.split("/")[-1] for n in zf.namelist() if n.startswith("sources/")}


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


def test_a_diverging_set_is_a_discard_and_fmpy_keeps_the_rows(loop, reference_ssp, tmp_path):
    """paper-bilateral diverges: the loop's doStep returns fmi2Discard with the controller's reason logged,
    fmi2Terminated is true, the outputs keep their values at the last successful time; ``fmpy simulate``
    (the process) then keeps every row computed so far (and samples that time once more), equal to the
    master's rows bit for bit."""
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime, fmi2Terminated

    import fmu_host as host

    theirs = _fmpy_simulate(loop, tmp_path, "paper-bilateral", 0.2)
    ours, stopped = _master(reference_ssp, "paper-bilateral", 0.2)
    assert stopped is not None and 0.0 < stopped.time < 0.2
    n = len(ours)
    assert len(theirs) == n + 1 and theirs["time"][-1] == theirs["time"][-2] == ours["time"][-1]
    for k in ours.dtype.names:
        assert np.array_equal(theirs[k][:n], ours[k]), k
        assert theirs[k][-1] == theirs[k][-2], k  # the last successful point, sampled again
    # the calls themselves: Discard with the reason logged, terminated, the outputs at the last successful time
    md = fmpy.read_model_description(str(loop))
    vr = {v.name: v for v in md.modelVariables}
    messages = []
    host.add_listener(lambda inst, status, cat, msg: messages.append((inst, status, msg)) if inst == "diverging" else None)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(loop), unzipdir=str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="diverging")
    fmu.instantiate(loggingOn=False, callbacks=host.callbacks())
    values = (loop.parent / "BilateralLoop" / "paper-bilateral.txt").read_text().split()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, text in zip(values[::2], values[1::2]):
        x = vr[name]
        if x.type == "Real":
            fmu.setReal([x.valueReference], [float(text)])
        else:
            fmu.setInteger([x.valueReference], [int(text)])
    fmu.exitInitializationMode()
    t = 0.0
    with pytest.raises(FMICallException) as refused:
        while t < 0.2:
            fmu.doStep(t, 0.002)
            t = t + 0.002
    assert refused.value.status == 2  # fmi2Discard
    assert fmu.getBooleanStatus(fmi2Terminated) and fmu.getRealStatus(fmi2LastSuccessfulTime) == t
    assert fmu.getReal([vr["scan_mirror.theta"].valueReference]) == [float(ours["scan_mirror.theta"][-1])]
    assert fmu.getInteger([vr["controller.status"].valueReference]) == [0]  # as at the last successful time
    fmu.terminate()
    fmu.freeInstance()
    assert [m for m in messages if m[1] == 2 and "refused: controller: controller diverged at t = " in m[2]], messages


def test_every_shipped_set_is_one_start_values_file_away(loop, built_fmus):
    """The loop FMU's defaults plus ``BilateralLoop/<set>.txt`` are the set's values, as the master resolves
    them, for every parameter of the loop FMU (the others are equal in every set: checked at build)."""
    import fmpy

    from bilateral.cosim.values import parse_value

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


def test_cross_check_material_reproduces(loop):
    """BilateralLoop_ref.csv from the FMU as shipped (its defaults): fmpy's validate_result passes on a re-run."""
    from fmpy.util import read_csv

    from bilateral.build.crosscheck import check, write

    write(loop.parent, ["BilateralLoop"])
    ref = read_csv(loop.parent / "BilateralLoop_ref.csv")
    assert 1 <= len(ref.dtype.names) - 1 <= 10 and not (loop.parent / "BilateralLoop_in.csv").exists()
    assert check(loop.parent, "BilateralLoop") == 0.0


# ------------------------------------------------------------------ the plain C host (no Python)
def _host_run(fmu, ident, steps, name="c", sets=()):
    """host lines: instantiate ``ident``, the ``sets`` (host lines), initialize, read, ``steps`` x (step, read)."""
    outs = " ".join(str(fmu.vr(n)) for n in HOST_OUTPUTS)
    lines = [f"inst {ident} {name} {fmu.guid} {fmu.uri} 0", f"setup {ident} 0.0", f"enter {ident}", *sets,
             f"exit {ident}", f"getr {ident} {outs}"]
    for k in range(steps):
        lines += [f"step {ident} {k * 0.002!r} 0.002", f"getr {ident} {outs}"]
    return lines


def _rows(answer, lines, ident):
    """The values of every ``getr <ident>`` (each command answers one "= ..." line)."""
    cmds = [line for line in lines if line and not line.startswith("#")]
    assert len(answer.results) == len(cmds), answer.stdout[-2000:]
    return [[float(x) for x in r.split()[1:]] for c, r in zip(cmds, answer.results) if c.startswith(f"getr {ident} ")]


@pytest.fixture(scope="module")
def cloop(loop, tmp_path_factory):
    from native_host import Fmu

    return Fmu.open(loop, tmp_path_factory.mktemp("loop_c"))


def test_the_c_host_runs_it_as_the_master_with_no_python(c_host, cloop, reference_ssp):
    """The loop FMU in the plain C host (no Python in its process): the master's rows bit for bit; two
    instances stepped in turn stay independent; a saved state (and its serialized copy) restored gives
    the same steps again, bit for bit."""
    from native_host import run_host

    steps = 100
    other = [cloop.set_line(2, "reference.amplitude", 0.25), cloop.set_line(2, "scan_mirror.meas_noise_seed", 7)]
    lines = [*(f"load {i} {cloop.binary}" for i in range(5)), "maps", *_host_run(cloop, 0, steps)]
    # two instances in turn, then the second one alone
    a, b = _host_run(cloop, 1, steps, "one"), _host_run(cloop, 2, steps, "two", other)
    head = 5 + len(other)  # inst .. first getr of the second
    lines += a[:6] + b[:head]
    for k in range(steps):
        lines += a[6 + 2 * k:8 + 2 * k] + b[head + 2 * k:head + 2 + 2 * k]
    lines += _host_run(cloop, 3, steps, "alone", [x.replace("seti 2", "seti 3").replace("setr 2", "setr 3")
                                                 for x in other])
    # FMU state: save at 50 steps, 30 steps, restore, the same 30 steps; then through serialization
    outs = " ".join(str(cloop.vr(n)) for n in HOST_OUTPUTS)
    lines += [*_host_run(cloop, 4, 50, "state"), "save 4 0"]
    for rnd in range(3):
        lines += [f"# round {rnd}"] + [x for k in range(50, 80) for x in (f"step 4 {k * 0.002!r} 0.002", f"getr 4 {outs}")]
        lines += ["restore 4 0"] if rnd == 0 else ["roundtrip 4 0", "restore 4 0"] if rnd == 1 else []
    lines += [f"free {i}" for i in range(5)]
    ans = run_host(c_host, lines, timeout=300)
    assert ans.returncode == 0 and ans.allocs == 0, ans.stderr[-2000:]
    assert ans.results[5] == "none"  # no libpython in the host's process
    assert not [s for s, _, _ in ans.logs if s >= 2], ans.logs[:5]
    ours, _ = _master(reference_ssp, "robust-bilateral", steps * 0.002)
    master = [[float(ours[n][k]) for n in HOST_OUTPUTS] for k in range(steps + 1)]
    rows = {i: _rows(ans, lines, i) for i in range(5)}
    assert rows[0] == master
    assert rows[1] == master  # stepped in turn with another instance of other values
    assert rows[2] == rows[3] != master
    saved = rows[4][51:]
    assert len(saved) == 90 and saved[:30] == saved[30:60] == saved[60:] and rows[4][:51] == master[:51]


def test_the_c_host_runs_it_clean_under_address_and_undefined_sanitizers(cloop, tmp_path):
    """The loop FMU's own sources/ and the host, both built with -fsanitize=address,undefined: a run, a
    refused value, a step that is no multiple of 2 ms, a state round trip, a diverging set (Discard) and
    free; no report, no block left."""
    from native_host import SANITIZE, SANITIZER_ENV, compile_host, run_host, sanitized_copy

    asan = sanitized_copy(cloop, tmp_path)
    host = compile_host(tmp_path / "host-asan", SANITIZE)
    paper = (cloop.path.parent / "BilateralLoop" / "paper-bilateral.txt").read_text().split()
    diverging = [asan.set_line(1, k, float(x) if asan.vars[k].type == "Real" else int(x))
                 for k, x in zip(paper[::2], paper[1::2])]
    lines = [f"load 0 {asan.binary}", f"load 1 {asan.binary}", *_host_run(asan, 0, 30),
             asan.set_line(0, "reference.amplitude", float("nan")), asan.set_line(0, "scan_mirror.K", 1.0),
             "save 0 0", "roundtrip 0 0", "restore 0 0", "step 0 0.06 0.002", "free 0",
             *_host_run(asan, 0, 0, "odd"), "step 0 0.0 0.003", "free 0",
             *_host_run(asan, 1, 60, "paper", diverging), "free 1"]
    ans = run_host(host, lines, env=SANITIZER_ENV, timeout=300)
    assert ans.returncode == 0, ans.stderr[-3000:]
    assert "runtime error" not in ans.stderr and "AddressSanitizer" not in ans.stderr, ans.stderr[-3000:]
    assert ans.allocs == 0
    msgs = [m for _, _, m in ans.logs]
    assert any("reference.amplitude = nan refused" in m for m in msgs), msgs
    assert any("scan_mirror.K is a fixed parameter" in m for m in msgs), msgs
    assert any("not a whole multiple of the system's step" in m for m in msgs), msgs
    assert any("refused: controller: controller diverged" in m for m in msgs), msgs
    assert "2" in ans.results  # the Discard of the diverging step


def test_the_engine_knows_nothing_of_the_application(built_fmus):
    """native/system is generic: no model, component or variable name of the project in it."""
    from bilateral import project
    from bilateral.build.loop import ENGINE

    import re

    with load_system(built_fmus / "bilateral-native.ssp") as s:
        names = [c.name for c in s.components]  # and the models' own identifiers (meas_noise_std, ...)
        names += [v for c in s.components for v in c.variables if "_" in v or any(ch.isdigit() for ch in v)]
    # a name as the application's code would write it ("value reference" is FMI, not the component)
    words = [rf"\b{re.escape(w)}\b" for w in (*project.FMUS, *names, "bilateral", "motor", "servo", "theta", "omega")
             if w != "reference"]
    words += [r'"reference"', r"\breference\."]
    for path in ENGINE:
        text = path.read_text()
        assert not [w for w in words if re.search(w, text, re.IGNORECASE)], path


def test_the_loop_is_built_only_from_the_native_fmus_own_sources(built_fmus):
    """The builder compiles the models' sources into the loop only if they are the very sources of the
    FMUs it reads (the SSP's components): a stale FMU is refused."""
    from bilateral.build.loop import _same_sources

    fmu = built_fmus / "native" / "TransportDelay.fmu"
    with zipfile.ZipFile(fmu) as zf:
        ours = {n[len("sources/"):]: zf.read(n) for n in zf.namelist() if n.startswith("sources/")}
    _same_sources(fmu, ours)
    ours["transport_delay.c"] += b"\n"
    with pytest.raises(ValueError, match="transport_delay.c"):
        _same_sources(fmu, ours)


def test_a_communication_step_of_several_loop_steps(loop, reference_ssp):
    """doStep(t, 5 h) is five steps of the loop: fmpy with --output-interval 0.01 (or its default, 20 ms
    for the 10 s experiment) gets every fifth row of the master; a step that is no multiple is refused."""
    import fmpy

    ours, _ = _master(reference_ssp, "robust-bilateral", 0.2)
    theirs = fmpy.simulate_fmu(str(loop), stop_time=0.2, output_interval=0.01)
    assert len(theirs) == 21
    for k in theirs.dtype.names:
        assert np.array_equal(theirs[k], ours[k][::5]), k


def test_tunable_parameters_reach_their_component_at_the_next_step(loop):
    """A tunable parameter of the loop set while running is applied by its component at the next doStep
    (the reference's amplitude: the sine at the new amplitude; the controller's beta: its retune, the
    run goes on); a fixed one is refused where it is set."""
    import math

    from fmpy.fmi1 import FMICallException

    from fmu_host import Instance

    with Instance(loop) as m:
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        m.fmu.exitInitializationMode()
        for _ in range(10):
            assert m.step(0.002) == 0
        m.set(**{"reference.amplitude": 0.25, "controller.beta": 0.5})
        assert m.step(0.002) == 0
        assert m.get("reference.y") == [0.25 * math.sin(2 * math.pi * 0.022)]
        with pytest.raises(FMICallException):
            m.set(**{"scan_mirror.K": 1.0})
        assert m.step(0.002) == 0


def _components(fmu) -> int:
    """The number of components of the loop (its generated table in sources/)."""
    src = (fmu.unzipdir / "sources" / "BilateralLoop.c").read_text()
    return src.split("static const BLComponent COMPONENTS[] = {", 1)[1].split("};", 1)[0].count("&bl_model_")


def test_a_damaged_loop_state_is_refused_whole(c_host, cloop):
    """Issue 28, item 1 for the system engine: one bit flipped in every byte of a serialized loop state
    is refused by deserialize (checksum); with the checksum made right again (a consistent but altered
    block, over the headers and the offset table) no crash, and every byte of the engine's header (first-step flag, offsets of the last
    values and flags) and of its offset table (each component's values offset, state offset and
    size) is refused by its validate hook; the instance works after."""
    from native_host import run_host
    from test_native_state import CHECKSUM_AT, state_block_at

    at = state_block_at(cloop)
    end = at + 40 + 24 * _components(cloop)  # the layer's and the engine's headers, the offset table
    lines = [f"load 0 {cloop.binary}", *_host_run(cloop, 0, 10), "save 0 0", "flip 0 0 0x40 3 0.02 0.002 -1",
             f"flip 0 0 0x40 3 0.02 0.002 {CHECKSUM_AT} 1 0 {end}", "free 0"]
    ans = run_host(c_host, lines, timeout=300)
    assert ans.returncode == 0, ans.stderr[-2000:]
    (size, refused, _, taken, final), (_, _, _, _, final2) = [list(map(int, r.split())) for r in ans.results
                                                             if len(r.split()) == 5 and not r.startswith("0 ")]
    assert refused == size and taken == 0 and final == 0 and final2 == 0
    accepted = {int(line.split()[1]) for line in ans.stdout.splitlines() if line.startswith("accepted ")}
    table = set(range(at + 16, end))
    assert not table & accepted, sorted(table & accepted)
    assert any("offset table is out of range" in m for _, _, m in ans.logs)


def test_a_doStep_beyond_the_inner_step_bound_is_refused(c_host, cloop):
    """Issue 28, item 5: a first doStep of more than BL_SYSTEM_MAX_INNER_STEPS steps of 2 ms (1e10 s, and
    1.85e16 s where (long)(h / step) overflowed) is refused with fmi2Error and the bound, the instance
    unchanged: a step of 2 ms runs after it.  The bound is the one docs/loop.md states."""
    import re

    from native_host import run_host

    root = Path(__file__).resolve().parents[1]
    header = (root / "native" / "system" / "bl_system.h").read_text()
    bound = int(re.search(r"#define BL_SYSTEM_MAX_INNER_STEPS (\d+)L", header).group(1))
    assert f"{bound:,}".replace(",", " ") in (root / "docs" / "loop.md").read_text()
    over = repr((bound + 1) * 0.002)
    lines = [f"load 0 {cloop.binary}", *_host_run(cloop, 0, 0), "step 0 0.0 1e10", "step 0 0.0 1.85e16",
             f"step 0 0.0 {over}", "step 0 0.0 0.002", "free 0"]
    ans = run_host(c_host, lines)
    assert ans.results[-5:-1] == ["3", "3", "3", "0"], ans.results
    msgs = [m for s, _, m in ans.logs if s == 3]
    assert len(msgs) == 3 and all(f"at most {bound} are taken in one doStep" in m for m in msgs), msgs


def test_a_set_whose_observer_belongs_to_another_motor_or_design_is_refused(loop, tmp_path):
    """No silent mismatch (docs/designs.md): the robust set with controller.robust_K_s changed, or with the
    scan mirror's RDOB block taken from another design (the adaptive preset's Q_n, same motor), makes
    exitInitializationMode return fmi2Error with the controller's reason; the set as shipped initialises."""
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    from bilateral.fmi.controller.names import ADAPTIVE_TAPS, RDOB_POLYS, ROBUST_TAPS, adaptive_filter_name, robust_filter_name
    import fmu_host as host

    md = fmpy.read_model_description(str(loop))
    vr = {v.name: v for v in md.modelVariables}
    unzipped = fmpy.extract(str(loop), unzipdir=str(tmp_path / "x"))
    text = (loop.parent / "BilateralLoop" / "robust-bilateral.txt").read_text().split()
    shipped = {n: (float(t) if vr[n].type == "Real" else int(t)) for n, t in zip(text[::2], text[1::2])}
    swap = {f"controller.{robust_filter_name(p, 0, k)}":
            (float(vr[f"controller.{adaptive_filter_name(p, 0, k)}"].start) if k < ADAPTIVE_TAPS else 0.0)
            for p in RDOB_POLYS for k in range(ROBUST_TAPS)}
    cases = {"shipped": ({}, None),
             "another motor": ({"controller.robust_K_s": 350.0},
                               "controller: robust preset: robust_K_s = 350.0 but robust_rdob_*_s were designed for "
                               "robust_K_s = 700.0 (robust_rdob_design_K_s)"),
             "another design": (swap, "controller: robust preset: robust_rdob_*_s and robust_rdob_design_*_s do not "
                                      "match robust_rdob_fingerprint_s = ")}
    for case, (changes, reason) in cases.items():
        messages = []
        host.add_listener(lambda inst, status, cat, msg, _c=case: messages.append((status, msg)) if inst == _c else None)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=case)
        fmu.instantiate(loggingOn=False, callbacks=host.callbacks())
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in {**shipped, **changes}.items():
            x = vr[name]
            (fmu.setReal if x.type == "Real" else fmu.setInteger)([x.valueReference], [value])
        if reason is None:
            fmu.exitInitializationMode()
            fmu.doStep(0.0, 0.002)
        else:
            with pytest.raises(FMICallException) as refused:
                fmu.exitInitializationMode()
            assert refused.value.status == 3  # fmi2Error
            assert any(s == 3 and reason in m for s, m in messages), (case, messages)
        fmu.freeInstance()
