"""The FMI 3.0 edition of the native FMUs (dist/fmi3/, bilateral.build.fmi3, docs/fmi3.md):
the same model code and declarations as the FMI 2.0 native edition, so the same numbers, refusals,
statuses and state handling -- checked against the FMI 2.0 twin in plain C hosts (no Python in their
process), through fmpy, and by the tools (fmpy validate, fmpy simulate, fmpy's compile from
buildDescription.xml)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from native_host import FMI_HEADERS, H, SANITIZE, WARNINGS, run_host
from test_native_controller import N, recorded  # the recorded closed-loop inputs of the FMI 2.0 tests

fmpy = pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[1]
HOST3_SRC = ROOT / "tests" / "native" / "host3.c"
REAL_OUTPUTS = ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I")
CASES = {
    "paper": {},
    "unilateral": {"structure": 2},
    "decentralised-sat-nopreview": {"solve": 2, "switching": 2, "beta": 0.5, "preview": False},
    "dob-delay3": {"observer": 2, "delay": 3, "encoder_delay": 1},
    "robust": {"preset": 2},
    "robust-enc1-pole": {"preset": 2, "encoder_delay": 1, "robust_mismatch_pole": 0.5},
}


# ----------------------------------------------------------------------------- the two editions
@dataclass
class Edition:
    """An extracted native FMU of either FMI version, as the C hosts address it."""

    fmi: str  # "2.0" / "3.0"
    binary: Path
    token: str
    resources: str  # FMI 2.0: a file: URI; FMI 3.0: a path with a trailing separator
    vars: dict  # name -> (value reference, type as written in the modelDescription)

    @classmethod
    def open(cls, fmu: Path, into: Path) -> "Edition":
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(into)
        root = etree.parse(str(into / "modelDescription.xml")).getroot()
        ident = root.find("CoSimulation").get("modelIdentifier")
        if root.get("fmiVersion") == "3.0":
            vars_ = {e.get("name"): (int(e.get("valueReference")), e.tag) for e in root.find("ModelVariables")}
            return cls("3.0", into / "binaries" / "x86_64-linux" / f"{ident}.so", root.get("instantiationToken"),
                       str(into / "resources") + os.sep, vars_)
        vars_ = {sv.get("name"): (int(sv.get("valueReference")), sv[0].tag) for sv in root.iter("ScalarVariable")}
        return cls("2.0", into / "binaries" / "linux64" / f"{ident}.so", root.get("guid"),
                   (into / "resources").as_uri(), vars_)

    def vr(self, name: str) -> int:
        return self.vars[name][0]

    def set_line(self, ident: int, name: str, value) -> str:
        vr, t = self.vars[name]
        if t in ("Real", "Float64"):
            return f"setr {ident} {vr} {float(value)!r}"
        if t == "Boolean":
            return f"setb {ident} {vr} {int(bool(value))}"
        return f"{'sete' if t == 'Enumeration' and self.fmi == '3.0' else 'seti'} {ident} {vr} {int(value)}"

    def expand(self, line: str, ident: int = 0) -> str:
        """A line of the shared scenario language for instance ``ident``: ``setv <name> <value>``,
        ``getv <name>`` (typed per edition), ``{name}`` -> value reference; the rest as it is."""
        parts = line.split()
        if parts[0] == "setv":
            real = self.vars[parts[1]][1] in ("Real", "Float64")
            return self.set_line(ident, parts[1], float(parts[2]) if real else int(parts[2]))
        if parts[0] == "getv":
            vr, t = self.vars[parts[1]]
            kind = {"Real": "r", "Float64": "r", "Boolean": "b", "Enumeration": "e" if self.fmi == "3.0" else "i"}
            return f"get{kind.get(t, 'i')} {ident} {vr}"
        parts = re.sub(r"\{(\w+)\}", lambda m: str(self.vars[m.group(1)][0]) if m.group(1) in self.vars
                       else m.group(0), line).split()
        if len(parts) > 1 and parts[1] == "0":
            parts[1] = str(ident)
        return " ".join(parts)

    def start(self, ident: int = 0, logging: int = 0) -> list:
        return [f"load {ident} {self.binary}", f"inst {ident} c {self.token} {self.resources} {logging}",
                f"setup {ident} 0.0", f"enter {ident}"]


@pytest.fixture(scope="module")
def fmi3_dir(built_fmus) -> Path:
    return built_fmus / "fmi3"


@pytest.fixture(scope="module")
def e3(fmi3_dir, tmp_path_factory) -> Edition:
    return Edition.open(fmi3_dir / "BilateralController.fmu", tmp_path_factory.mktemp("e3"))


@pytest.fixture(scope="module")
def e2(built_fmus, tmp_path_factory) -> Edition:
    return Edition.open(built_fmus / "native" / "BilateralController.fmu", tmp_path_factory.mktemp("e2"))


def compile_host3(out: Path, flags=()) -> Path:
    cmd = ["cc", "-std=c99", "-O1", *WARNINGS, *flags, "-I", str(FMI_HEADERS), str(HOST3_SRC), "-o", str(out), "-ldl"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def host3(tmp_path_factory) -> Path:
    """The plain C FMI 3.0 host (tests/native/host3.c), compiled with cc -Wall -Wextra -Werror."""
    return compile_host3(tmp_path_factory.mktemp("host3") / "host3")


def host_of(edition: Edition, c_host: Path, host3: Path) -> Path:
    return host3 if edition.fmi == "3.0" else c_host


def answers(host: Path, lines: list):
    """Run a script; one result per command line (every command of both hosts answers once)."""
    ans = run_host(host, lines)
    assert ans.returncode == 0, ans.stderr
    assert len(ans.results) == len([ln for ln in lines if ln and not ln.startswith("#")]), ans.stdout
    return ans


def replay(edition: Edition, host: Path, params: dict, rows: list) -> list:
    """A sampled run (inputs of rows[0] at initialization, rows[k] before doStep k); the outputs as
    printed after exitInitializationMode and after each doStep, until the first refused step."""
    outs = " ".join(str(edition.vr(n)) for n in REAL_OUTPUTS)
    lines = edition.start() + [edition.set_line(0, k, v) for k, v in {**params, **rows[0]}.items()]
    lines += ["exit 0", f"getr 0 {outs}", edition.expand("getv status")]
    t = 0.0
    for row in rows[1:]:
        lines += [edition.set_line(0, k, v) for k, v in row.items()]
        lines += [f"step 0 {t!r} {H!r}", f"getr 0 {outs}", edition.expand("getv status")]
        t += H
    lines += ["terminate 0", "free 0"]
    res = answers(host, lines).results
    got = []
    for line, r in zip(lines, res):
        if line.startswith("step") and r.split()[0] != "0":
            break
        if line.startswith(("getr", "geti", "gete")):
            if line.startswith("getr"):
                got.append(r)
            else:
                got[-1] += " | " + r
    return got


# ----------------------------------------------------------------------------- modelDescription
def test_fmpy_validates_every_fmi3_fmu_and_its_build_description(fmi3_dir):
    from fmpy.model_description import read_build_description
    from fmpy.validation import validate_fmu

    fmus = sorted(fmi3_dir.glob("*.fmu"))
    assert "BilateralController.fmu" in [p.name for p in fmus]
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == [], fmu.name
        (config,) = read_build_description(str(fmu), validate=True)
        assert config.modelIdentifier == fmu.stem
        files = config.sourceFileSets[0].sourceFiles
        # the FMI 3.0 face over the neutral core; the FMI 2.0 face is not part of it
        assert "bl_fmi3.c" in files and "bl_core.c" in files and "bl_fmi2.c" not in files


def _declared(root, fmi: str) -> dict:
    """name -> (vr, causality, variability, initial, type, unit, min, max, start, declaredType) of the
    declared variables; the FMI 2.0 type names mapped to FMI 3.0's."""
    to3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}
    out = {}
    if fmi == "3.0":
        for e in root.find("ModelVariables"):
            if e.get("causality") != "independent":
                out[e.get("name")] = (e.get("valueReference"), e.get("causality"), e.get("variability"),
                                      e.get("initial"), e.tag, *(e.get(k) for k in ("unit", "min", "max", "start",
                                                                                     "declaredType")))
    else:
        for sv in root.iter("ScalarVariable"):
            t = sv[0]
            out[sv.get("name")] = (sv.get("valueReference"), sv.get("causality"), sv.get("variability"),
                                   sv.get("initial"), to3[t.tag], *(t.get(k) for k in ("unit", "min", "max", "start",
                                                                                        "declaredType")))
    return out


def test_model_description_declares_what_the_fmi2_twin_declares(built_fmus, fmi3_dir):
    for fmu3 in sorted(fmi3_dir.glob("*.fmu")):
        with zipfile.ZipFile(fmu3) as a, zipfile.ZipFile(built_fmus / "native" / fmu3.name) as b:
            r3, r2 = etree.fromstring(a.read("modelDescription.xml")), etree.fromstring(b.read("modelDescription.xml"))
        assert _declared(r3, "3.0") == _declared(r2, "2.0"), fmu3.name
        # units and their definitions, enumeration items
        assert {u.get("name"): dict(u[0].attrib) for u in r2.iter("Unit")}.items() <= \
            {u.get("name"): dict(u[0].attrib) for u in r3.iter("Unit")}.items()
        assert [[(i.get("name"), i.get("value")) for i in t.iter("Item")] for t in r2.iter("SimpleType")] == \
            [[(i.get("name"), i.get("value")) for i in t] for t in r3.iter("EnumerationType")]
        # ModelStructure: the same outputs, dependencies by value reference (FMI 2.0: 1-based indices)
        vr_of_index = {i: sv.get("valueReference") for i, sv in enumerate(r2.iter("ScalarVariable"), 1)}
        out2 = [(vr_of_index[int(u.get("index"))], " ".join(vr_of_index[int(d)] for d in
                                                            (u.get("dependencies") or "").split()) or None)
                for u in r2.find("ModelStructure/Outputs")]
        out3 = [(o.get("valueReference"), o.get("dependencies") or None) for o in r3.iter("Output")]
        assert out3 == out2, fmu3.name
        init2 = sorted(vr_of_index[int(u.get("index"))] for u in r2.iterfind("ModelStructure/InitialUnknowns/Unknown"))
        assert sorted(u.get("valueReference") for u in r3.iter("InitialUnknown")) == init2
        # the sampling: the same variable-step flag; a fixed period where the model has one
        cs2, cs3 = r2.find("CoSimulation"), r3.find("CoSimulation")
        assert cs3.get("canHandleVariableCommunicationStepSize") == cs2.get("canHandleVariableCommunicationStepSize")
        assert cs3.get("hasEventMode") == "false" and cs3.get("canGetAndSetFMUState") == "true"
        assert cs3.get("canSerializeFMUState") == "true"
    with zipfile.ZipFile(fmi3_dir / "BilateralController.fmu") as zf:
        root = etree.fromstring(zf.read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    dt = root.find("ModelVariables/Float64[@name='dt']")
    assert cs.get("canHandleVariableCommunicationStepSize") == "false"
    assert cs.get("fixedInternalStepSize") == dt.get("start") == "0.002"


def test_the_fmi3_layer_exports_the_fmi3_api_and_nothing_of_fmi2(e3):
    import binaries
    from bilateral.build import fmi3 as native_fmi3

    link = binaries.elf_linkage(e3.binary)
    assert set(native_fmi3.fmi3_functions()) <= link.exports, set(native_fmi3.fmi3_functions()) - link.exports
    assert {e for e in link.exports if not e.startswith("fmi3")} == set(), link.exports
    assert link.libraries <= {"libc.so.6", "libm.so.6"}, link.libraries


# ------------------------------------------------------------------------------ the C hosts
def test_host3_has_no_python_in_its_process(host3, e3):
    ans = run_host(host3, [f"load 0 {e3.binary}", "maps"])
    assert ans.results == ["loaded 3.0", "none"], ans.stdout


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
@pytest.mark.parametrize("case", list(CASES))
def test_fmi3_equals_the_fmi2_twin_on_recorded_inputs(c_host, host3, e2, e3, case, noise):
    """Both editions in plain C hosts on the same recorded closed-loop inputs: every output printed
    with 17 significant digits (a round trip of the double), compared as text: bit for bit."""
    rows = recorded(noise)
    got3 = replay(e3, host3, CASES[case], rows)
    got2 = replay(e2, c_host, CASES[case], rows)
    assert len(got3) == len(got2) >= (N if not noise and case in ("paper", "robust") else 30)
    assert got3 == got2
    assert max(abs(float(r.split()[1])) for r in got3) > 1e-3  # the loop does something


def test_state_get_set_serialize_is_exact_and_the_same_size_as_fmi2(c_host, host3, e2, e3):
    rows = recorded(True)
    sizes = {}
    for e, host in ((e3, host3), (e2, c_host)):
        outs = " ".join(str(e.vr(n)) for n in REAL_OUTPUTS)
        lines = e.start() + [e.set_line(0, k, v) for k, v in rows[0].items()] + ["exit 0"]
        t = 0.0
        for row in rows[1:150]:
            lines += [e.set_line(0, k, v) for k, v in row.items()] + [f"step 0 {t!r} {H!r}"]
            t += H
        lines += ["save 0 1", "roundtrip 0 1"]
        tail, t1 = [], t
        for row in rows[150:190]:
            tail += [e.set_line(0, k, v) for k, v in row.items()] + [f"step 0 {t1!r} {H!r}", f"getr 0 {outs}"]
            t1 += H
        lines += tail + ["restore 0 1"] + tail + ["free 0"]
        ans = answers(host, lines)
        gets = [r for line, r in zip(lines, ans.results) if line.startswith("getr")]
        assert len(gets) == 80 and gets[:40] == gets[40:]
        sizes[e.fmi] = [r for line, r in zip(lines, ans.results) if line.startswith("roundtrip")][0]
    assert sizes["3.0"] == sizes["2.0"]  # one engine, one state layout


# ------------------------------------------------------------------------------ bad input
#: scenarios in the language both hosts speak (Edition.expand); each line's status and message must
#: be the FMI 2.0 twin's, with the FMI 3.0 names of the calls, types and states
SCENARIOS = {
    "nan-input": ["exit 0", "step 0 0.0 0.002", "setv y_s nan", "setv enc_I -inf"],
    "out-of-range": ["setv k1_s 0.0", "setv rho_I 1.0", "setv preset 3", "setv delay -1", "setv dt -0.002"],
    "fixed-after-init": ["exit 0", "setv delay 5", "setv divergence_bound 1e-9", "setv u_s 1.0"],
    "wrong-step": ["exit 0", "step 0 0.0 0.002", "step 0 0.002 0.001", "step 0 0.002 0.002", "terminate 0"],
    "bad-step-size-and-time": ["exit 0", "step 0 0.0 0.0", "step 0 0.5 0.002", "step 0 0.0 0.002"],
    "sequence": ["exit 0", "exit 0", "enter 0", "terminate 0", "reset 0", "step 0 0.0 0.002", "getv u_s",
                 "enter 0", "exit 0", "step 0 0.0 0.002"],
    "wrong-type": ["exit 0", "geti 0 {u_s}", "setr 0 {status} 1.0", "getr 0 99999"],
    "setup-refused": ["setv robust_horizon 1", "setv preset 2", "exit 0", "getv u_s", "free 0"],
    # an observer of another motor, a coefficient not of the design (docs/designs.md: no silent mismatch)
    "design-refused": ["setv preset 2", "setv robust_K_s 350.0", "exit 0", "free 0"],
    "fingerprint-refused": ["setv rdob_q_num_s_3 0.001", "exit 0", "getv u_s", "free 0"],
    "divergence": ["setv divergence_bound 1e-9", "exit 0", "setv yr 1.0", "step 0 0.0 0.002", "getv status",
                   "step 0 0.002 0.002"],
}
_NAMES_3 = [("fmi2Instantiate", "fmi3InstantiateCoSimulation"), ("setupExperiment", "enterInitializationMode"),
            ("getReal", "getFloat64"), ("setReal", "setFloat64"), ("getInteger", "getInt32"),
            ("setInteger", "setInt32"), ("stepComplete", "stepMode"), ("stepFailed", "stepDiscarded"),
            ("a Real variable", "a Float64 variable"), ("an Integer variable", "an Int32 variable")]


def _as_fmi3(msg: str) -> str:
    for a, b in _NAMES_3:
        msg = msg.replace(a, b)
    return re.sub(r", (stepInProgress|stepCanceled|startAndEnd)\b|\b(stepInProgress|stepCanceled|startAndEnd), ",
                  "", msg)


def _run_scenario(e: Edition, host: Path, lines: list):
    script = e.start() + [e.expand(s) for s in lines]
    ans = answers(host, script)
    statuses = [r.split()[0] for r in ans.results[len(e.start()):]]
    return statuses, [(s, m) for s, _, m in ans.logs]


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_bad_input_gives_the_fmi2_twins_statuses_and_reasons(c_host, host3, e2, e3, name):
    s3, log3 = _run_scenario(e3, host3, SCENARIOS[name])
    s2, log2 = _run_scenario(e2, c_host, SCENARIOS[name])
    assert s3 == s2, (s3, s2, log3)
    assert log3 == [(s, _as_fmi3(m)) for s, m in log2]
    assert any(s != "0" for s in s3)  # the scenario does refuse something
    assert all(s >= 1 for s, _ in log3)  # logging off: no debug messages, the refusals (and warnings) only


#: words of FMI 2.0 that no message of an FMI 3.0 FMU may carry (its function, state, type and
#: parameter names; FMI 3.0 has no startAndEnd, stepInProgress or stepCanceled state)
FMI2_WORDS = re.compile(r"fmi2|getReal|setReal|getInteger|setInteger|setupExperiment|stepComplete|stepFailed|"
                        r"stepInProgress|stepCanceled|startAndEnd|FMUstate|a Real variable|an Integer variable")


def test_fmi3_messages_are_written_in_fmi3_words(host3, e3):
    """The core writes every message with the names the FMI 3.0 face gives it: no FMI 2.0 word in
    any refusal of the scenarios, of the state calls or of the calling sequence."""
    logs = [m for lines in SCENARIOS.values() for _, m in _run_scenario(e3, host3, lines)[1]]
    ans = answers(host3, [e3.expand(s) for s in e3.start() + ["restore 0 7", "exit 0", "step 0 0.0 0.002",
                                                               "step 0 0.002 0.001", "enter 0", "free 0"]])
    logs += [m for _, _, m in ans.logs]
    assert [m for m in logs if FMI2_WORDS.search(m)] == [], logs
    for text in ("setFMUState: FMUState is NULL",
                 "enterInitializationMode is not allowed in mode stepDiscarded (allowed: instantiated)"):
        assert text in logs, (text, logs)


def test_a_refused_step_ends_the_run_with_terminate_simulation(host3, e3):
    ans = answers(host3, e3.start() + ["exit 0", "step 0 0.0 0.002", "step 0 0.002 0.001", "terminate 0", "free 0"])
    assert ans.results[-4:] == ["0 0 0.002", "2 1 0.002", "0", "freed"], ans.results
    assert any("differs from the fixed sample period dt = 0.002 s" in m and s == 2 for s, _, m in ans.logs)


INSTANTIATION = [  # (token, resourcePath, option), the reason logged
    ("{00000000-0000-0000-0000-000000000000}", "RES", "", "instantiationToken {00000000"),
    ("NULL", "RES", "", "instantiationToken (NULL) does not match"),
    ("TOKEN", "/no/such/folder/", "", "resourcePath '/no/such/folder/' is not an existing folder"),
    ("TOKEN", "EMPTY", "", "resourcePath '' is not an existing folder"),
    # an existing relative folder (the host runs in the repository): FMI 3.0's words, not FMI 2.0's
    ("TOKEN", "tests", "", "resourcePath 'tests' is not an absolute path"),
    ("TOKEN", "RES", "eventmode", "eventModeUsed = true, but BilateralController has no Event Mode"),
    ("TOKEN", "RES", "intermediate", "provides no intermediate update"),
]


@pytest.mark.parametrize("token, path, option, why", INSTANTIATION)
def test_bad_instantiation_arguments_are_refused(host3, e3, token, path, option, why):
    token = e3.token if token == "TOKEN" else token
    path = e3.resources if path == "RES" else path
    ans = answers(host3, [f"load 0 {e3.binary}", f"inst 0 c {token} {path} 0 {option}".strip()])
    assert ans.results[-1] == "NULL"
    assert [(s, why in m) for s, _, m in ans.logs] == [(3, True)], ans.logs


def test_legal_resource_paths_and_a_null_one_are_accepted(host3, e3, tmp_path):
    odd = tmp_path / "r\u00e9s_dir#1%20"  # the host's scripts split at spaces
    shutil.copytree(Path(e3.resources), odd)
    for path in (e3.resources, e3.resources.rstrip(os.sep), str(odd) + os.sep, "NULL"):
        ans = answers(host3, [f"load 0 {e3.binary}", f"inst 0 c {e3.token} {path} 1", "free 0"])
        assert ans.results[1:] == ["instance", "freed"], (path, ans.logs)
    ans = answers(host3, [f"load 0 {e3.binary}", f"inst 0 c {e3.token} {e3.resources} 0 nologger", "exit 0",
                          "free 0"])
    assert ans.results[1:] == ["instance", "3", "freed"] and not ans.logs  # no logger: nobody told, no crash


def test_fmi3_only_refusals(host3, e3):
    lines = e3.start() + ["nvalues 0 {yr} 2", "float32 0 0", "getr 0 {time}", "setr 0 {time} 1.0", "eventmode 0",
                          "stepmode 0", "sete 0 {structure} 1", "seti 0 {preset} 1", "exit 0", "step 0 0.0 0.002",
                          "getr 0 {time} {u_s}"]
    ans = answers(host3, [e3.expand(s) for s in lines])
    # the structural options are Int32 with min/max, as in the FMI 2.0 twin: an Int64 access is refused
    assert [r.split()[0] for r in ans.results[4:]] == ["3", "3", "0", "3", "3", "3", "3", "0", "0", "0", "0"]
    assert ans.results[6] == "0 0"  # time at the start
    assert ans.results[-1].split()[1] == "0.002"  # time after the step
    msgs = [m for _, _, m in ans.logs]
    for text in ("getFloat64: nValues = 2 but nValueReferences = 1", "getFloat32: value reference 0 is not a "
                 "Float32 variable", "setFloat64: time (value reference", "enterEventMode: BilateralController has "
                 "no Event Mode", "enterStepMode: BilateralController has no Event Mode",
                 "setInt64: value reference"):
        assert any(m.startswith(text) for m in msgs), (text, msgs)


def test_thousand_instantiate_free_cycles_keep_memory_flat(host3, e3):
    ans = answers(host3, [f"load 0 {e3.binary}", f"cycles 0 1000 {e3.token} {e3.resources}"])
    before, after = map(int, ans.results[-1].split())
    assert after - before < 512, (before, after)


def test_host3_runs_clean_under_address_and_undefined_sanitizers(e3, tmp_path):
    from bilateral.build import toolchain

    src = tmp_path / "sources"
    shutil.copytree(e3.binary.parents[2] / "sources", src)
    so = toolchain.compile_binary(src, toolchain.MACHINE_CC, tmp_path / "asan.so",
                               extra_flags=(*SANITIZE, "-O1"))
    host = compile_host3(tmp_path / "host3-asan", SANITIZE)
    e = Edition("3.0", so, e3.token, e3.resources, e3.vars)
    rows = recorded(True)[:60]
    lines = e.start() + [e.set_line(0, k, v) for k, v in rows[0].items()] + ["exit 0"]
    t = 0.0
    for row in rows[1:]:
        lines += [e.set_line(0, k, v) for k, v in row.items()] + [f"step 0 {t!r} {H!r}", "getr 0 {u_s} {u_I}"]
        t += H
    lines += ["save 0 1", "roundtrip 0 1", "restore 0 1", "terminate 0", "free 0"]
    for scenario in SCENARIOS.values():
        lines += e.start(1) + [e.expand(s, 1) for s in scenario] + ["free 1"]
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    ans = run_host(host, [e.expand(s) for s in lines], env=env)
    assert ans.returncode == 0, ans.stderr[-3000:]
    assert "runtime error" not in ans.stderr and "AddressSanitizer" not in ans.stderr, ans.stderr[-3000:]


# ------------------------------------------------------------------------------ fmpy and tools
def test_fmpy_runs_each_fmi3_fmu_bit_for_bit_with_its_fmi2_twin(built_fmus, fmi3_dir):
    from bilateral.build import crosscheck

    for fmu3 in sorted(fmi3_dir.glob("*.fmu")):
        r3 = crosscheck.simulate(fmu3, fmu3.stem)
        r2 = crosscheck.simulate(built_fmus / "native" / fmu3.name, fmu3.stem)
        assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 501
        for n in r3.dtype.names:
            assert np.array_equal(r3[n], r2[n]), (fmu3.name, n)


def test_fmpy_simulate_cli_with_the_fmi3_cross_check_files(built_fmus, fmi3_dir, tmp_path):
    from fmpy.util import read_csv

    from bilateral.build import crosscheck

    for fmu3 in sorted(fmi3_dir.glob("*.fmu")):
        model = fmu3.stem
        for suffix in ("_ref.csv", "_ref.opt"):
            assert (fmi3_dir / f"{model}{suffix}").is_file(), (model, suffix)
        # the reference result is the pythonfmu edition's, sample for sample
        ref3, ref = read_csv(fmi3_dir / f"{model}_ref.csv"), read_csv(built_fmus / f"{model}_ref.csv")
        assert all(np.array_equal(ref3[n], ref[n]) for n in ref.dtype.names), model
        assert crosscheck.check(fmi3_dir, model) == 0.0
        out = tmp_path / f"{model}.csv"
        cmd = [sys.executable, "-m", "fmpy", "simulate", str(fmu3), "--output-interval", "0.002",
               "--stop-time", "1.0", "--output-file", str(out)]
        if (fmi3_dir / f"{model}_in.csv").is_file():
            cmd += ["--input-file", str(fmi3_dir / f"{model}_in.csv")]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        res = read_csv(out)
        assert len(res) == 501 and all(np.isfinite(res[n]).all() for n in res.dtype.names)
        # the cross-check repository's layout: fmus/3.0/cs/<platform>/<tool>/<version>/<Model>/
        folders = sorted((fmi3_dir / "cross-check" / "fmus" / "3.0" / "cs").glob(f"*/bilateral/*/{model}"))
        assert [f.parts[-4] for f in folders] == ["x86_64-linux"], folders
        for suffix in (".fmu", "_ref.csv", "_ref.opt"):
            assert (folders[0] / f"{model}{suffix}").read_bytes() == (fmi3_dir / f"{model}{suffix}").read_bytes()


def test_fmpy_compiles_it_from_its_build_description(fmi3_dir, tmp_path):
    """A tool builds the binary from sources/ and buildDescription.xml alone (fmpy: cmake + cc) and
    gets the shipped binary's numbers."""
    from fmpy.build import build_platform_binary

    from bilateral.build import crosscheck

    if shutil.which("cmake") is None:
        pytest.skip("needs cmake")
    unzip = tmp_path / "fmu"
    with zipfile.ZipFile(fmi3_dir / "BilateralController.fmu") as zf:
        zf.extractall(unzip)
    shutil.rmtree(unzip / "binaries")
    build_platform_binary(str(unzip))
    assert (unzip / "binaries" / "x86_64-linux" / "BilateralController.so").is_file()
    rebuilt = tmp_path / "BilateralController.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzip)
    rebuilt.with_suffix(".zip").rename(rebuilt)
    a = crosscheck.simulate(rebuilt, "BilateralController")
    b = crosscheck.simulate(fmi3_dir / "BilateralController.fmu", "BilateralController")
    assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


# ------------------------------------------------------------------------------ other platforms
@pytest.mark.skipif(os.environ.get("BILATERAL_SKIP_CROSS") == "1", reason="BILATERAL_SKIP_CROSS=1")
def test_cross_compiled_binaries_export_fmi3_and_need_only_the_c_library(e3, tmp_path):
    import binaries
    from bilateral.build import fmi3 as native_fmi3, toolchain

    fmi3 = set(native_fmi3.fmi3_functions())
    for platform, target in native_fmi3.TARGETS.items():
        if not target.zig:
            continue
        work = tmp_path / platform
        shutil.copytree(e3.binary.parents[2] / "sources", work)
        data = toolchain.compile_binary(work, target, tmp_path / f"{platform}{target.suffix}")
        if "windows" in platform:
            links = [binaries.pe_linkage(data)]
            assert all(re.match(r"(?i)^(kernel32\.dll|api-ms-win-crt-[a-z]+-l1-1-0\.dll)$", d)
                       for link in links for d in link.libraries), links
        elif "darwin" in platform:
            links = binaries.macho_linkage(data.read_bytes())
            assert [link.format for link in links] == [f"Mach-O {'arm64' if 'aarch64' in platform else 'x86_64'}"]
            assert all(link.libraries <= {"/usr/lib/libSystem.B.dylib"} for link in links)
        else:
            links = [binaries.elf_linkage(data)]
            assert links[0].libraries <= {"libc.so.6", "libm.so.6"}
        for link in links:
            exported = link.exports
            assert fmi3 <= exported, (platform, fmi3 - exported)
            assert not {e for e in exported if e.startswith("fmi2")}, platform


# ------------------------------------------------------------------------------ SSP engines
def test_libcosim_cannot_load_fmi3_fmus_yet(fmi3_dir):
    """Why dist/bilateral-fmi3.ssp runs in the project's master and in Ecos only: libcosim (libcosimpy 0.0.6)
    refuses FMI 3.0, and fmpy's SSP master instantiates every FMU as FMI 1.0 / 2.0.  If this fails,
    libcosim reads FMI 3.0: run the FMI 3.0 system there too (tests/test_project_libcosim.py)."""
    pytest.importorskip("libcosimpy")
    code = ("from libcosimpy.CosimSlave import CosimLocalSlave\n"
            "from libcosimpy._internal import get_last_error_message\n"
            f"s = CosimLocalSlave(fmu_path={str(fmi3_dir / 'BilateralController.fmu')!r}, instance_name='c')\n"
            "print('SLAVE', bool(s.ptr()), get_last_error_message())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("SLAVE")][0]
    assert line.startswith("SLAVE False") and "Unsupported FMI version" in line, line
    import inspect

    import fmpy.ssp.simulation as ssp_sim

    assert "FMU3Slave" not in inspect.getsource(ssp_sim)


AARCH64_LIBC = Path("/usr/aarch64-linux-gnu")  # Debian's libc6-arm64-cross


@pytest.mark.skipif(shutil.which("qemu-aarch64") is None or not AARCH64_LIBC.is_dir(),
                    reason="needs qemu-user and libc6-arm64-cross (Debian packages)")
@pytest.mark.skipif(os.environ.get("BILATERAL_SKIP_CROSS") == "1", reason="BILATERAL_SKIP_CROSS=1")
def test_aarch64_linux_binary_under_qemu_equals_x86_64(host3, e3, tmp_path):
    """The aarch64-linux binary and an aarch64 build of host3, run under qemu-user: the same bits as
    x86_64 on the noisy recorded inputs (glibc's libm on both; no FMA contraction)."""
    from bilateral.build import fmi3 as native_fmi3, toolchain

    work = tmp_path / "sources"
    shutil.copytree(e3.binary.parents[2] / "sources", work)
    so = toolchain.compile_binary(work, native_fmi3.TARGETS["aarch64-linux"], tmp_path / "arm64.so")
    host_arm = tmp_path / "host3-arm64"
    subprocess.run([*toolchain.zig_cc(), "-target", "aarch64-linux-gnu.2.17", "-std=c99", "-O1", *WARNINGS, "-I",
                    str(FMI_HEADERS), str(HOST3_SRC), "-o", str(host_arm), "-ldl"], check=True, capture_output=True)
    wrapper = tmp_path / "host3-qemu"
    wrapper.write_text(f"#!/bin/sh\nexec qemu-aarch64 -L {AARCH64_LIBC} {host_arm} \"$@\"\n")
    wrapper.chmod(0o755)
    arm = Edition("3.0", so, e3.token, e3.resources, e3.vars)
    rows = recorded(True)
    for case in ("paper", "robust", "dob-delay3"):
        got = replay(arm, wrapper, CASES[case], rows)
        assert len(got) >= 30 and got == replay(e3, host3, CASES[case], rows), case


def test_state_round_trip_of_every_fmi3_fmu_through_fmpy(fmi3_dir, tmp_path):
    """Every model (the plants' noise generators and histories too): serialize the state at step 100,
    run 50 steps, deserialize and set it, run them again: the same outputs, bit for bit."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3FMUState

    for fmu in sorted(fmi3_dir.glob("*.fmu")):
        md = read_model_description(str(fmu))
        ins = [v for v in md.modelVariables if v.causality == "input" and v.type == "Float64"]
        loop = recorded(False)  # the controller's recorded closed-loop inputs; the plants: a small sine
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
        slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / fmu.stem)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=fmu.stem)
        slave.instantiate()
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()

        def run(k0, n):
            rows = []
            for k in range(k0, k0 + n):
                if ins:
                    slave.setFloat64([v.valueReference for v in ins],
                                     [loop[k][v.name] if v.name in loop[k] else 1e-3 * np.sin(0.3 * k + i)
                                      for i, v in enumerate(ins)])
                assert slave.doStep(k * H, H)[1] is False  # not terminated
                rows.append(slave.getFloat64(outs))
            return rows

        run(0, 100)
        state = slave.getFMUState()
        blob = slave.serializeFMUState(state)
        slave.freeFMUState(state)
        first = run(100, 50)
        restored = fmi3FMUState()
        slave.deserializeFMUState(blob, restored)
        slave.setFMUState(restored)
        slave.freeFMUState(restored)
        assert run(100, 50) == first, fmu.name
        assert not ins or len({tuple(r) for r in first}) > 1, fmu.name  # driven models: the outputs move
        slave.terminate()
        slave.freeInstance()


@pytest.mark.slow
def test_the_fmi3_build_is_byte_reproducible(tmp_path):
    """Two independent builds, the same bytes (both here: the session's build may predate an edit)."""
    from bilateral.build import fmi3 as native_fmi3

    first, second = (native_fmi3.build_all(tmp_path / d, fmi2_platforms=("linux64",),
                                           only=["BilateralController"], verbose=False)[0] for d in ("a", "b"))
    assert first.read_bytes() == second.read_bytes()


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
def test_a_second_free_instance_is_refused_under_valgrind(host3, e3):
    """Issue 28, item 6: fmi3FreeInstance twice with the same pointer (a host's mistake).  The guard
    clears the magic with a store the optimiser keeps (a volatile lvalue; `f->magic = 0; free(f)` was
    a dead store at -O2), so the second call is refused: valgrind sees no invalid free.  (It still
    reports the guard's read of the freed block: a use-after-free check cannot be reliable in C.)"""
    script = "\n".join(e3.start() + ["exit 0", "freetwice 0"]) + "\n"
    proc = subprocess.run(["valgrind", "--error-exitcode=0", str(host3), "/dev/stdin"], input=script,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "= freed" in proc.stdout
    assert "Invalid free" not in proc.stderr and "double free" not in proc.stderr, proc.stderr[-3000:]
