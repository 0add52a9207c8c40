"""Not part of `make test` (`make test-foreign`): the shipped binaries of the other platforms, run on
this machine against linux64, bit for bit.

What runs: the native FMI 2.0 FMUs (MotorPlant, TransportDelay, SignalSource, BilateralController)
and the loop FMU (BilateralLoop.fmu) as build_fmu.py builds them, with the binaries it ships --
``win64`` (PE DLLs, under wine64) and ``aarch64-linux`` (glibc 2.17 ELF, under qemu-aarch64 with
Debian's aarch64 glibc, libc6-arm64-cross) -- each loaded by ``tests/native/foreign_host.c`` built
for that platform (zig), against the ``linux64`` binaries in the same host built with gcc.  The
shipped library itself is loaded (LoadLibrary/dlopen), not its sources relinked into a test
executable: what is compared is what a user gets.  Reals cross the host boundary as the hex of
their bits, never through a C runtime's printf/strtod.

Per shipped parameter set (ssp/parameters/*.ssv):

- the loop FMU with the set's start values (``BilateralLoop/<set>.txt``) for :data:`SECONDS`:
  every output after every step;
- every component of the set's SSD (two motors, two delays per axis, the source, the controller)
  as its own FMU with the set's start values, replayed on its inputs as the linux64 loop run
  recorded them (the loop's outputs through the SSD's connections): every output at every step.

Each comparison counts the values that differ and their max |diff| (printed, and written to
``build/foreign-report.tsv``) and asserts none does.  The file is not named test_*.py on purpose:
`make test` does not collect it."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HOST_SRC = ROOT / "tests" / "native" / "foreign_host.c"
REPORT = ROOT / "build" / "foreign-report.tsv"
MODELS = ("MotorPlant", "TransportDelay", "SignalSource", "BilateralController")
SETS = sorted(p.stem for p in (ROOT / "ssp" / "parameters").glob("*.ssv"))
SECONDS = float(os.environ.get("BILATERAL_FOREIGN_SECONDS", "10"))
WINE = shutil.which("wine64") or ("/usr/lib/wine/wine64" if os.access("/usr/lib/wine/wine64", os.X_OK) else None)
AARCH64_LIBC = Path("/usr/aarch64-linux-gnu")  # Debian's libc6-arm64-cross
QEMU = shutil.which("qemu-aarch64")

#: platform -> (FMI 2.0 binaries folder, zig target of the host, why it cannot run here or None)
PLATFORMS = {
    "win64": ("win64", "x86_64-windows-gnu", None if WINE else "wine64 is not installed"),
    "aarch64-linux": ("aarch64-linux", "aarch64-linux-gnu.2.17",
                      None if QEMU and AARCH64_LIBC.is_dir() else "qemu-user or libc6-arm64-cross is not installed"),
}
#: BILATERAL_FOREIGN_PLATFORMS="aarch64-linux" (space-separated): only those
_ONLY = os.environ.get("BILATERAL_FOREIGN_PLATFORMS", "").split()
for _p in PLATFORMS:
    if _ONLY and _p not in _ONLY:
        PLATFORMS[_p] = (*PLATFORMS[_p][:2], "not in BILATERAL_FOREIGN_PLATFORMS")


# ----------------------------------------------------------------------------- hosts
def bits(x: float) -> str:
    return struct.pack(">d", float(x)).hex()


def unbits(h: str) -> float:
    return struct.unpack(">d", bytes.fromhex(h))[0]


class Host:
    """foreign_host.c built for one platform, with how to run it and name files for it."""

    def __init__(self, platform: str, exe: Path):
        self.platform, self.exe = platform, exe

    def path(self, p: Path) -> str:
        p = Path(p).resolve()
        return "Z:" + str(p).replace("/", "\\") if self.platform == "win64" else str(p)

    def uri(self, folder: Path) -> str:
        return "file:///Z:" + str(Path(folder).resolve()) if self.platform == "win64" else Path(folder).resolve().as_uri()

    def run(self, lines: list) -> list:
        """The answer lines ("= ...") of a script (log lines dropped, returned in an error)."""
        with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False, dir=self.exe.parent) as f:
            f.write("\n".join(lines) + "\n")
            script = Path(f.name)
        cmd = {"win64": [WINE, str(self.exe), self.path(script)],
               "aarch64-linux": [QEMU, "-L", str(AARCH64_LIBC), str(self.exe), str(script)]}.get(
            self.platform, [str(self.exe), str(script)])
        env = {**os.environ, "WINEDEBUG": "-all"}
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=env)
        finally:
            script.unlink()
        if proc.returncode:
            raise RuntimeError(f"{self.platform} host exit {proc.returncode}: {proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        return [line[2:].split() for line in proc.stdout.splitlines() if line.startswith("= ")]


def build_host(platform: str, out: Path) -> Host:
    from native_host import FMI_HEADERS, WARNINGS

    from bilateral.build import toolchain

    if platform == "linux64":  # a test tool, not shipped: the machine's gcc with its warnings
        exe = out / "foreign-host"
        cmd = ["cc", "-std=c99", "-O1", *WARNINGS, "-I", str(FMI_HEADERS), str(HOST_SRC), "-o", str(exe), "-ldl"]
    else:
        exe = out / ("foreign-host.exe" if platform == "win64" else f"foreign-host-{platform}")
        cmd = [*toolchain.zig_cc(), "-target", PLATFORMS[platform][1], "-std=c99", "-O1", *WARNINGS, "-I",
               str(FMI_HEADERS), str(HOST_SRC), "-o", str(exe), *(["-ldl"] if "linux" in platform else [])]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return Host(platform, exe)


# ------------------------------------------------------------------------ the FMUs
class Unpacked:
    """An extracted FMU: its variables and its binary per platform."""

    def __init__(self, fmu: Path, into: Path):
        import fmpy

        self.md = fmpy.read_model_description(str(fmu))
        fmpy.extract(str(fmu), unzipdir=str(into))
        self.dir, self.ident = into, self.md.coSimulation.modelIdentifier
        self.vars = {v.name: v for v in self.md.modelVariables}

    def binary(self, platform: str) -> Path:
        folder = "linux64" if platform == "linux64" else PLATFORMS[platform][0]
        suffix = ".dll" if platform == "win64" else ".so"
        return self.dir / "binaries" / folder / f"{self.ident}{suffix}"

    def set_line(self, ident: int, name: str, value) -> str:
        v = self.vars[name]
        if v.type == "Real":
            return f"setr {ident} {v.valueReference} {bits(value)}"
        if v.type == "Boolean":
            return f"setb {ident} {v.valueReference} {int(value in (True, 1, '1', 'true'))}"
        return f"seti {ident} {v.valueReference} {int(value)}"

    def outputs(self) -> dict:
        """{"r"|"i"|"b": [output names]} in declaration order."""
        out = {"r": [], "i": [], "b": []}
        for v in self.md.modelVariables:
            if v.causality == "output":
                out["r" if v.type == "Real" else "b" if v.type == "Boolean" else "i"].append(v.name)
        return out

    def get_lines(self, ident: int) -> list:
        return [f"get{k} {ident} {' '.join(str(self.vars[n].valueReference) for n in names)}"
                for k, names in self.outputs().items() if names]


def run_lines(fmu: Unpacked, host: Host, ident: int, params: dict, rows: list, h: float) -> tuple:
    """(script lines, tags) of a run: ``params`` (name -> value) and ``rows[0]`` (inputs) in
    initialization mode, then per further row its inputs and doStep; all outputs after
    exitInitializationMode and after each step.  ``rows``: [{input: value}]; for a model without
    inputs, [{}] * (steps + 1).  Every line has one answer; tags: "s" for exit/doStep, "r"/"i"/"b"
    for the outputs read, None otherwise."""
    gets = [(k, line) for k, line in zip([k for k, n in fmu.outputs().items() if n], fmu.get_lines(ident))]
    lines = [f"load {ident} {host.path(fmu.binary(host.platform))}",
             f"inst {ident} {fmu.md.guid} {host.uri(fmu.dir / 'resources')}", f"setup {ident}", f"enter {ident}"]
    lines += [fmu.set_line(ident, k, v) for k, v in params.items()]
    lines += [fmu.set_line(ident, k, v) for k, v in rows[0].items()]
    tags = [None] * len(lines)
    lines.append(f"exit {ident}")
    tags.append("s")
    for k, row in enumerate([None, *rows[1:]]):
        if row is not None:
            ins = [fmu.set_line(ident, n, v) for n, v in row.items()]
            lines += [*ins, f"step {ident} {bits((k - 1) * h)} {bits(h)}"]
            tags += [None] * len(ins) + ["s"]
        lines += [line for _, line in gets]
        tags += [kind for kind, _ in gets]
    lines += [f"terminate {ident}", f"free {ident}"]
    return lines, tags + [None, None]


def output_rows(answers: list, tags: list) -> tuple:
    """(statuses, rows) of a run's answers (one per script line): the status of exitInitializationMode
    and of each doStep up to the first that is not OK, and every output value (ints as floats) at
    each communication point up to the last OK one."""
    statuses, rows, row = [], [], None
    for a, tag in zip(answers, tags):
        if tag == "s":
            if statuses and statuses[-1] != 0:
                break
            statuses.append(int(a[0]))
            row = [] if statuses[-1] == 0 else None
            if row is not None:
                rows.append(row)
        elif tag and row is not None:
            row += [unbits(x) if tag == "r" else float(x) for x in a[1:]] if a[0] == "0" else [np.nan]
    return statuses, rows


def compare(a: list, b: list) -> tuple:
    """(values compared, values that differ (NaN equal to NaN), max |diff|) over the common rows."""
    n = min(len(a), len(b))
    if n == 0:
        return 0, 0, 0.0
    x, y = np.array(a[:n], dtype=float), np.array(b[:n], dtype=float)
    same = (x.view(np.uint64) == y.view(np.uint64)) | (np.isnan(x) & np.isnan(y))
    diff = np.abs(x - y)[~same]
    return x.size + abs(len(a) - len(b)) * x.shape[1], int((~same).sum()) + abs(len(a) - len(b)) * x.shape[1], \
        float(np.nanmax(diff)) if diff.size else 0.0


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def shipped(tmp_path_factory) -> Path:
    """The native FMUs and the loop FMU as build_fmu.py ships them, for linux64 and the foreign
    platforms that can run here (BILATERAL_FOREIGN_DIST: an existing dist/ instead)."""
    from bilateral.build import dist, fmi2

    given = os.environ.get("BILATERAL_FOREIGN_DIST")
    if given:
        return Path(given).resolve()
    out = tmp_path_factory.mktemp("dist")
    platforms = ("linux64", *(p for p, (_, _, why) in PLATFORMS.items() if why is None))
    for m in MODELS:
        fmi2.build_native(m, out / "native", platforms, verbose=False)
    dist.build_loop_fmu(out, out / "native", verbose=False, platforms=platforms)
    return out


@pytest.fixture(scope="module")
def unpacked(shipped, tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("unpacked")
    fmus = {m: Unpacked(shipped / "native" / f"{m}.fmu", base / m) for m in MODELS}
    fmus["BilateralLoop"] = Unpacked(shipped / "BilateralLoop.fmu", base / "BilateralLoop")
    return fmus


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("hosts")
    return {p: build_host(p, out) for p in ("linux64", *(p for p, (_, _, why) in PLATFORMS.items() if why is None))}


@pytest.fixture(scope="module")
def systems(shipped, tmp_path_factory) -> dict:
    """Per set the master's System of its SSD variant (components, connections, start values)."""
    from bilateral.build.loop import _system

    tmp = tmp_path_factory.mktemp("systems")
    out = {s: _system(shipped / "native", s, tmp) for s in SETS}
    yield out
    for s in out.values():
        s.close()


@pytest.fixture(scope="module")
def report():
    rows = []
    yield rows
    REPORT.parent.mkdir(exist_ok=True)
    text = "platform\tset\tfmu\tvalues\tdiffering\tmax_abs_diff\n" + "".join(
        f"{p}\t{s}\t{f}\t{n}\t{d}\t{m:.3g}\n" for p, s, f, n, d, m in rows)
    REPORT.write_text(text)
    print(f"\n{text}(written to {REPORT})")


def loop_params(loop: Unpacked, shipped: Path, name: str) -> dict:
    pairs = (shipped / "BilateralLoop" / f"{name}.txt").read_text().split()
    return dict(zip(pairs[::2], pairs[1::2]))


_LINUX_LOOPS: dict = {}


def linux_loop(loop: Unpacked, hosts: dict, shipped: Path, name: str, h: float, steps: int) -> tuple:
    """The linux64 loop run of a set (statuses, rows), once per set."""
    if name not in _LINUX_LOOPS:
        lines, tags = run_lines(loop, hosts["linux64"], 0, _typed(loop, loop_params(loop, shipped, name)),
                                [{}] * (steps + 1), h)
        _LINUX_LOOPS[name] = output_rows(hosts["linux64"].run(lines), tags)
    return _LINUX_LOOPS[name]


def _typed(fmu: Unpacked, params: dict) -> dict:
    out = {}
    for k, v in params.items():
        t = fmu.vars[k].type
        out[k] = float(v) if t == "Real" else (v in ("true", "1")) if t == "Boolean" else int(v)
    return out


def _step(loop: Unpacked) -> float:
    return float(loop.md.defaultExperiment.stepSize)


# ------------------------------------------------------------------------------ tests
@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("platform", list(PLATFORMS))
def test_loop_fmu_equals_linux64(platform, name, unpacked, hosts, shipped, report):
    if PLATFORMS[platform][2]:
        pytest.skip(PLATFORMS[platform][2])
    loop = unpacked["BilateralLoop"]
    h = _step(loop)
    steps = int(round(SECONDS / h))
    ref_status, ref = linux_loop(loop, hosts, shipped, name, h, steps)
    lines, tags = run_lines(loop, hosts[platform], 0, _typed(loop, loop_params(loop, shipped, name)),
                            [{}] * (steps + 1), h)
    status, got = output_rows(hosts[platform].run(lines), tags)
    n, d, m = compare(got, ref)
    report.append((platform, name, "BilateralLoop", n, d, m))
    print(f"\n{platform} {name} BilateralLoop: {len(got)} rows, {d} of {n} values differ, max |diff| {m:.3g}")
    assert len(ref) > 1 and status == ref_status
    assert d == 0, f"{d} of {n} values differ, max |diff| {m:.3g}"


def component_runs(system, loop_rows: list, loop: Unpacked, fmus: dict) -> list:
    """Per component of the set's SSD: (name, model, parameters, input rows), the inputs taken from
    the linux64 loop run (the source's output at the same communication point, through the
    connection's linear transformation)."""
    from bilateral.build.loop import COUPLING

    names = [n for kind in ("r", "i", "b") for n in loop.outputs()[kind]]
    col = {n: i for i, n in enumerate(names)}
    starts = system.start_values(COUPLING)
    out = []
    for c in system.components:
        model = c.model_description.modelName
        fmu = fmus[model]
        params = {k: v for k, (v, _) in starts[c.name].items() if fmu.vars[k].causality == "parameter"}
        conns = [conn for conn in system.connections if conn.dst is c]
        rows = []
        for r in loop_rows:
            row = {}
            for conn in conns:
                x = r[col[f"{conn.src.name}.{conn.src_var}"]]
                row[conn.dst_var] = x * conn.factor + conn.offset if conn.transformed else x
            rows.append(row)
        out.append((c.name, model, params, rows))
    return out


@pytest.mark.parametrize("name", SETS)
@pytest.mark.parametrize("platform", list(PLATFORMS))
def test_every_native_fmu_equals_linux64_on_the_recorded_loop(platform, name, unpacked, hosts, shipped, systems,
                                                              report):
    if PLATFORMS[platform][2]:
        pytest.skip(PLATFORMS[platform][2])
    loop = unpacked["BilateralLoop"]
    h = _step(loop)
    _, loop_rows = linux_loop(loop, hosts, shipped, name, h, int(round(SECONDS / h)))
    runs = component_runs(systems[name], loop_rows, loop, unpacked)
    answers, spans = {}, {}
    for p in ("linux64", platform):
        lines, spans[p] = [], []
        for ident, (_, model, params, rows) in enumerate(runs):
            more, tags = run_lines(unpacked[model], hosts[p], ident, params, rows, h)
            spans[p].append((len(lines), tags))
            lines += more
        answers[p] = hosts[p].run(lines)
    bad = []
    for k, (comp, model, _, _) in enumerate(runs):
        res = {p: output_rows(answers[p][spans[p][k][0]:], spans[p][k][1]) for p in answers}
        n, d, m = compare(res[platform][1], res["linux64"][1])
        report.append((platform, name, f"{comp}:{model}", n, d, m))
        print(f"\n{platform} {name} {comp} ({model}): {len(res[platform][1])} rows, {d} of {n} values differ, "
              f"max |diff| {m:.3g}")
        if d or res[platform][0] != res["linux64"][0]:
            bad.append((comp, d, n, m))
    assert not bad, bad
