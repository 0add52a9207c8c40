"""Reading a checks file (TOML) into :class:`Case` objects, every problem one line with the
file and the line (:class:`ChecksFileError`).

Layout (docs/check.md)::

    [vars]                      # ${name} in paths; --var name=value overrides
    dist = "../dist"

    [defaults]                  # any case key, for every case
    system = "${dist}/bilateral-native.ssp"
    stop = 1.0
    step = 0.002

    [[case]]
    name = "robust"
    parameter_set = "robust-bilateral"
    set = {"controller.k1" = 5.0}          # or ["controller.k1=5.0"], like --set
    requirements = ["rms(scan_mirror.theta - detector.theta, 0.5, 1) <= 0.01"]
    matrix = {engine = ["master", "libcosim"]}
    [[case.reference]]
    file = "references/robust.csv"
    signals = ["scan_mirror.theta"]
    tube = {dx = 20, dy = 0.02}            # or abs_tol / rel_tol
"""

from __future__ import annotations

import itertools
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

from . import expr as _expr

ENGINES = ("master", "master-reference", "libcosim", "fmpy")  # fmpy: one FMU (system = "x.fmu")
COUPLINGS = ("gauss-seidel", "jacobi")
EXPECTS = ("diverged", "fmu-error")  # a case may expect its run to stop (the project's diverging sets)
CASE_KEYS = {"name", "system", "parameter_set", "set", "start", "stop", "step", "coupling", "engine",
             "requirements", "requirement", "reference", "matrix", "input", "expect"}
REFERENCE_KEYS = {"file", "signals", "tube", "abs_tol", "rel_tol", "decimate", "max_outliers"}
MATRIX_KEYS = {"parameter_set", "engine", "coupling"}  # and "component.variable" (a --set value)
_VAR = re.compile(r"\$\{([A-Za-z_][A-Za-z_0-9]*)\}")


class ChecksFileError(ValueError):
    """A bad checks file or a missing input: ``file:line: reason`` (one line)."""

    def __init__(self, path, line: Optional[int], reason: str):
        self.path, self.line, self.reason = str(path), line, reason
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Requirement:
    name: str
    text: str
    tree: object
    line: Optional[int]


@dataclass(frozen=True)
class Reference:
    file: Path
    signals: tuple
    method: str  # "tube" (fmpy's validate_signal) | "tolerance"
    dx: int = 20
    dy: float = 0.01
    abs_tol: float = 0.0
    rel_tol: float = 0.0
    decimate: int = 1
    max_outliers: int = 0
    line: Optional[int] = None


@dataclass(frozen=True)
class Case:
    """One run and what it must meet (a matrix is already expanded)."""

    name: str
    system: Path
    parameter_set: Optional[str]
    overrides: tuple  # ("c.v=value", ...)
    start: Optional[float]
    stop: Optional[float]
    step: Optional[float]
    coupling: Optional[str]
    engine: str
    requirements: tuple
    references: tuple
    line: Optional[int]
    source: str  # the checks file
    index: int = 0  # position in the file's expanded order
    values: tuple = field(default=())  # the matrix values of this expansion: ((key, value), ...)
    expect: Optional[str] = None  # the run must stop this way: "diverged" | "fmu-error"
    input: Optional[Path] = None  # one FMU's input file (fmpy's CSV: "time", then the inputs)


class _Lines:
    """Finds the line of a case, a key in it, or a string in it (tomllib gives no positions)."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.case_starts = [i + 1 for i, ln in enumerate(self.lines) if re.match(r"\s*\[\[\s*case\s*\]\]", ln)]

    def case(self, k: int) -> Optional[int]:
        return self.case_starts[k] if k < len(self.case_starts) else None

    def _span(self, k: Optional[int]) -> range:
        if k is None:
            return range(1, len(self.lines) + 1)
        start = self.case(k) or 1
        end = self.case_starts[k + 1] if k + 1 < len(self.case_starts) else len(self.lines) + 1
        return range(start, end)

    def key(self, k: Optional[int], key: str) -> Optional[int]:
        k_ = re.escape(key)  # key = ..., "key" = ..., or inside an inline table: {key = ...
        pat = re.compile(rf"\s*(\"{k_}\"|'{k_}'|{k_})\s*=|.*[{{,]\s*\"?{k_}\"?\s*=")
        for n in self._span(k):
            if pat.match(self.lines[n - 1]):
                return n
        for n in self._span(None):  # not in the case: from [defaults]
            if pat.match(self.lines[n - 1]) and (not self.case_starts or n < self.case_starts[0]):
                return n
        return self.case(k) if k is not None else None

    def text(self, k: Optional[int], needle: str) -> Optional[int]:
        needle = needle.strip()
        for n in self._span(k):
            if needle and needle[:40] in self.lines[n - 1]:
                return n
        return self.case(k)

    def header(self, k: int, name: str, j: int) -> Optional[int]:
        hits = [n for n in self._span(k) if re.match(rf"\s*\[\[\s*case\.{name}\s*\]\]", self.lines[n - 1])]
        return hits[j] if j < len(hits) else self.case(k)


def substitute(value: str, variables: dict, err) -> str:
    """``${name}`` replaced from ``variables`` (err(reason) on an unknown one)."""
    def one(m):
        if m.group(1) not in variables:
            err(f"unknown variable ${{{m.group(1)}}} (define it in [vars] or with --var {m.group(1)}=...)")
        return str(variables[m.group(1)])
    return _VAR.sub(one, value)


def _number(v, what: str, err) -> Optional[float]:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        err(f"{what} must be a number, not {v!r}")
    return float(v)


def _overrides(v, err) -> tuple:
    if v is None:
        return ()
    if isinstance(v, dict):
        out = []
        for k, x in v.items():
            if isinstance(x, bool):
                x = "true" if x else "false"
            out.append(f"{k}={x}")
        return tuple(out)
    if isinstance(v, list) and all(isinstance(x, str) and "=" in x for x in v):
        return tuple(v)
    err("set must be a table {\"component.variable\" = value} or a list of \"component.variable=value\"")


def load_checks(path, variables: Optional[dict] = None) -> list:
    """The expanded cases of a checks file (:class:`ChecksFileError` on any problem, before
    anything runs).  ``variables`` override the file's ``[vars]``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ChecksFileError(path, None, f"cannot read the checks file: {exc.strerror or exc}")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        reason = re.sub(r" \(at (line|end of document).*", "", str(exc))
        line = int(m.group(1)) if m else max(1, len(text.splitlines()))  # "at end of document"
        raise ChecksFileError(path, line, f"not valid TOML: {reason}")
    lines = _Lines(text)

    def fail(line, reason):
        raise ChecksFileError(path, line, reason)

    for key in doc:
        if key not in ("vars", "defaults", "case"):
            fail(lines.key(None, key) or 1, f"unknown table {key!r} (vars, defaults, case)")
    variables = {**{k: str(v) for k, v in doc.get("vars", {}).items()}, **(variables or {})}
    defaults = doc.get("defaults", {})
    for key in defaults:
        if key not in CASE_KEYS - {"name", "matrix", "reference", "requirements", "requirement"}:
            fail(lines.key(None, key), f"unknown key {key!r} in [defaults]")
    cases = doc.get("case")
    if not isinstance(cases, list) or not cases:
        fail(None, "no [[case]] in the checks file")
    out: list = []
    names: dict = {}
    for k, raw in enumerate(cases):
        for c in _case(path, lines, k, {**defaults, **raw}, variables, fail):
            if c.name in names:
                fail(c.line, f"case name {c.name!r} is used twice (also line {names[c.name]})")
            names[c.name] = c.line
            out.append(replace(c, index=len(out)))
    return out


def _case(path: Path, lines: _Lines, k: int, raw: dict, variables: dict, fail) -> list:
    line = lines.case(k)

    def err_at(key):
        return lambda reason: fail(lines.key(k, key), reason)

    for key in raw:
        if key not in CASE_KEYS:
            fail(lines.key(k, key), f"unknown key {key!r} in a case (known: {', '.join(sorted(CASE_KEYS))})")
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip():
        fail(line, "a case needs a name (name = \"...\")")
    if "system" not in raw:
        fail(line, f"case {name!r}: no system (system = \"x.ssp\", here or in [defaults])")
    system_text = substitute(str(raw["system"]), variables, err_at("system"))
    system = (path.parent / system_text).resolve() if not Path(system_text).is_absolute() else Path(system_text)
    if not system.exists():
        fail(lines.key(k, "system"), f"case {name!r}: the system {system_text!r} does not exist ({system})")
    engine = raw.get("engine", "master")
    input_file = None
    if system.suffix.lower() == ".fmu":  # one FMU, fed by an input file, run by fmpy
        if raw.get("engine", "fmpy") != "fmpy" or raw.get("coupling"):
            fail(lines.key(k, "system"), f"case {name!r}: one FMU runs with fmpy (engine = \"fmpy\"), "
                 "without coupling")
        engine = "fmpy"
        if "input" in raw:
            text = substitute(str(raw["input"]), variables, err_at("input"))
            input_file = Path(text) if Path(text).is_absolute() else (path.parent / text).resolve()
            if not input_file.is_file():
                fail(lines.key(k, "input"), f"case {name!r}: the input file {text!r} does not exist ({input_file})")
    elif "input" in raw:
        fail(lines.key(k, "input"), f"case {name!r}: an input file goes with one FMU (system = \"x.fmu\"), "
             "not an SSP")
    expect = raw.get("expect")
    if expect not in (None, *EXPECTS):
        fail(lines.key(k, "expect"), f"expect {expect!r}: one of {', '.join(EXPECTS)} "
             "(or leave it out: the run must end)")
    coupling = raw.get("coupling")
    base = dict(
        name=name, system=system, parameter_set=raw.get("parameter_set"),
        overrides=_overrides(raw.get("set"), err_at("set")),
        start=_number(raw.get("start"), "start", err_at("start")),
        stop=_number(raw.get("stop"), "stop", err_at("stop")),
        step=_number(raw.get("step"), "step", err_at("step")),
        coupling=coupling, engine=engine, line=line, source=str(path), expect=expect, input=input_file,
    )
    reqs = raw.get("requirements", [])
    if not isinstance(reqs, list):
        fail(lines.key(k, "requirements"), "requirements must be a list of strings or {name, expr} tables")
    more = raw.get("requirement", [])  # [[case.requirement]] tables: name, expr
    if not isinstance(more, list):
        fail(lines.key(k, "requirement"), "write [[case.requirement]] tables with name and expr")
    reqs = reqs + more
    requirements = []
    for j, r in enumerate(reqs):
        if isinstance(r, str):
            rname, rtext = r, r
        elif isinstance(r, dict) and isinstance(r.get("expr"), str):
            rname, rtext = str(r.get("name", r["expr"])), r["expr"]
        else:
            fail(lines.key(k, "requirements"), f"requirement {j + 1} must be a string or {{name, expr}}")
        rline = lines.text(k, rtext)
        try:
            tree = _expr.parse(rtext)
        except _expr.ExprError as exc:
            fail(rline, f"requirement {rtext!r}: {exc} (column {exc.column})")
        requirements.append(Requirement(rname, rtext, tree, rline))
    refs_raw = raw.get("reference", [])
    if isinstance(refs_raw, dict):
        refs_raw = [refs_raw]
    refs = [_reference(path, lines, k, j, r, variables, fail) for j, r in enumerate(refs_raw)]
    if not requirements and not refs:
        fail(line, f"case {name!r} has neither requirements nor a reference: it checks nothing")
    matrix = raw.get("matrix", {})
    if not isinstance(matrix, dict):
        fail(lines.key(k, "matrix"), "matrix must be a table of lists")
    for key, vals in matrix.items():
        if not isinstance(vals, list) or not vals:
            fail(lines.key(k, key), f"matrix {key!r} must be a non-empty list")
        if key not in MATRIX_KEYS and "." not in key:
            fail(lines.key(k, key), f"matrix key {key!r}: parameter_set, engine, coupling or component.variable")
    keys = list(matrix)
    out = []
    for combo in itertools.product(*(matrix[key] for key in keys)) if keys else [()]:
        values = tuple(zip(keys, combo))
        c = dict(base)
        for key, v in values:
            if key in MATRIX_KEYS:
                c[key] = v
            else:
                c["overrides"] = c["overrides"] + _overrides({key: v}, err_at(key))
        label = ",".join(f"{key}={v}" for key, v in values)
        c["name"] = f"{name}[{label}]" if label else name
        if c["engine"] not in ENGINES:
            fail(lines.key(k, "engine"), f"engine {c['engine']!r}: one of {', '.join(ENGINES)}")
        if c["coupling"] is not None and c["coupling"] not in COUPLINGS:
            fail(lines.key(k, "coupling"), f"coupling {c['coupling']!r}: one of {', '.join(COUPLINGS)}")
        fmt = {"name": name, "case": c["name"], "parameter_set": c["parameter_set"] or "default",
               "engine": c["engine"], "coupling": c["coupling"] or "default",
               **{key.replace(".", "_"): v for key, v in values}}
        try:
            c_refs = tuple(replace(r, file=Path(str(r.file).format(**fmt))) for r in refs)
        except (KeyError, IndexError, ValueError) as exc:
            fail(lines.header(k, "reference", 0), f"reference file name: placeholder {exc} is none of "
                 f"{{{'}, {'.join(fmt)}}} (write {{{{ }}}} for a brace)")
        out.append(Case(**c, requirements=tuple(requirements), references=c_refs, values=values))
    return out


def _reference(path: Path, lines: _Lines, k: int, j: int, r, variables: dict, fail) -> Reference:
    line = lines.header(k, "reference", j)
    if not isinstance(r, dict):
        fail(line, "a reference must be a table (file, signals, tube or abs_tol/rel_tol)")
    for key in r:
        if key not in REFERENCE_KEYS:
            fail(line, f"unknown key {key!r} in a reference (known: {', '.join(sorted(REFERENCE_KEYS))})")
    if not isinstance(r.get("file"), str):
        fail(line, "a reference needs file = \"golden.csv\"")
    signals = r.get("signals")
    if not isinstance(signals, list) or not signals or not all(isinstance(s, str) for s in signals):
        fail(line, "a reference needs signals = [\"component.variable\", ...]")
    file = Path(substitute(r["file"], variables, lambda reason: fail(line, reason)))
    file = file if file.is_absolute() else path.parent / file
    has_tol = "abs_tol" in r or "rel_tol" in r
    if has_tol and "tube" in r:
        fail(line, "a reference has a tube or abs_tol/rel_tol, not both")
    method = "tolerance" if has_tol else "tube"
    kw: dict = {}
    if method == "tube":
        tube = r.get("tube", {})
        if not isinstance(tube, dict) or set(tube) - {"dx", "dy"}:
            fail(line, "tube = {dx = samples, dy = fraction of the reference's range}")
        kw["dx"] = tube.get("dx", 20)
        kw["dy"] = tube.get("dy", 0.01)
        if not isinstance(kw["dx"], int) or kw["dx"] < 1:
            fail(line, "tube dx must be a whole number of samples >= 1")
        _number(kw["dy"], "tube dy", lambda reason: fail(line, reason))
    else:
        for key in ("abs_tol", "rel_tol"):
            kw[key] = _number(r.get(key, 0.0), key, lambda reason: fail(line, reason))
            if kw[key] < 0:
                fail(line, f"{key} must be >= 0")
    decimate = r.get("decimate", 1)
    if not isinstance(decimate, int) or decimate < 1:
        fail(line, "decimate must be a whole number >= 1")
    max_out = r.get("max_outliers", 0)
    if not isinstance(max_out, int) or max_out < 0:
        fail(line, "max_outliers must be a whole number >= 0")
    return Reference(file=file, signals=tuple(signals), method=method, decimate=decimate,
                     max_outliers=max_out, line=line, **kw)
