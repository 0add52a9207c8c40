"""Ecos (ecospy) as a third engine, and the FMI 3.0 system (dist/bilateral-fmi3.ssp) in the master.

Ecos runs in subprocesses (:mod:`bilateral.cosim.ecos`: its log goes to the process's standard output,
which the adapter takes over during a run).  ecospy and tbb are in the test extra: a missing one fails
the first test (the adapter raises).  The runs are short (0.5 s of the 10 s sets, 250 steps): the bits
are the point.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from bilateral import project
from bilateral.cosim import Diverged, load_system, read_csv, simulate_system

STOP = 0.5
SETS = sorted(project.PARAMETER_SETS)
EDITIONS = {"FMI 2.0": "bilateral-native.ssp", "FMI 3.0": "bilateral-fmi3.ssp"}


def _run(system, coupling="jacobi", stop=STOP):
    try:
        return simulate_system(system, coupling=coupling, stop=stop)
    except Diverged as exc:
        return exc.result


def _master(archive, name, coupling="jacobi", stop=STOP):
    with load_system(archive, parameter_set=name) as s:
        return _run(s, coupling, stop)


def _same_bits(a: np.ndarray, b: np.ndarray) -> list:
    """The fields where ``a`` and ``b`` differ in any bit (or in length)."""
    assert a.dtype.names == b.dtype.names
    if len(a) != len(b):
        return [f"{len(a)} rows vs {len(b)}"]
    return [n for n in a.dtype.names if a[n].tobytes() != b[n].tobytes()]


@pytest.fixture(scope="module")
def ecos_runs(built_fmus, tmp_path_factory):
    """Every shipped set of both archives in Ecos, in one subprocess: {(edition, set): (result, outcome)}."""
    tmp = tmp_path_factory.mktemp("ecos")
    jobs = [{"ssp": str(built_fmus / archive), "set": name, "stop": STOP, "out": str(tmp / f"{i}.npy")}
            for i, (archive, name) in enumerate((a, n) for a in EDITIONS.values() for n in SETS)]
    p = subprocess.run([sys.executable, "-c", "from bilateral.cosim.ecos import _worker; _worker()"],
                       input=json.dumps(jobs), capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    outcomes = json.loads(p.stdout.strip().splitlines()[-1])
    keys = [(e, n) for e in EDITIONS for n in SETS]
    return {k: (np.load(j["out"], allow_pickle=True), o) for k, j, o in zip(keys, jobs, outcomes)}


@pytest.mark.parametrize("edition", sorted(EDITIONS))
def test_every_set_in_ecos_equals_the_master_in_jacobi_bit_for_bit(built_fmus, ecos_runs, edition):
    """Ecos on each archive with the set's name passed to init = ``bilateral simulate
    dist/bilateral-native.ssp -p SET --coupling jacobi``: every output of every FMU at every step, in
    every bit, and the same stop where the master stops (the paper's noisy sets diverge)."""
    stopped = 0
    for name in SETS:
        theirs, outcome = ecos_runs[(edition, name)]
        ours = _master(built_fmus / EDITIONS["FMI 2.0"], name)
        assert _same_bits(ours, theirs) == [], (edition, name)
        assert (outcome["code"] == 4) == (len(ours) < round(STOP / 0.002) + 1), (name, outcome)
        stopped += outcome["code"] == 4
        assert float(np.ptp(ours["scan_mirror.theta"])) > 0.0
    assert 0 < stopped < len(SETS)  # some sets diverge in 1 s, the others run through


def test_the_fmi3_system_in_the_master_equals_the_fmi2_system(built_fmus):
    """dist/bilateral-fmi3.ssp through fmpy's FMI 3.0 co-simulation = dist/bilateral-native.ssp, bit for
    bit, in both couplings, every set (0.2 s: 100 steps)."""
    for name in SETS:
        with load_system(built_fmus / EDITIONS["FMI 2.0"], parameter_set=name) as s2, \
                load_system(built_fmus / EDITIONS["FMI 3.0"], parameter_set=name) as s3:
            assert not s2.fmi3 and s3.fmi3
            for coupling in ("jacobi", "gauss-seidel"):
                a, b = _run(s2, coupling, 0.2), _run(s3, coupling, 0.2)
                assert len(a) > 1 and _same_bits(a, b) == [], (name, coupling)


def test_the_fmi3_archive_has_the_same_ssds_and_sets_as_the_fmi2_one(built_fmus):
    with zipfile.ZipFile(built_fmus / EDITIONS["FMI 2.0"]) as a, zipfile.ZipFile(built_fmus / EDITIONS["FMI 3.0"]) as b:
        names = sorted(n for n in a.namelist() if not n.startswith("resources/"))
        assert names == sorted(n for n in b.namelist() if not n.startswith("resources/"))
        assert all(a.read(n) == b.read(n) for n in names)
        for fmu in project.FMUS:
            with zipfile.ZipFile(b.open(f"resources/{fmu}.fmu")) as inner:
                assert b'fmiVersion="3.0"' in inner.read("modelDescription.xml")


def test_a_divergence_in_ecos_stops_with_the_fmus_reason(built_fmus, tmp_path):
    """Ecos itself carries on past the controller's Discard; the adapter stops there, says why, exits 4
    (bilateral simulate's code for a divergence) and writes the rows up to the stop, as the master does."""
    out, ref = tmp_path / "ecos.csv", tmp_path / "master.csv"
    p = subprocess.run([sys.executable, "-m", "bilateral.cosim.ecos", str(built_fmus / EDITIONS["FMI 3.0"]),
                        "-p", "paper-bilateral", "--stop-time", "0.2", "--output", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 4, p.stderr
    msg = p.stderr.strip().splitlines()[-1]
    assert "controller.status = 1 in the step from t = 0.082 s" in msg, msg
    assert "refused: controller diverged at t = 0.084 s" in msg and "wrote 42 rows (truncated)" in msg, msg
    q = subprocess.run([sys.executable, "-m", "bilateral", "simulate", str(built_fmus / EDITIONS["FMI 2.0"]),
                        "-p", "paper-bilateral", "--coupling", "jacobi", "--stop-time", "0.2", "--output", str(ref)],
                       capture_output=True, text=True, timeout=300)
    assert q.returncode == 4, q.stderr
    assert out.read_bytes() == ref.read_bytes()  # the same rows, the same text
    side = json.loads(out.with_name(out.name + ".json").read_text())
    assert side["complete"] is False and side["run"]["stopped"] == "diverged"
    assert len(read_csv(out)) == 42


def _kind_as_enumeration(built_fmus, tmp_path):
    """dist/fmi3/SignalSource.fmu with ``kind`` declared as an FMI 3.0 Enumeration (the binary unchanged:
    it takes ``kind`` as an Int32)."""
    src = built_fmus / "fmi3" / "SignalSource.fmu"
    fmu = tmp_path / "SignalSource.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(fmu, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                head, rest = text.split('<Int32 name="kind"', 1)
                text = head + '<Enumeration declaredType="Kind" name="kind"' + rest
                text = text.replace("<LogCategories>", '<TypeDefinitions><EnumerationType name="Kind">'
                                    '<Item name="a" value="1"/><Item name="b" value="2"/><Item name="c" value="3"/>'
                                    '<Item name="d" value="4"/></EnumerationType></TypeDefinitions><LogCategories>', 1)
                data = text.encode()
            zout.writestr(info, data)
    return fmu


def test_ecos_skips_fmi3_enumerations(built_fmus, tmp_path):
    """Why the FMI 3.0 edition declares the structural options as Int32 with min/max (as its FMI 2.0 twin,
    for libcosim): Ecos 0.7.2 leaves Enumeration variables out of its model in every FMI version (its
    fmi3_model_description.cpp), so a set could not reach them -- silently.  If this fails, Ecos reads
    Enumerations: declare them as FMI 3.0 Enumerations (bilateral.build.fmi3.model_description, bl_fmi3.c's
    fmi3_type: Int64 access)."""
    fmu = _kind_as_enumeration(built_fmus, tmp_path)
    code = ("import pathlib, tempfile\n"
            "from bilateral.cosim.ecos import StdoutFile, import_ecospy\n"
            "e = import_ecospy()\n"
            "got = []\n"
            "with tempfile.TemporaryDirectory() as d, StdoutFile(pathlib.Path(d)) as out:\n"
            "    s = e.EcosSimulationStructure(); s.add_model('src', %r)\n"
            "    sim = e.EcosSimulation(0.002, structure=s); sim.init(0.0)\n"
            "    for v in ('src::kind', 'src::amplitude'):\n"
            "        try: got.append(('GOT', v, sim.get_integer(v) if v.endswith('kind') else sim.get_real(v)))\n"
            "        except Exception: got.append(('NO', v))\n"
            "    out.new()\n"
            "print(got); print('WARNINGS', out.warnings)\n"
            "import os, sys; sys.stdout.flush(); os._exit(0)\n") % str(fmu)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    (warnings,) = [ln for ln in p.stdout.splitlines() if ln.startswith("WARNINGS")]  # the adapter's capture
    assert "Variable named 'kind' is of unsupported type, skipping." in warnings, p.stdout + p.stderr
    assert "('NO', 'src::kind')" in p.stdout and "('GOT', 'src::amplitude'" in p.stdout, p.stdout + p.stderr


def test_the_master_sets_fmi3_enumerations_as_int64(built_fmus, tmp_path):
    """The master's FMI 3.0 instance maps an Integer to fmi3SetInt32 and an Enumeration to fmi3SetInt64:
    on the shipped FMU ``kind`` (Int32) is set; declared as an Enumeration, the same call reaches the
    binary as setInt64, which it refuses (its ``kind`` is an Int32), naming the call."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException

    from bilateral.cosim.fmi3 import FMI3Instance, fmi2_types
    from bilateral.cosim.fmulog import FMULog

    results = {}
    for label, fmu in (("Int32", built_fmus / "fmi3" / "SignalSource.fmu"),
                       ("Enumeration", _kind_as_enumeration(built_fmus, tmp_path))):
        d = extract(str(fmu), unzipdir=str(tmp_path / label))
        md = read_model_description(d)
        fmi2_types(md, label)
        kind = next(v for v in md.modelVariables if v.name == "kind")
        assert kind.type == ("Integer" if label == "Int32" else "Enumeration")
        inst = FMI3Instance(md, guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=f"src_{label}")
        with FMULog() as log:
            log.instances.add(inst.instanceName)
            inst.instantiate(loggingOn=True)
            try:
                inst.setInteger([kind.valueReference], [3])
                inst.enterInitializationMode()
                results[label] = inst.getInteger([kind.valueReference])
            except FMICallException as exc:
                results[label] = (exc.function, log.last(inst.instanceName))
        inst.freeInstance()
    assert results["Int32"] == [3]
    function, msgs = results["Enumeration"]
    assert function == "fmi3SetInt64" and any("setInt64: value reference" in m for m in msgs), results



NO_NUMPY = r"""
import os, sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
d = extract(sys.argv[1], unzipdir=tempfile.mkdtemp())
md = read_model_description(d)
sys.modules["numpy"] = None  # the host's Python without numpy from here on (the FMU imports it)
f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
try:
    f.instantiate()
    print("INSTANTIATED")
except Exception as exc:
    print("REFUSED", exc)
sys.stdout.flush(); sys.stderr.flush(); os._exit(0)
"""


def test_a_pythonfmu_fmu_without_numpy_in_the_host_says_why(built_fmus):
    """The pythonfmu controller in a host whose Python cannot import numpy: instantiation fails (NULL,
    fmpy raises), and the FMU's boot says why on stderr -- the one message a host with logging off (Ecos)
    gets.  (What Ecos then does with the NULL instance is Ecos': docs/cosim.md, "Ecos".)"""
    p = subprocess.run([sys.executable, "-c", NO_NUMPY, str(built_fmus / "BilateralController.fmu")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "REFUSED" in p.stdout, p.stdout + p.stderr
    assert "bilateral FMU: cannot instantiate: import of numpy halted" in p.stderr
    assert "the FMU runs there and needs numpy" in p.stderr
