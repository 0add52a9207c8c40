"""Helpers of the native-edition tests: build the plain C host (tests/native/host.c), write its
scripts, read its answers.  No Python runs in the host's process."""

from __future__ import annotations

import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import fmpy

ROOT = Path(__file__).resolve().parents[1]
HOST_SRC = ROOT / "tests" / "native" / "host.c"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
WARNINGS = ("-Wall", "-Wextra", "-Werror")
SANITIZE = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=undefined")
H = 0.002


#: the flags of the native FMUs' C (bilateral.build.toolchain.CFLAGS: no FMA contraction), strict ISO C
STRICT_C = ("-std=c99", "-ffp-contract=off", *WARNINGS, "-pedantic", "-O2")


def compile_library(sources: Iterable[Path], out: Path):
    """``out``, a shared library of the C ``sources`` compiled as the FMUs' C is (:data:`STRICT_C`), loaded
    with ctypes; the test is skipped on a machine without a C compiler."""
    import ctypes
    import shutil

    import pytest

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    subprocess.run([cc, *STRICT_C, "-shared", "-fPIC", *map(str, sources), "-o", str(out), "-lm"], check=True)
    return ctypes.CDLL(str(out))


def compile_host(out: Path, flags: Iterable[str] = ()) -> Path:
    cmd = ["cc", "-std=c99", "-O1", *WARNINGS, *flags, "-pthread", "-I", str(FMI_HEADERS), str(HOST_SRC), "-o",
           str(out), "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


@dataclass
class Fmu:
    """An extracted FMU: where its binary is, its GUID, resource URI and variables."""

    path: Path
    unzipdir: Path
    binary: Path
    guid: str
    uri: str
    vars: dict  # name -> fmpy ScalarVariable

    @classmethod
    def open(cls, fmu: Path, unzipdir: Optional[Path] = None) -> "Fmu":
        md = fmpy.read_model_description(str(fmu))
        unzipdir = Path(unzipdir or tempfile.mkdtemp(prefix="bl_native_test_"))
        fmpy.extract(str(fmu), unzipdir=str(unzipdir))
        ident = md.coSimulation.modelIdentifier
        binary = unzipdir / "binaries" / "linux64" / f"{ident}.so"
        return cls(Path(fmu), unzipdir, binary, md.guid, (unzipdir / "resources").as_uri(),
                   {v.name: v for v in md.modelVariables})

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set_line(self, ident: int, name: str, value) -> str:
        v = self.vars[name]
        if v.type == "Real":
            return f"setr {ident} {v.valueReference} {float(value)!r}"
        if v.type == "Boolean":
            return f"setb {ident} {v.valueReference} {int(bool(value))}"
        return f"seti {ident} {v.valueReference} {int(value)}"


@dataclass
class Answer:
    results: list  # the "= ..." lines, in order, without "= "
    logs: list  # (status, category, message)
    rows: list  # "row ..." lines of a loop, as float lists
    allocs: Optional[int]
    returncode: int
    stdout: str
    stderr: str


def run_host(host: Path, lines: Iterable[str], env: Optional[dict] = None, timeout: float = 120) -> Answer:
    script = "\n".join(lines) + "\n"
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write(script)
        name = f.name
    try:
        proc = subprocess.run([str(host), name], capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, **(env or {})})
    finally:
        os.unlink(name)
    results, logs, rows, allocs = [], [], [], None
    for line in proc.stdout.splitlines():
        if line.startswith("= "):
            results.append(line[2:])
        elif line.startswith("log "):
            _, _inst, status, cat, msg = line.split(" ", 4)
            logs.append((int(status), cat, msg))
        elif line.startswith("row "):
            rows.append([float(x) for x in line.split()[1:]])
        elif line.startswith("allocs "):
            allocs = int(line.split()[1])
    return Answer(results, logs, rows, allocs, proc.returncode, proc.stdout, proc.stderr)


def init_lines(fmu: Fmu, params: dict, inputs: dict, ident: int = 0, logging: int = 0, name: str = "c") -> list:
    """load, instantiate, setupExperiment, enterInitializationMode, the parameters and inputs."""
    out = [f"load {ident} {fmu.binary}", f"inst {ident} {name} {fmu.guid} {fmu.uri} {logging}",
           f"setup {ident} 0.0", f"enter {ident}"]
    out += [fmu.set_line(ident, k, v) for k, v in params.items()]
    out += [fmu.set_line(ident, k, v) for k, v in inputs.items()]
    return out


def replay_lines(fmu: Fmu, params: dict, rows: list, outputs: Iterable[str], h: float = H, ident: int = 0) -> list:
    """A sampled run: the inputs of rows[0] at initialization, rows[k] before doStep k; the outputs
    read after exitInitializationMode and after each doStep.  rows: list of {input: value}."""
    outs = " ".join(str(fmu.vr(n)) for n in outputs if fmu.vars[n].type == "Real")
    ints = " ".join(str(fmu.vr(n)) for n in outputs if fmu.vars[n].type != "Real")
    lines = init_lines(fmu, params, rows[0], ident)
    lines += [f"exit {ident}", f"getr {ident} {outs}"] + ([f"geti {ident} {ints}"] if ints else [])
    t = 0.0
    for row in rows[1:]:
        lines += [fmu.set_line(ident, k, v) for k, v in row.items()]
        lines += [f"step {ident} {t!r} {h!r}", f"getr {ident} {outs}"] + ([f"geti {ident} {ints}"] if ints else [])
        t = t + h
    return lines + [f"terminate {ident}", f"free {ident}"]


def replay_results(answer: Answer, outputs: Iterable[str], fmu: Fmu) -> list:
    """The output rows of :func:`replay_lines` (Reals then Integers per row), stopping at a refusal."""
    reals = [n for n in outputs if fmu.vars[n].type == "Real"]
    ints = [n for n in outputs if fmu.vars[n].type != "Real"]
    res = [r for r in answer.results if r not in ("loaded", "instance", "freed")]
    rows, i = [], 0
    # skip the status lines of setup/enter/sets/exit; then (getr, geti) after each exit/step; stop at
    # the first refused step (a single non-zero status once the run is under way)
    while i < len(res):
        parts = res[i].split()
        if rows and len(parts) == 1 and parts[0] != "0":
            break
        if len(parts) == 1 + len(reals) and parts[0] == "0" and len(reals) > 0:
            row = [float(x) for x in parts[1:]]
            if ints:
                row += [float(x) for x in res[i + 1].split()[1:]]
                i += 1
            rows.append(row)
        i += 1
    return rows


def python_replay(fmu_path: Path, params: dict, rows: list, outputs: Iterable[str], h: float = H) -> list:
    """The same run as :func:`replay_lines` through fmpy (the pythonfmu edition or the native one)."""
    from fmu_host import Instance

    outputs = list(outputs)
    out = []
    with Instance(fmu_path) as m:
        # not m.initialize(**params): a parameter may be called start_time (SignalSource)
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        m.set(**params, **rows[0])
        m.fmu.exitInitializationMode()
        out.append([float(x) for x in m.get(*outputs)])
        for row in rows[1:]:
            m.set(**row)
            if m.step(h) != 0:
                break
            out.append([float(x) for x in m.get(*outputs)])
    return out


def sanitized_copy(fmu: Fmu, tmp: Path) -> Fmu:
    """The FMU's own sources/ built with -fsanitize=address,undefined (the same Fmu otherwise)."""
    so = Path(tmp) / fmu.binary.name
    src = fmu.unzipdir / "sources"
    subprocess.run(["cc", "-std=c99", "-O1", "-g", "-fPIC", "-shared", *WARNINGS, *SANITIZE, "-ffp-contract=off",
                    "-I", str(src), *map(str, sorted(src.glob("*.c"))), "-o", str(so), "-lm"],
                   check=True, capture_output=True, text=True)
    return Fmu(fmu.path, fmu.unzipdir, so, fmu.guid, fmu.uri, fmu.vars)


SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
