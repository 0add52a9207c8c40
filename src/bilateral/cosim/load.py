"""A loaded SSP system: components (FMUs extracted once), connections, start values.

``load_system`` reads the SSP (:mod:`bilateral.cosim.ssp`), takes every
distinct FMU, extracted and its modelDescription read with fmpy, from the
cache of extracted FMUs (:mod:`.fmucache`; or extracts and reads it for the
system alone when the cache is off), checks every connector against its
FMU, and resolves all start values, in increasing precedence:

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

import io
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping, Optional

from fmpy import extract, read_model_description
from fmpy import platform as fmpy_platform
from fmpy import platform_tuple as fmpy_platform_tuple

from . import fmucache as _fmucache
from . import ssp as _ssp
from .errors import CosimError, one_line, suggest
from .fmi3 import fmi2_types, is_fmi3
from .system import Component, Connection, System
from .values import TYPE_OK, parse_value, settable, value_type, variable_unit


def _fmus(info: _ssp.SSPInfo, tmpdir, warnings: list) -> dict:
    """source -> (unzipped directory, model description); each distinct FMU read once, an FMU file
    (in the archive or beside it) taken from the cache of extracted FMUs (:mod:`.fmucache`) when
    that is on, else extracted into ``tmpdir()`` (a folder made on first use)."""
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
                out[src] = _in_place(str(p), comp.path, src, warnings)
                continue
            if not p.is_file():
                raise CosimError(f"{where}: FMU {src} not found")
            data = _read_fmu(lambda: p.read_bytes(), where, src)
        elif pkg.kind == "directory" and pkg.is_dir(src) and (pkg.root / src / "modelDescription.xml").is_file():
            out[src] = _in_place(str(pkg.root / src), comp.path, src, warnings)
            continue
        elif not pkg.exists(src):
            raise CosimError(f"{where}: FMU {src} not found in {pkg.path}")
        elif pkg.kind == "directory":
            data = _read_fmu(lambda: (pkg.root / src).read_bytes(), where, src)
        else:
            data = pkg.read(src)  # from the archive's one handle
        mwhere = f"component '{comp.path}' ({src})"

        def unpack(folder, data=data, where=where, src=src):
            try:
                return str(extract(io.BytesIO(data), unzipdir=folder, include=_this_platform))
            except Exception as exc:
                raise CosimError(f"{where}: cannot extract FMU {src}: {one_line(exc)}")

        try:
            cached = _fmucache.entry(data, _PLATFORMS, unpack, lambda d, w=mwhere: _describe(d, w))
        except CosimError:  # the FMU's fault (said again below) or the cache folder's (a full disk)
            cached = None
        if cached is None:
            unzipdir = unpack(str(Path(tmpdir(), "fmu", f"{len(out)}_{Path(src).stem}")))
            md, invalid = _describe(unzipdir, mwhere)
        else:
            unzipdir, md, invalid = cached.unzipdir, cached.model_description, cached.invalid
            if md.coSimulation is not None and md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
                # its library must not be the one another system of this process loaded: a copy of its own
                unzipdir = unpack(str(Path(tmpdir(), "fmu", f"{len(out)}_{Path(src).stem}")))
        out[src] = (unzipdir, _checked(md, invalid, mwhere, warnings))
    return out


def _read_fmu(read, where: str, src: str) -> bytes:
    try:
        return read()
    except OSError as exc:
        raise CosimError(f"{where}: cannot read FMU {src} ({exc.strerror or exc})")


#: the binary folders extracted: FMI 2.0's and FMI 3.0's name for this platform
_PLATFORMS = (f"binaries/{fmpy_platform}/", f"binaries/{fmpy_platform_tuple}/")


def _this_platform(member: str) -> bool:
    """An FMU member to extract: everything but the other platforms' binaries."""
    return not member.startswith("binaries/") or member.startswith(_PLATFORMS)


def _describe(unzipdir: str, where: str) -> tuple:
    """``(model description, the schema validation's complaint or None)`` of an extracted FMU."""
    try:
        return read_model_description(unzipdir, validate=True), None
    except Exception as exc:
        try:
            md = read_model_description(unzipdir, validate=False)
        except Exception as exc2:
            raise CosimError(f"{where}: cannot read modelDescription.xml: {one_line(exc2)}")
        return md, one_line(exc)[:200]


def _in_place(unzipdir: str, comp_name: str, source: str, warnings: list) -> tuple:
    """An FMU given as an extracted folder: used where it is."""
    where = f"component '{comp_name}' ({source})"
    md, invalid = _describe(unzipdir, where)
    return unzipdir, _checked(md, invalid, where, warnings)


def _checked(md, invalid: Optional[str], where: str, warnings: list):
    """The model description of an FMU the master runs (CosimError otherwise); ``invalid``: the
    schema validation's complaint, a warning."""
    if invalid is not None:
        warnings.append(f"{where}: modelDescription.xml is not valid ({invalid}); used anyway")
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
            raise CosimError(f"{where}: the FMU has no variable {name!r}{suggest(name, comp.variables)}")
        if c.kind in ("input", "output", "parameter", "calculatedParameter") and var.causality != c.kind:
            raise CosimError(f"{where}: kind {c.kind} but the FMU variable's causality is {var.causality}")
        if c.type is not None:
            ct = "Integer" if c.type == "Enumeration" else c.type
            if ct != value_type(var):
                raise CosimError(f"{where}: SSD type {c.type} but the FMU variable is {var.type}")


def _apply(comp: Component, var_name: str, raw: Any, ptype: Optional[str], unit: Optional[str],
           origin: str, factor: float = 1.0, offset: float = 0.0) -> None:
    var = comp.variables[var_name]
    where = f"{origin}: {comp.name}.{var_name}"
    if ptype is not None and (ptype, var.type) not in TYPE_OK:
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
                                 f"{suggest(name, comp.variables)}")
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
    info = _ssp.read_ssp(path, parameter_set)  # everything read from the SSP, once
    tmp = _TempDir()
    try:
        return _build(info, tmp, overrides)
    except BaseException:
        tmp.remove()
        raise
    finally:
        info.package.close()  # everything is read


class _TempDir:
    """The system's folder of FMUs extracted for it alone (those not in the cache), made on first use
    in a folder whose path every FMU takes in its resource URI (pythonfmu crashes on '%', '#',
    non-ASCII)."""

    def __init__(self):
        self.path = None

    def __call__(self) -> str:
        if self.path is None:
            from .outputs import plain_temp_dir

            self.path = tempfile.mkdtemp(prefix="bilateral-cosim-", dir=plain_temp_dir())
        return self.path

    def remove(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)


def _build(info, tmp, overrides) -> System:
    warnings: list = []
    fmus = _fmus(info, tmp, warnings)
    components = []
    for ci in info.components:
        unzipdir, md = fmus[ci.source]
        variables = {v.name: v for v in md.modelVariables}
        ft, undeclared = _feedthrough(md)
        comp = Component(name=ci.path, source=ci.source, index=len(components), model_description=md,
                         unzipdir=unzipdir, variables=variables, connectors=ci.connectors,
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
        if value_type(sv) != value_type(dv):
            raise CosimError(f"{link.where}: cannot connect a {sv.type} output to a {dv.type} input")
        if link.transformed and sv.type != "Real":
            raise CosimError(f"{link.where}: LinearTransformation on a {sv.type} connection")
        connections.append(Connection(src, sv.name, dst, dv.name, value_type(sv), link.factor, link.offset,
                                      link.transformed, link.where))
    system = System(info, components, connections, tmp.path)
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
