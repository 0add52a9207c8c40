"""A loaded SSP system (:func:`bilateral.cosim.load.load_system` makes it): its components (the FMUs extracted
once), connections and start values, the stepping order and the delays the coupling schemes add."""

from __future__ import annotations

import fnmatch
import shutil
import weakref
from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Sequence

from . import ssp as _ssp
from .errors import AlgebraicLoopError, CosimError, suggest
from .fmi3 import is_fmi3
from .order import check_coupling, gauss_seidel_order
from .values import parse_value, variable_unit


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


# ------------------------------------------------------------------- system
def _remove(tmpdir: Optional[str]) -> None:
    if tmpdir is not None:
        shutil.rmtree(tmpdir, ignore_errors=True)


class System:
    """An SSP loaded for co-simulation (see :func:`bilateral.cosim.load.load_system`)."""

    def __init__(self, info: _ssp.SSPInfo, components: list, connections: list, tmpdir: Optional[str]):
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
        self._tmpdir = tmpdir  # the FMUs extracted for this system alone (None: all from the cache)
        self._finalizer = weakref.finalize(self, _remove, tmpdir)

    # -------------------------------------------------------------- basics
    def close(self) -> None:
        """Unload the FMU libraries kept for this system's runs and remove the FMUs extracted for it
        (those of the cache stay, :mod:`.fmucache`)."""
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
            raise CosimError(f"unknown component {name!r}{suggest(name, self.by_name)}")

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
                             f"{suggest(var, comp.variables)}")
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
