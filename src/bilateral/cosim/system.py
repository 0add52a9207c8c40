"""A loaded SSP system: components (FMUs extracted once), connections, start values.

``load_system`` reads the SSP (:mod:`bilateral.cosim.ssp`), extracts every
distinct FMU once, reads each modelDescription with fmpy, checks every
connector against its FMU, and resolves all start values, in increasing
precedence:

1. the FMU's own start values (nothing to do);
2. the SSD's ParameterBindings, inline or ``.ssv`` (with ``prefix`` and
   ParameterMapping): bindings at a lower hierarchy level first, so that
   -- as SSP 1.0 specifies -- system-level bindings take precedence over
   component-level ones, and later bindings over earlier ones at a level;
3. the parameter set given to :func:`load_system` (a file path, or a name
   found in the SSP's ``parameters/``, ``resources/`` or
   ``resources/parameters/`` folder), whose names are hierarchical
   (``component.variable``);
4. the overrides (``--set component.variable=value``).

Unlike SSP 1.0 (which lets tools ignore names that match no variable), an
unknown component or variable name is an error here, wherever it comes from.
"""

from __future__ import annotations

import difflib
import io
import fnmatch
import math
import shutil
import tempfile
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

from fmpy import extract, read_model_description
from fmpy import platform as fmpy_platform
from fmpy import platform_tuple as fmpy_platform_tuple

from . import ssp as _ssp
from .errors import AlgebraicLoopError, CosimError, one_line
from .fmi3 import fmi2_types, is_fmi3

COUPLINGS = _ssp.COUPLINGS
DP_LIMIT = 10  # exact minimum-backward-edge ordering up to this many components


# --------------------------------------------------------------------- data
@dataclass(eq=False)
class Component:
    name: str
    source: str
    index: int
    model_description: Any
    unzipdir: str
    variables: dict  # name -> fmpy ModelVariable
    connectors: dict  # SSD connectors: name -> ConnectorInfo
    feedthrough_inputs: set = field(default_factory=set)
    undeclared_dependencies: list = field(default_factory=list)  # outputs without 'dependencies'
    start: dict = field(default_factory=dict)  # variable -> (python value, origin)
    status: Optional[str] = None  # name of an Integer output called 'status'

    def __repr__(self):
        return f"Component({self.name!r}, {self.source!r})"

    def unit(self, var: str) -> Optional[str]:
        return variable_unit(self.variables[var])


@dataclass(eq=False)
class Connection:
    src: Component
    src_var: str
    dst: Component
    dst_var: str
    type: str
    factor: float = 1.0
    offset: float = 0.0
    transformed: bool = False
    where: str = ""

    @property
    def name(self) -> str:
        return f"{self.src.name}.{self.src_var} -> {self.dst.name}.{self.dst_var}"

    @property
    def feedthrough(self) -> bool:
        return self.dst_var in self.dst.feedthrough_inputs

    def __repr__(self):
        return f"Connection({self.name})"


def variable_unit(v) -> Optional[str]:
    if getattr(v, "unit", None):
        return v.unit
    dt = getattr(v, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def _vtype(v) -> str:
    return "Integer" if v.type == "Enumeration" else v.type


# ------------------------------------------------------------------ values
_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


#: an FMI 2.0 Integer (and an Enumeration) is a C int: Int32
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


def _integer_in_range(var, value: int, raw: Any, where: str) -> int:
    """``value`` if it is an Int32 and within the variable's declared min/max; else CosimError (the
    FMU would receive it wrapped to 32 bits: 4294967307 runs as 11)."""
    if not INT32_MIN <= value <= INT32_MAX:
        raise CosimError(f"{where}: {raw!r} is out of the range of an FMI 2.0 {var.type} "
                         f"({INT32_MIN} .. {INT32_MAX})")
    for bound, ok in ((getattr(var, "min", None), lambda b: value >= b), (getattr(var, "max", None),
                                                                          lambda b: value <= b)):
        if bound is None:
            continue
        try:
            b = int(float(bound))
        except (TypeError, ValueError, OverflowError):
            continue
        if not ok(b):
            raise CosimError(f"{where}: {raw!r} is outside {var.name}'s declared range "
                             f"[{var.min if var.min is not None else ''} .. "
                             f"{var.max if var.max is not None else ''}]")
    return value


def parse_value(var, raw: Any, where: str) -> Any:
    """A Python value of the variable's type from a string / number (CosimError if not); an
    Integer or Enumeration must fit an FMI 2.0 Integer (Int32) and its declared min/max."""
    if var.type in ("Integer", "Enumeration"):
        value = _parse_value(var, raw, where)
        return _integer_in_range(var, value, raw, where)
    return _parse_value(var, raw, where)


def _parse_value(var, raw: Any, where: str) -> Any:
    t = var.type
    why = f"not a valid {t} value for {var.name}"
    try:
        if t == "Real":
            if isinstance(raw, bool):
                raise ValueError
            f = float(raw)
            if math.isfinite(f):  # NaN, inf in any spelling (nan, NaN, -INF, Infinity, 1e999): refused
                return f
            why = "not a finite number (NaN and infinities are refused)"
            raise ValueError
        if t in ("Integer", "Enumeration"):
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, int):
                return raw
            if isinstance(raw, float):
                if raw != int(raw):
                    raise ValueError
                return int(raw)
            s = str(raw).strip()
            try:
                return int(s)
            except ValueError:
                f = float(s)
                if f != int(f):
                    raise
                return int(f)
        if t == "Boolean":
            if isinstance(raw, bool):
                return raw
            if isinstance(raw, (int, float)) and raw in (0, 1):
                return bool(raw)
            s = str(raw).strip().lower()
            if s in _TRUE:
                return True
            if s in _FALSE:
                return False
            raise ValueError
        if t == "String":
            return str(raw)
    except (TypeError, ValueError, OverflowError):
        pass
    else:
        raise CosimError(f"{where}: variable type {t} is not supported")
    raise CosimError(f"{where}: {raw!r} is {why}")


def settable(var) -> Optional[str]:
    """None if FMI 2.0 lets a start value be set before initialization; else why not."""
    if var.variability == "constant":
        return "it is a constant"
    if var.causality in ("calculatedParameter", "independent"):
        return f"its causality is {var.causality}"
    if var.causality in ("parameter", "input", "structuralParameter"):
        return None
    if var.initial in ("exact", "approx"):
        return None
    return f"it is a{'n' if var.causality[0] in 'aeiou' else ''} {var.causality} with initial={var.initial}"


_TYPE_OK = {
    ("Real", "Real"), ("Integer", "Integer"), ("Integer", "Real"), ("Boolean", "Boolean"),
    ("String", "String"), ("Enumeration", "Integer"), ("Integer", "Enumeration"),
    ("Enumeration", "Enumeration"),
}


# ------------------------------------------------------------------- system
class System:
    """An SSP loaded for co-simulation (see :func:`load_system`)."""

    def __init__(self, info: _ssp.SSPInfo, components: list, connections: list, tmpdir: str):
        self.info = info
        self.path = info.path
        self.name = info.name
        self.components = components
        self.by_name = {c.name: c for c in components}
        self.connections = connections
        self.warnings: list[str] = []
        self.parameter_set: Optional[str] = None
        self.overrides: list[tuple] = []
        exp = info.experiment
        self.start_time = exp.start if exp.start is not None else 0.0
        self.stop_time = exp.stop
        self.step_size = exp.step
        self.step_origin = exp.step_origin
        self.coupling = exp.coupling or "gauss-seidel"
        self._order = None
        self.order_origin = "computed (fewest backward connections, then SSD order)"
        if exp.order is not None:
            self.set_order(exp.order, f"annotation {_ssp.ANNOTATION_TYPE} order")
        self._tmpdir = tmpdir
        self._finalizer = weakref.finalize(self, shutil.rmtree, tmpdir, True)

    # -------------------------------------------------------------- basics
    def close(self) -> None:
        """Unload the FMU libraries kept for this system's runs and remove the extracted FMUs."""
        from .instances import unload

        unload(self)
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    @property
    def fmi3(self) -> bool:
        """Some component is an FMI 3.0 FMU (the master steps it through :mod:`.fmi3`)."""
        return any(is_fmi3(c.model_description) for c in self.components)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return f"System({self.name!r}, {len(self.components)} components, {len(self.connections)} connections)"

    def component(self, name: str) -> Component:
        try:
            return self.by_name[name]
        except KeyError:
            raise CosimError(f"unknown component {name!r}{_suggest(name, self.by_name)}")

    def resolve(self, name: str, where: str = "") -> tuple:
        """(Component, variable name) for a hierarchical 'component.variable'."""
        pre = f"{where}: " if where else ""
        parts = name.split(".")
        found_comp = None
        for i in range(1, len(parts)):
            cname = ".".join(parts[:i])
            comp = self.by_name.get(cname)
            if comp is None:
                continue
            var = ".".join(parts[i:])
            if var in comp.variables:
                return comp, var
            found_comp = found_comp or (comp, var)
        if found_comp:
            comp, var = found_comp
            raise CosimError(f"{pre}component '{comp.name}' has no variable {var!r}"
                             f"{_suggest(var, comp.variables)}")
        if "." not in name:
            raise CosimError(f"{pre}{name!r} is not a 'component.variable' name")
        raise CosimError(f"{pre}unknown component in {name!r} (components: {', '.join(self.by_name)})")

    def connection_into(self, comp: Component, var: str) -> Optional[Connection]:
        for c in self.connections:
            if c.dst is comp and c.dst_var == var:
                return c
        return None

    # ------------------------------------------------------------- order
    def order(self, coupling: Optional[str] = None) -> list:
        """The stepping order: SSD order for Jacobi, the Gauss-Seidel order otherwise."""
        coupling = coupling or self.coupling
        check_coupling(coupling)
        if coupling == "jacobi":
            return list(self.components)
        if self._order is None:
            self._order = gauss_seidel_order(self.components, self.connections)
        return list(self._order)

    def set_order(self, names: Sequence[str], origin: str = "set_order") -> None:
        """Fix the Gauss-Seidel order (every component once).  A connection into an input
        with direct feedthrough must still go forward (CosimError otherwise)."""
        names = list(names)
        where = f"Gauss-Seidel order ({origin})"
        unknown = [n for n in names if n not in self.by_name]
        if unknown:
            raise CosimError(f"{where}: unknown component(s) {', '.join(unknown)} "
                             f"(components: {', '.join(self.by_name)})")
        dup = sorted({n for n in names if names.count(n) > 1})
        missing = [c.name for c in self.components if c.name not in names]
        if dup or missing:
            what = (f"listed twice: {', '.join(dup)}" if dup else "") + ("; " if dup and missing else "") + (
                f"missing: {', '.join(missing)}" if missing else "")
            raise CosimError(f"{where}: every component exactly once ({what})")
        pos = {n: i for i, n in enumerate(names)}
        for conn in self.connections:
            if conn.feedthrough and pos[conn.src.name] >= pos[conn.dst.name]:
                raise CosimError(f"{where}: {conn.name} enters a direct-feedthrough input, so "
                                 f"{conn.src.name} must come before {conn.dst.name}")
        self._order = [self.by_name[n] for n in names]
        self.order_origin = origin

    def coupling_offsets(self, coupling: Optional[str] = None) -> dict:
        """``{(component, variable): add}`` for a coupling scheme, from the step-size annotation.

        A coupling scheme changes the samples of delay in the loops (see
        :meth:`connection_delay`); a model parameter that must match them
        (the controller's ``delay``) gets the difference added to its
        resolved start value for that scheme.  A value given with ``--set``
        is taken as final and not offset.
        """
        coupling = check_coupling(coupling or self.coupling)
        out = {}
        for sch, name, add in self.info.experiment.offsets:
            if sch == coupling:
                comp, var = self.resolve(name, f"CouplingOffset {name}")
                out[(comp.name, var)] = out.get((comp.name, var), 0.0) + add
        return out

    def start_values(self, coupling: Optional[str] = None) -> dict:
        """``{component name: {variable: (value, origin)}}`` as they are set for a run with ``coupling``."""
        offsets = self.coupling_offsets(coupling)
        out = {}
        for c in self.components:
            vals = dict(c.start)
            for (cname, var), add in offsets.items():
                if cname != c.name:
                    continue
                value, origin = vals.get(var, (None, None))
                if origin == "--set":
                    continue
                if value is None:
                    mv = c.variables[var]
                    value = parse_value(mv, mv.start, f"{c.name}.{var} start")
                new = value + add
                if isinstance(value, int) and not isinstance(value, bool) and float(new).is_integer():
                    new = int(new)
                vals[var] = (new, f"{origin or 'FMU start'} + {add:g} ({coupling or self.coupling} coupling offset)")
            out[c.name] = vals
        return out

    def connection_delay(self, conn: Connection, coupling: Optional[str] = None) -> int:
        """Samples the master adds on one connection: 1 (Jacobi, or a Gauss-Seidel
        backward edge) or 0 (Gauss-Seidel forward edge: source steps first)."""
        coupling = coupling or self.coupling
        if check_coupling(coupling) == "jacobi":
            return 1
        pos = {c.name: i for i, c in enumerate(self.order("gauss-seidel"))}
        return 0 if pos[conn.src.name] < pos[conn.dst.name] else 1

    def loop_delay_samples(self, path: Sequence[str], coupling: Optional[str] = None) -> int:
        return loop_delay_samples(self, coupling or self.coupling, path)

    # ------------------------------------------------------------ record
    def select(self, patterns: Iterable[str], where: str = "--record") -> list:
        """(Component, variable) for names or glob patterns ('controller.*')."""
        out = []
        for pat in patterns:
            if any(ch in pat for ch in "*?["):
                hits = [(c, v) for c in self.components for v in c.variables
                        if fnmatch.fnmatchcase(f"{c.name}.{v}", pat)]
                if not hits:
                    raise CosimError(f"{where} {pat!r}: matches no variable")
                out.extend(hits)
            else:
                out.append(self.resolve(pat, f"{where} {pat!r}"))
        seen, uniq = set(), []
        for c, v in out:
            if (c.name, v) not in seen:
                seen.add((c.name, v))
                uniq.append((c, v))
        return uniq

    def describe(self, coupling: Optional[str] = None) -> str:
        """A readable summary: components, order, connections with their delays, start values."""
        coupling = coupling or self.coupling
        lines = [f"system {self.name!r} from {self.path} ({self.info.kind})",
                 f"  experiment: start {self.start_time!r} s, stop {self.stop_time!r} s, "
                 f"step {self.step_size!r} s ({self.step_origin or 'no step annotation'}), "
                 f"coupling {coupling}"]
        try:
            order = [c.name for c in self.order(coupling)]
            how = f" ({self.order_origin})" if coupling == "gauss-seidel" else " (all step on the previous outputs)"
            lines.append(f"  {coupling} order: {' -> '.join(order)}{how}")
        except AlgebraicLoopError as exc:
            lines.append(f"  {coupling} order: none ({exc})")
            order = None
        starts = self.start_values(coupling)
        for c in self.components:
            ft = ", ".join(sorted(c.feedthrough_inputs)) or "none"
            lines.append(f"  component {c.name}: {c.source} (model {c.model_description.modelName}; "
                         f"direct feedthrough from: {ft})")
            for var, (value, origin) in starts[c.name].items():
                lines.append(f"    start {var} = {value!r}  [{origin}]")
        for conn in self.connections:
            extra = f" (x{conn.factor!r} + {conn.offset!r})" if conn.transformed else ""
            d = self.connection_delay(conn, coupling) if order is not None or coupling == "jacobi" else "?"
            lines.append(f"  connection {conn.name}{extra}: {d} sample(s)")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, list(options), n=3)
    return f" (did you mean: {', '.join(close)}?)" if close else ""


def check_coupling(coupling: str) -> str:
    if coupling not in COUPLINGS:
        raise CosimError(f"coupling {coupling!r}: expected {' or '.join(COUPLINGS)}")
    return coupling


# ------------------------------------------------------------- ordering
def _find_cycle(n: int, succ: list) -> Optional[list]:
    color = [0] * n
    stack: list = []

    def dfs(u):
        color[u] = 1
        stack.append(u)
        for v in sorted(succ[u]):
            if color[v] == 1:
                return stack[stack.index(v):] + [v]
            if color[v] == 0:
                r = dfs(v)
                if r:
                    return r
        stack.pop()
        color[u] = 2
        return None

    for u in range(n):
        if color[u] == 0:
            r = dfs(u)
            if r:
                return r
    return None


def gauss_seidel_order(components: list, connections: list) -> list:
    """The Gauss-Seidel stepping order.

    Constraint: a connection into an input with direct feedthrough (per the
    destination's ModelStructure/Outputs dependencies) must go forward (its
    source steps first).  Objective: the fewest backward connections (each
    adds one sample of delay); ties go to the SSD's component order (the
    lexicographically smallest order).  A cycle of feedthrough connections is
    a true algebraic loop: refused with AlgebraicLoopError.
    """
    n = len(components)
    index = {id(c): i for i, c in enumerate(components)}
    ft_pred = [0] * n  # bitmask of components that must step before
    ft_succ = [set() for _ in range(n)]
    into = [dict() for _ in range(n)]  # into[v][u] = number of connections u -> v (u != v)
    ft_conns: dict = {}
    for conn in connections:
        u, v = index[id(conn.src)], index[id(conn.dst)]
        if conn.feedthrough:
            ft_conns.setdefault((u, v), conn)
            if u == v:
                _algebraic_loop([u, u], components, ft_conns)
            ft_pred[v] |= 1 << u
            ft_succ[u].add(v)
        if u != v:
            into[v][u] = into[v].get(u, 0) + 1
    cycle = _find_cycle(n, ft_succ)
    if cycle:
        _algebraic_loop(cycle, components, ft_conns)

    def cost_of(v: int, placed: int) -> int:
        # connections into v from components not yet placed become backward edges
        return sum(k for u, k in into[v].items() if not (placed >> u) & 1)

    if n <= DP_LIMIT:
        best = {0: (0, ())}
        for mask in range(1 << n):
            cur = best.get(mask)
            if cur is None:
                continue
            cost, order = cur
            for v in range(n):
                if (mask >> v) & 1 or (ft_pred[v] & ~mask):
                    continue
                nm = mask | (1 << v)
                cand = (cost + cost_of(v, nm), order + (v,))
                old = best.get(nm)
                if old is None or cand < old:
                    best[nm] = cand
        order = best[(1 << n) - 1][1]
    else:
        placed, order = 0, []
        for _ in range(n):
            eligible = [v for v in range(n) if not (placed >> v) & 1 and not (ft_pred[v] & ~placed)]
            v = min(eligible, key=lambda v: (cost_of(v, placed | (1 << v)), v))
            placed |= 1 << v
            order.append(v)
    return [components[i] for i in order]


def _algebraic_loop(cycle: list, components: list, ft_conns: dict):
    names = [components[i].name for i in cycle[:-1]]
    hops = []
    for a, b in zip(cycle, cycle[1:]):
        c = ft_conns[(a, b)]
        hops.append(f"{c.src.name}.{c.src_var} -> {c.dst.name}.{c.dst_var}")
    undeclared = sorted({f"{components[i].name}.{o}" for i in cycle[:-1]
                         for o in components[i].undeclared_dependencies})
    why = (f"; outputs without declared dependencies (FMI: they depend on every input): "
           f"{', '.join(undeclared)}" if undeclared else "")
    raise AlgebraicLoopError(
        f"algebraic loop for gauss-seidel through {', '.join(names)} ({'; '.join(hops)}): every "
        f"component in it has direct feedthrough from that input to its outputs per its "
        f"modelDescription{why}. Gauss-Seidel needs a component without direct feedthrough in "
        f"every loop; declare the outputs' dependencies or use --coupling jacobi",
        names)


def loop_delay_samples(system: System, coupling: str, path: Sequence[str]) -> int:
    """Samples of delay the master adds along ``path`` (component names, consecutive ones connected).

    Each connection adds 1 sample under Jacobi; under Gauss-Seidel 0 if its
    source steps before its destination (forward) and 1 otherwise.  For a
    loop give the first component again at the end, e.g.
    ``["controller", "scan_mirror", "detector", "delay_s", "controller"]``.
    The FMUs' own delays (a TransportDelay's D, a plant's step) are not
    included: see docs/cosim.md.
    """
    check_coupling(coupling)
    if len(path) < 2:
        raise CosimError("loop_delay_samples: the path needs at least two components")
    total = 0
    for a, b in zip(path, path[1:]):
        ca, cb = system.component(a), system.component(b)
        conns = [c for c in system.connections if c.src is ca and c.dst is cb]
        if not conns:
            raise CosimError(f"loop_delay_samples: no connection from {a!r} to {b!r}")
        total += system.connection_delay(conns[0], coupling)
    return total


# ------------------------------------------------------------------ loading
def _extract_fmus(info: _ssp.SSPInfo, tmpdir: str) -> dict:
    """source -> unzipped directory; each distinct FMU extracted once."""
    pkg = info.package
    out = {}
    for comp in info.components:
        src = comp.source
        if src in out:
            continue
        where = f"component '{comp.path}'"
        if Path(src).is_absolute():
            p = Path(src)
            if p.is_dir() and (p / "modelDescription.xml").is_file():
                out[src] = str(p)
                continue
            if not p.is_file():
                raise CosimError(f"{where}: FMU {src} not found")
            fmu_file = p
        elif pkg.kind == "directory" and pkg.is_dir(src) and (pkg.root / src / "modelDescription.xml").is_file():
            out[src] = str(pkg.root / src)
            continue
        elif not pkg.exists(src):
            raise CosimError(f"{where}: FMU {src} not found in {pkg.path}")
        elif pkg.kind == "directory":
            fmu_file = str(pkg.root / src)
        else:
            fmu_file = io.BytesIO(pkg.read(src))  # from the archive's one handle, no copy on disk
        target = Path(tmpdir, "fmu", f"{len(out)}_{Path(src).stem}")
        try:
            out[src] = str(extract(fmu_file, unzipdir=str(target), include=_this_platform))
        except Exception as exc:
            raise CosimError(f"{where}: cannot extract FMU {src}: {one_line(exc)}")
    return out


def _this_platform(member: str) -> bool:
    """An FMU member to extract: everything but the other platforms' binaries."""
    return not member.startswith("binaries/") or member.startswith(
        (f"binaries/{fmpy_platform}/", f"binaries/{fmpy_platform_tuple}/"))  # FMI 2.0's, FMI 3.0's folder


def _model_description(unzipdir: str, comp_name: str, source: str, warnings: list):
    where = f"component '{comp_name}' ({source})"
    try:
        md = read_model_description(unzipdir, validate=True)
    except Exception as exc:
        try:
            md = read_model_description(unzipdir, validate=False)
        except Exception as exc2:
            raise CosimError(f"{where}: cannot read modelDescription.xml: {one_line(exc2)}")
        warnings.append(f"{where}: modelDescription.xml is not valid ({one_line(exc)[:200]}); used anyway")
    if is_fmi3(md):  # FMI 3.0 co-simulation: the master's FMI 2.0 calls mapped (.fmi3)
        fmi2_types(md, where)
    elif md.fmiVersion != "2.0":
        raise CosimError(f"{where}: FMI {md.fmiVersion} FMU; only FMI 2.0 and 3.0 co-simulation FMUs are supported")
    if md.coSimulation is None:
        raise CosimError(f"{where}: the FMU does not support co-simulation")
    return md


def _feedthrough(md) -> tuple:
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    ft, undeclared = set(), []
    listed = set()
    for u in md.outputs:
        listed.add(u.variable.name)
        if u.dependencies is None:
            ft |= inputs
            undeclared.append(u.variable.name)
        else:
            ft |= {d.name for d in u.dependencies if d.name in inputs}
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in listed:  # not in ModelStructure: assume all
            ft |= inputs
            undeclared.append(v.name)
    return ft, undeclared


def _check_connectors(comp: Component) -> None:
    for name, c in comp.connectors.items():
        where = f"component '{comp.name}', connector '{name}'"
        var = comp.variables.get(name)
        if var is None:
            raise CosimError(f"{where}: the FMU has no variable {name!r}{_suggest(name, comp.variables)}")
        if c.kind in ("input", "output", "parameter", "calculatedParameter") and var.causality != c.kind:
            raise CosimError(f"{where}: kind {c.kind} but the FMU variable's causality is {var.causality}")
        if c.type is not None:
            ct = "Integer" if c.type == "Enumeration" else c.type
            if ct != _vtype(var):
                raise CosimError(f"{where}: SSD type {c.type} but the FMU variable is {var.type}")


def _apply(comp: Component, var_name: str, raw: Any, ptype: Optional[str], unit: Optional[str],
           origin: str, factor: float = 1.0, offset: float = 0.0) -> None:
    var = comp.variables[var_name]
    where = f"{origin}: {comp.name}.{var_name}"
    if ptype is not None and (ptype, var.type) not in _TYPE_OK:
        raise CosimError(f"{where}: a {ptype} value for a {var.type} variable")
    why = settable(var)
    if why:
        raise CosimError(f"{where}: cannot be given a start value ({why})")
    vunit = variable_unit(var)
    if unit and vunit and unit != vunit:
        raise CosimError(f"{where}: value in {unit!r} but the variable is in {vunit!r} "
                         "(unit conversion is not supported)")
    value = parse_value(var, raw, where)
    if (factor, offset) != (1.0, 0.0):
        if var.type != "Real":
            raise CosimError(f"{where}: a mapping transformation on a {var.type} variable")
        value = factor * value + offset
    comp.start.pop(var_name, None)  # re-insert: dict order = application order
    comp.start[var_name] = (value, origin)


def _apply_binding(system: System, b: _ssp.BindingInfo) -> None:
    for p in b.parameters:
        name = b.prefix + p.name
        factor, offset = 1.0, 0.0
        if b.mapping and name in b.mapping:
            name, factor, offset = b.mapping[name]
        if b.owner_kind == "component":
            comp = system.by_name[b.owner]
            if name not in comp.variables:
                raise CosimError(f"{b.origin}: component '{comp.name}' has no variable {name!r}"
                                 f"{_suggest(name, comp.variables)}")
            var = name
        else:
            full = f"{b.owner}.{name}" if b.owner else name
            comp, var = system.resolve(full, b.origin)
        _apply(comp, var, p.value, p.type, p.unit, b.origin, factor, offset)


def _overrides_list(overrides) -> list:
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return list(overrides.items())
    out = []
    for item in overrides:
        if isinstance(item, str):
            if "=" not in item:
                raise CosimError(f"--set {item!r}: expected component.variable=value")
            k, v = item.split("=", 1)
            out.append((k.strip(), v))
        else:
            k, v = item
            out.append((k, v))
    return out


def load_system(path, parameter_set=None, overrides=None) -> System:
    """Load an SSP (``.ssp`` archive, SSP directory or ``.ssd`` file) for simulation.

    ``parameter_set``: an ``.ssv`` path or the name of one in the SSP's
    ``parameters/``, ``resources/`` or ``resources/parameters/`` folder.
    ``overrides``: ``{"component.variable": value}`` or ``["c.v=value", ...]``.
    Raises :class:`CosimError` (one-line message) on any problem.
    """
    from .outputs import plain_temp_dir

    info = _ssp.read_ssp(path, parameter_set)  # everything read from the SSP, once
    # (a folder whose path every FMU takes in its resource URI: pythonfmu crashes on '%', '#', non-ASCII)
    tmpdir = tempfile.mkdtemp(prefix="bilateral-cosim-", dir=plain_temp_dir())
    try:
        return _build(info, tmpdir, overrides)
    except BaseException:
        shutil.rmtree(tmpdir, ignore_errors=True)
        raise
    finally:
        info.package.close()  # everything is read


def _build(info, tmpdir, overrides) -> System:
    warnings: list = []
    dirs = _extract_fmus(info, tmpdir)
    mds: dict = {}
    components = []
    for ci in info.components:
        if ci.source not in mds:
            mds[ci.source] = _model_description(dirs[ci.source], ci.path, ci.source, warnings)
        md = mds[ci.source]
        variables = {v.name: v for v in md.modelVariables}
        ft, undeclared = _feedthrough(md)
        comp = Component(name=ci.path, source=ci.source, index=len(components), model_description=md,
                         unzipdir=dirs[ci.source], variables=variables, connectors=ci.connectors,
                         feedthrough_inputs=ft, undeclared_dependencies=undeclared)
        st = variables.get("status")
        if st is not None and st.causality == "output" and st.type == "Integer":
            comp.status = "status"
        _check_connectors(comp)
        components.append(comp)
    by_name = {c.name: c for c in components}
    connections = []
    for link in info.links:
        src, dst = by_name[link.src[0]], by_name[link.dst[0]]
        sv, dv = src.variables[link.src[1]], dst.variables[link.dst[1]]
        if sv.causality != "output":
            raise CosimError(f"{link.where}: {src.name}.{sv.name} is not an output (causality {sv.causality})")
        if dv.causality != "input":
            raise CosimError(f"{link.where}: {dst.name}.{dv.name} is not an input (causality {dv.causality})")
        if _vtype(sv) != _vtype(dv):
            raise CosimError(f"{link.where}: cannot connect a {sv.type} output to a {dv.type} input")
        if link.transformed and sv.type != "Real":
            raise CosimError(f"{link.where}: LinearTransformation on a {sv.type} connection")
        connections.append(Connection(src, sv.name, dst, dv.name, _vtype(sv), link.factor, link.offset,
                                      link.transformed, link.where))
    system = System(info, components, connections, tmpdir)
    system.warnings.extend(warnings)
    for name in info.unconnected_system_inputs:
        system.warnings.append(f"{name}: fed only by a system connector that nothing drives; "
                               "left at its start value")
    for b in info.bindings:
        _apply_binding(system, b)
    if info.parameter_set is not None:
        where, parameters = info.parameter_set
        system.parameter_set = where
        for p in parameters:
            if p.type is None:
                raise CosimError(f"{where}: parameter {p.name!r} has no value element")
            comp, var = system.resolve(p.name, f"parameter set {where}")
            _apply(comp, var, p.value, p.type, p.unit, f"parameter set {where}")
    for key, raw in _overrides_list(overrides):
        comp, var = system.resolve(key, f"--set {key}")
        conn = system.connection_into(comp, var)
        if conn is not None:
            raise CosimError(f"--set {key}: {comp.name}.{var} is connected ({conn.name}); "
                             "set the source instead")
        _apply(comp, var, raw, None, None, "--set")
        system.overrides.append((key, comp.start[var][0]))
    return system
