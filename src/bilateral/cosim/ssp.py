"""Read an SSP (``.ssp`` archive, SSP directory or a ``.ssd`` file) into plain data.

The SSD is read with fmpy's own reader (``fmpy.ssp.ssd.read_ssd``: SSP 1.0
schema validation, elements, connections, ParameterBindings with their inline
or ``.ssv`` parameter sets, ``.ssm`` mappings).  fmpy drops a few things this
master needs; exactly those are read from the same XML with lxml:

- ``ssd:DefaultExperiment`` (startTime, stopTime and its annotations, e.g. the
  step size): fmpy does not read it at all;
- connector types (``ssc:Real``/``Integer``/``Boolean``/``String``/
  ``Enumeration``) and units: fmpy keeps only name and kind;
- connection transformations: fmpy looks for ``ssd:LinearTransformation`` but
  the schema puts it in the ``ssc`` namespace, so fmpy never finds it;
- inline ``ssd:ParameterMapping`` content: fmpy reads only referenced ``.ssm``
  files (an inline mapping becomes an empty one).

Directories are handed to fmpy as an in-memory zip of their XML files (fmpy's
reader opens everything through ``zipfile``).
"""

from __future__ import annotations

import io
import math
import os
import posixpath
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional
from urllib.parse import unquote, urlparse

from lxml import etree

from .errors import CosimError, one_line

try:  # fmpy's SSP reader
    from fmpy.ssp import ssd as _fssd
except ImportError as _exc:  # pragma: no cover
    raise ImportError(f"bilateral.cosim needs fmpy's SSP support: {_exc}")

NS = dict(_fssd.ns)
SSD = "{%s}" % NS["ssd"]
SSC = "{%s}" % NS["ssc"]

#: the project's annotation type for master settings (see docs/cosim.md)
ANNOTATION_TYPE = "org.bilateral.cosim"
#: namespace of its content element ``<bc:CoSimulation stepSize=".." coupling=".."/>``
ANNOTATION_NS = "urn:bilateral:cosim"
#: Open Simulation Platform annotation (libcosim reads its FixedStepAlgorithm)
OSP_TYPE = "com.opensimulationplatform"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"

SSD_NAME = "SystemStructure.ssd"
XML_SUFFIXES = (".ssd", ".ssv", ".ssm", ".ssb", ".xml")
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
COUPLINGS = ("gauss-seidel", "jacobi")


# --------------------------------------------------------------------- data
@dataclass
class ConnectorInfo:
    name: str
    kind: str
    type: Optional[str] = None  # None: not given in the SSD (taken from the FMU)
    unit: Optional[str] = None


@dataclass
class ComponentInfo:
    path: str  # hierarchical name ("comp", or "sub.comp" inside subsystem "sub")
    source: str  # package member (archive) or absolute path (file: URI / directory)
    connectors: dict = field(default_factory=dict)  # name -> ConnectorInfo
    index: int = 0  # position in document order


@dataclass
class LinkInfo:
    """A resolved connection from a component output to a component input."""

    src: tuple  # (component path, variable)
    dst: tuple
    factor: float = 1.0
    offset: float = 0.0
    transformed: bool = False
    where: str = ""


@dataclass
class ParameterValue:
    name: str
    type: str
    value: str
    unit: Optional[str] = None


@dataclass
class BindingInfo:
    """One ParameterBinding: names are resolved relative to ``owner``."""

    owner: str  # '' root system, 'sub' subsystem, 'comp' / 'sub.comp' component
    owner_kind: str  # 'system' | 'component'
    level: int  # hierarchy depth of the owner (root system 0)
    prefix: str
    origin: str  # human-readable: where the values come from
    parameters: list = field(default_factory=list)  # ParameterValue
    mapping: Optional[dict] = None  # prefixed source name -> (target, factor, offset)


@dataclass
class Experiment:
    start: Optional[float] = None
    stop: Optional[float] = None
    step: Optional[float] = None
    coupling: Optional[str] = None
    order: Optional[list] = None  # explicit Gauss-Seidel order (component names)
    step_origin: str = ""
    #: (coupling, "component.variable", add): start-value offsets for one coupling scheme
    offsets: list = field(default_factory=list)


@dataclass
class SSPInfo:
    path: Path
    kind: str  # 'archive' | 'directory'
    ssd_member: str
    name: str
    version: str
    components: list = field(default_factory=list)  # ComponentInfo, document order
    links: list = field(default_factory=list)  # LinkInfo
    bindings: list = field(default_factory=list)  # BindingInfo, in application order
    experiment: Experiment = field(default_factory=Experiment)
    unconnected_system_inputs: list = field(default_factory=list)
    package: "Package" = None
    #: the parameter set given to read_ssp: (where it was found, its parameters), else None
    parameter_set: Optional[tuple] = None


# ------------------------------------------------------------------ package
class Package:
    """Read members of an SSP archive or directory.

    An archive is opened once: one ``ZipFile`` handle serves every read (the SSD, the parameter
    sets, the FMUs, fmpy's copy of the XML files) until :meth:`close` (a later read opens it again)."""

    _zip: Optional[zipfile.ZipFile] = None

    def __init__(self, path: Path):
        self.path = Path(path)
        if self.path.is_dir():
            self.kind = "directory"
            self.root = self.path
            self.ssd_member = SSD_NAME
        elif self.path.is_file() and self.path.suffix.lower() == ".ssd":
            self.kind = "directory"
            self.root = self.path.parent
            self.ssd_member = self.path.name
        elif self.path.is_file():
            if not zipfile.is_zipfile(self.path):
                raise CosimError(f"{self.path}: not an SSP archive (not a zip file) nor an SSP directory")
            self.kind = "archive"
            self.root = None
            self.ssd_member = SSD_NAME
            try:
                self._names = set(self._archive().namelist())
            except (zipfile.BadZipFile, OSError) as exc:
                raise CosimError(f"{self.path}: unreadable SSP archive: {exc}")
        else:
            raise CosimError(f"{self.path}: no such SSP archive or directory")
        if not self.exists(self.ssd_member):
            raise CosimError(f"{self.describe(self.ssd_member)}: missing (an SSP needs {SSD_NAME})")

    def _archive(self) -> zipfile.ZipFile:
        if self._zip is None:
            self._zip = zipfile.ZipFile(self.path)
        return self._zip

    def close(self) -> None:
        """Close the archive's handle (the reading is done)."""
        if self._zip is not None:
            self._zip.close()
            self._zip = None

    def describe(self, member: str) -> str:
        if self.kind == "archive":
            return f"{self.path}!/{member}"
        return str(self.root / member)

    def exists(self, member: str) -> bool:
        if self.kind == "archive":
            return member in self._names
        return (self.root / member).is_file()

    def is_dir(self, member: str) -> bool:
        if self.kind == "archive":
            return any(n.startswith(member.rstrip("/") + "/") for n in self._names)
        return (self.root / member).is_dir()

    def read(self, member: str) -> bytes:
        try:
            if self.kind == "archive":
                return self._archive().read(member)
            return (self.root / member).read_bytes()
        except (KeyError, OSError, EOFError) as exc:
            raise CosimError(f"{self.describe(member)}: cannot read ({exc})")
        except (zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:  # a damaged entry
            raise CosimError(f"{self.describe(member)}: damaged archive entry ({one_line(exc)})")

    def members(self) -> list[str]:
        if self.kind == "archive":
            return sorted(self._names)
        out = []
        for dirpath, _dirs, files in os.walk(self.root):
            for f in files:
                out.append(Path(dirpath, f).relative_to(self.root).as_posix())
        return sorted(out)

    def fmpy_source(self, xroot=None):
        """What fmpy's read_ssd gets: an in-memory zip of the XML files (read through this package).
        Given the SSD's root element, only the files fmpy opens: those its ``source`` attributes
        name as they are written (fmpy opens no other; an archive's other variants and parameter
        sets were most of the copying)."""
        named = None if xroot is None else {v for v in xroot.xpath("//@source")}
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            zf.writestr(SSD_NAME, self.read(self.ssd_member))
            for m in self.members():
                # (a variant x.ssd beside SystemStructure.ssd: the chosen one goes in under that name)
                if (m not in (self.ssd_member, SSD_NAME) and m.lower().endswith(XML_SUFFIXES) and "/binaries/" not in m
                        and (named is None or m in named)):
                    zf.writestr(m, self.read(m))
        buf.seek(0)
        return buf

    def resolve(self, uri: str, where: str) -> str:
        """A package member (or absolute path) for an SSD ``source`` URI."""
        if uri is None or uri == "":
            raise CosimError(f"{where}: empty source")
        parsed = urlparse(uri)
        if parsed.scheme == "file":
            return str(Path(unquote(parsed.path)))
        if parsed.scheme and len(parsed.scheme) > 1:
            raise CosimError(f"{where}: source URI scheme '{parsed.scheme}:' is not supported ({uri})")
        rel = unquote(uri)
        if os.path.isabs(rel):
            return rel
        base = posixpath.dirname(self.ssd_member)
        member = posixpath.normpath(posixpath.join(base, rel))
        if member.startswith("../"):
            if self.kind == "archive":
                raise CosimError(f"{where}: source {uri!r} points outside the archive")
            return str((self.root / member).resolve())
        return member


# ------------------------------------------------------------------ helpers
def _first_line_of_validation(exc: Exception) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if len(lines) >= 2 and lines[0].startswith("Failed to validate"):
        more = f" (and {len(lines) - 2} more)" if len(lines) > 2 else ""
        return lines[1] + more
    return one_line(exc)


def _float_attr(el, name: str, where: str) -> Optional[float]:
    v = el.get(name)
    if v is None:
        return None
    try:
        return float(v)
    except ValueError:
        raise CosimError(f"{where}: {name}={v!r} is not a number")


def _connector_infos(xel) -> dict:
    out = {}
    if xel is None:
        return out
    for c in xel.findall("ssd:Connectors/ssd:Connector", NS):
        typ = unit = None
        for child in c:
            if isinstance(child.tag, str) and child.tag.startswith(SSC):
                local = child.tag[len(SSC):]
                if local in TYPES:
                    typ = local
                    unit = child.get("unit")
                    break
        out[c.get("name")] = ConnectorInfo(c.get("name"), c.get("kind"), typ, unit)
    return out


def _children_by_name(xsys) -> dict:
    out = {}
    for el in xsys.findall("ssd:Elements/*", NS):
        if isinstance(el.tag, str):
            out[el.get("name")] = el
    return out


def read_annotations(xroot) -> Experiment:
    """DefaultExperiment start/stop and the step size / coupling annotations."""
    exp = Experiment()
    de = xroot.find("ssd:DefaultExperiment", NS)
    anns = []
    if de is not None:
        exp.start = _float_attr(de, "startTime", "DefaultExperiment")
        exp.stop = _float_attr(de, "stopTime", "DefaultExperiment")
        anns += de.findall("ssd:Annotations/ssc:Annotation", NS)
    anns += xroot.findall("ssd:Annotations/ssc:Annotation", NS)
    own = osp = None
    for a in anns:
        if a.get("type") == ANNOTATION_TYPE:
            el = a.find("{%s}CoSimulation" % ANNOTATION_NS)
            if el is None:
                raise CosimError(
                    f"annotation {ANNOTATION_TYPE}: expected a <CoSimulation xmlns=\"{ANNOTATION_NS}\" "
                    "stepSize=\"...\"/> element")
            step = _float_attr(el, "stepSize", f"annotation {ANNOTATION_TYPE}")
            coupling = el.get("coupling")
            if coupling is not None and coupling not in COUPLINGS:
                raise CosimError(f"annotation {ANNOTATION_TYPE}: coupling={coupling!r} "
                                 f"(expected {' or '.join(COUPLINGS)})")
            order = el.get("order")
            own = (step, coupling, order.split() if order is not None else None)
            for off in el.findall("{%s}CouplingOffset" % ANNOTATION_NS):
                where = f"annotation {ANNOTATION_TYPE} CouplingOffset"
                sch, var, add = off.get("coupling"), off.get("variable"), off.get("add")
                if sch not in COUPLINGS or not var or add is None:
                    raise CosimError(f"{where}: needs coupling= ({' or '.join(COUPLINGS)}), variable= and add=")
                try:
                    add_value = float(add)
                except ValueError:
                    raise CosimError(f"{where}: add={add!r} is not a number") from None
                exp.offsets.append((sch, var, add_value))
        elif a.get("type") == OSP_TYPE:
            fsa = a.find("{%s}Algorithm/{%s}FixedStepAlgorithm" % (OSP_NS, OSP_NS))
            if fsa is not None:
                osp = _float_attr(fsa, "baseStepSize", f"annotation {OSP_TYPE} FixedStepAlgorithm")
    if own is not None:
        exp.step, exp.coupling, exp.order = own
        exp.step_origin = f"annotation {ANNOTATION_TYPE}"
        if exp.step is not None and osp is not None and abs(osp - exp.step) > 1e-12 * max(osp, exp.step):
            raise CosimError(f"step sizes disagree: annotation {ANNOTATION_TYPE} stepSize={exp.step!r} "
                             f"but {OSP_TYPE} baseStepSize={osp!r}")
    if exp.step is None and osp is not None:
        exp.step = osp
        exp.step_origin = f"annotation {OSP_TYPE} (FixedStepAlgorithm baseStepSize)"
    if exp.step is not None and not exp.step > 0:
        raise CosimError(f"{exp.step_origin}: step size {exp.step!r} must be > 0")
    return exp


def _inline_mapping(xb) -> Optional[dict]:
    """Inline ssm:ParameterMapping content (fmpy drops it), read with fmpy's element helpers."""
    m = xb.find("ssd:ParameterMapping", NS)
    if m is None or m.get("source") is not None:
        return None
    pm = m.find("ssm:ParameterMapping", NS)
    entries = {}
    if pm is not None:
        for e in pm.findall("ssm:MappingEntry", NS):
            entries[e.get("source")] = (e.get("target"), _fssd._get_transformation(e))
    return entries


def _mapping_dict(fb, xb, where: str) -> Optional[dict]:
    inline = _inline_mapping(xb)
    out: dict = {}
    if inline is not None:
        items = list(inline.items())
    else:
        items = []
        for pm in fb.parameterMapping:
            for e in pm.mappingEntries:
                items.append((e.source, (e.target, e.transformation)))
    if not items and inline is None and not fb.parameterMapping:
        return None
    for src, (target, tr) in items:
        if tr is not None and not isinstance(tr, _fssd.LinearTransformation):
            raise CosimError(f"{where}: mapping transformation {type(tr).__name__} is not supported")
        factor = float(tr.factor) if tr is not None else 1.0
        offset = float(tr.offset) if tr is not None else 0.0
        out[src] = (target, factor, offset)
    return out


def _check_binding_xml(pkg: Package, xb, where: str) -> None:
    typ = xb.get("type", "application/x-ssp-parameter-set")
    if typ != "application/x-ssp-parameter-set":
        raise CosimError(f"{where}: ParameterBinding type {typ!r} is not supported")
    if xb.get("sourceBase", "SSD") != "SSD":
        raise CosimError(f"{where}: ParameterBinding sourceBase={xb.get('sourceBase')!r} is not supported "
                         "(only sources relative to the SSD)")
    src = xb.get("source")
    if src is not None:
        member = pkg.resolve(src, where)
        if not pkg.exists(member):
            raise CosimError(f"{where}: parameter set {pkg.describe(member)} not found")
        check_ssv_bytes(pkg.read(member), pkg.describe(member))
    m = xb.find("ssd:ParameterMapping", NS)
    if m is not None and m.get("source") is not None:
        member = pkg.resolve(m.get("source"), where)
        if not pkg.exists(member):
            raise CosimError(f"{where}: parameter mapping {pkg.describe(member)} not found")


def _refuse_non_finite(root, where: str) -> None:
    """NaN and infinities in any spelling (xs:double's NaN/INF pass the schema, nan/Infinity do
    not): one message naming the parameter, whichever spelling."""
    for real in root.iterfind(".//ssv:Parameter/ssv:Real", NS):  # (one path for all: one per parameter was slow)
        raw = real.get("value")
        try:
            ok = math.isfinite(float(raw))
        except (TypeError, ValueError):
            continue  # not a number at all: the schema check says so
        if not ok:
            raise CosimError(f"{where}: parameter {real.getparent().get('name')!r}: {raw!r} is not a finite number "
                             "(NaN and infinities are refused)")


def _validate(data: bytes, root, schema: str) -> None:
    """fmpy's schema validation of the document ``data`` (parsed: ``root``), once per content
    (:func:`bilateral.cosim.fmucache.validated`: building the schema is most of reading an SSP)."""
    from .fmucache import validated

    validated(data, schema, lambda: _fssd.validate_tree(root, schema))


def check_ssv_bytes(data: bytes, where: str):
    """Parse and validate an .ssv (fmpy's schema); return the fmpy ParameterSet."""
    try:
        root = etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise CosimError(f"{where}: malformed XML: {exc}")
    _refuse_non_finite(root, where)
    try:
        _validate(data, root, "SystemStructureParameterValues.xsd")
    except Exception as exc:
        raise CosimError(f"{where}: not a valid SSP 1.0 parameter set: {_first_line_of_validation(exc)}")
    return _fssd._get_parameter_set(root)


def _binding_infos(pkg, fel, xel, owner: str, owner_kind: str, level: int) -> list:
    out = []
    xbs = xel.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS) if xel is not None else []
    if len(xbs) != len(fel.parameterBindings):  # pragma: no cover - fmpy reads the same list
        raise CosimError(f"{owner or 'root system'}: could not match ParameterBindings")
    for i, (fb, xb) in enumerate(zip(fel.parameterBindings, xbs)):
        label = f"{owner_kind} '{owner}'" if owner else "the root system"
        where = f"ParameterBinding {i + 1} of {label}"
        src = xb.get("source")
        origin = f"{pkg.describe(pkg.resolve(src, where))}" if src else f"inline {where}"
        params = []
        for ps in fb.parameterValues:
            for p in ps.parameters:
                if p.type is None:
                    raise CosimError(f"{origin}: parameter {p.name!r} has no value element")
                params.append(ParameterValue(p.name, p.type, p.value, p.unit))
        out.append(BindingInfo(owner=owner, owner_kind=owner_kind, level=level, prefix=fb.prefix or "",
                               origin=origin, parameters=params,
                               mapping=_mapping_dict(fb, xb, where)))
    return out


# ------------------------------------------------------------------- reader
def read_ssp(path, parameter_set: Optional[str] = None) -> SSPInfo:
    """Read and check an SSP, and the ``parameter_set`` (see :func:`find_parameter_set`) if
    given; raises CosimError with a one-line message."""
    pkg = Package(Path(path))
    xroot, fssd = _read_ssd(pkg)
    info = SSPInfo(path=pkg.path, kind=pkg.kind, ssd_member=pkg.ssd_member, name=fssd.name,
                   version=fssd.version, package=pkg)
    info.experiment = read_annotations(xroot)
    tree = _Tree(pkg)
    tree.walk(fssd.system, xroot.find("ssd:System", NS), ())
    links, info.unconnected_system_inputs = _links(tree, _incoming(tree))
    links.sort(key=lambda l: (components_index(tree.components, l.dst[0]), l.dst[1]))
    info.links = links
    info.components = sorted(tree.components.values(), key=lambda c: c.index)
    # SSP precedence: within a level later bindings win; higher levels win over lower ones
    info.bindings = sorted(tree.bindings, key=lambda b: -b.level)
    if parameter_set is not None:
        data, where = find_parameter_set(pkg, str(parameter_set))
        info.parameter_set = (where, check_ssv_bytes(data, where).parameters)
    return info


def _read_ssd(pkg: Package) -> tuple:
    """``(lxml root, fmpy's SystemStructureDescription)`` of the package's SSD, validated (SSP 1.0 schema) and
    every parameter binding's source checked before fmpy reads it (fmpy's messages name the wrong file)."""
    ssd_where = pkg.describe(pkg.ssd_member)
    data = pkg.read(pkg.ssd_member)
    try:
        xroot = etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise CosimError(f"{ssd_where}: malformed XML: {exc}")
    if xroot.tag != SSD + "SystemStructureDescription":
        raise CosimError(f"{ssd_where}: not an SSP 1.0 system structure description "
                         f"(root element {etree.QName(xroot).localname!r} in namespace "
                         f"{etree.QName(xroot).namespace!r}; fmpy reads SSP 1.0 only)")
    try:
        _validate(data, xroot, "SystemStructureDescription.xsd")
    except Exception as exc:
        raise CosimError(f"{ssd_where}: not a valid SSP 1.0 SSD: {_first_line_of_validation(exc)}")
    for xb in xroot.iter(SSD + "ParameterBinding"):
        owner = xb.getparent().getparent().get("name")
        _check_binding_xml(pkg, xb, f"ParameterBinding of '{owner}'")
    try:
        fssd = _fssd.read_ssd(pkg.fmpy_source(xroot), validate=False)
    except CosimError:
        raise
    except etree.XMLSyntaxError as exc:
        raise CosimError(f"{ssd_where}: malformed XML in a referenced file: {exc}")
    except KeyError as exc:
        raise CosimError(f"{ssd_where}: a referenced file is missing from the SSP: {exc.args[0] if exc.args else exc}")
    except Exception as exc:
        raise CosimError(f"{ssd_where}: fmpy could not read it: {_first_line_of_validation(exc)}")
    return xroot, fssd


class _Tree:
    """The SSD's systems walked in document order: their connectors, components, bindings and connections."""

    def __init__(self, pkg: Package):
        self.pkg = pkg
        self.ports: dict = {}  # (owner tuple, connector) -> (ConnectorInfo, 'component'|'system')
        self.edges: list = []  # (system path, fmpy Connection, its XML element)
        self.components: dict = {}  # owner tuple -> ComponentInfo
        self.bindings: list = []
        self.xsystems: dict = {}  # system path -> its XML element

    def walk(self, fsys, xsys, path: tuple) -> None:
        """One system (fmpy's and the XML's element) at ``path``, its subsystems recursively."""
        self.xsystems[path] = xsys
        owner = ".".join(path)
        self.bindings.extend(_binding_infos(self.pkg, fsys, xsys, owner, "system", len(path)))
        for name, c in _connector_infos(xsys).items():
            self.ports[(path, name)] = (c, "system")
        xchildren = _children_by_name(xsys)
        if len(xchildren) != len([el for el in xsys.findall("ssd:Elements/*", NS) if isinstance(el.tag, str)]):
            names = [el.get("name") for el in xsys.findall("ssd:Elements/*", NS) if isinstance(el.tag, str)]
            twice = next(n for n in names if names.count(n) > 1)
            where = f"system '{owner}'" if owner else "the SSD's system"
            raise CosimError(f"element name '{twice}' is used twice in {where}: every component needs "
                             "its own name")
        fel_by_name = {el.name: el for el in fsys.elements}
        # document order (fmpy lists components before subsystems)
        for name in [n for n in xchildren if n in fel_by_name]:
            el, xel = fel_by_name[name], xchildren[name]
            cpath = path + (el.name,)
            if isinstance(el, _fssd.Component):
                self.component(el, xel, cpath)
            elif isinstance(el, _fssd.System):
                self.walk(el, xel, cpath)
            else:
                raise CosimError(f"element '{'.'.join(cpath)}': {type(el).__name__} is not supported")
        xconns = xsys.findall("ssd:Connections/ssd:Connection", NS)
        for fc, xc in zip(fsys.connections, xconns):
            self.edges.append((path, fc, xc))

    def component(self, el, xel, cpath: tuple) -> None:
        """One FMU component (fmpy's and the XML's element) at ``cpath``: checked, its connectors and bindings."""
        dotted = ".".join(cpath)
        typ = el.type or "application/x-fmu-sharedlibrary"
        if typ != "application/x-fmu-sharedlibrary":
            raise CosimError(f"component '{dotted}': type {typ!r} is not supported (FMUs only)")
        impl = xel.get("implementation", "any") if xel is not None else "any"
        if impl not in ("any", "CoSimulation"):
            raise CosimError(f"component '{dotted}': implementation={impl!r} is not supported "
                             "(co-simulation only)")
        if dotted in {c.path for c in self.components.values()}:
            raise CosimError(f"component name '{dotted}' is used twice")
        src = self.pkg.resolve(el.source, f"component '{dotted}'")
        comp = ComponentInfo(path=dotted, source=src, connectors=_connector_infos(xel), index=len(self.components))
        self.components[cpath] = comp
        for name, c in comp.connectors.items():
            self.ports[(cpath, name)] = (c, "component")
        self.bindings.extend(_binding_infos(self.pkg, el, xel, dotted, "component", len(cpath)))


def _incoming(tree: _Tree) -> dict:
    """The connections as directed edges between ports: ``{destination port: (source port, (factor, offset),
    transformed, text)}``, each port known and each input connected once."""
    incoming: dict = {}
    for path, fc, xc in tree.edges:
        a = (path + (fc.startElement,) if fc.startElement else path, fc.startConnector)
        b = (path + (fc.endElement,) if fc.endElement else path, fc.endConnector)
        text = (f"connection {(fc.startElement + '.') if fc.startElement else ''}{fc.startConnector} -> "
                f"{(fc.endElement + '.') if fc.endElement else ''}{fc.endConnector}"
                + (f" in subsystem '{'.'.join(path)}'" if path else ""))
        for (owner, conn), elname in ((a, fc.startElement), (b, fc.endElement)):
            if (owner, conn) not in tree.ports:
                known = list(_children_by_name(tree.xsystems[path]))
                if elname and elname not in known:
                    raise CosimError(f"{text}: unknown element '{elname}' (elements: {', '.join(known)})")
                who = f"element '{elname}'" if elname else "the system"
                raise CosimError(f"{text}: {who} has no connector '{conn}' declared in the SSD")
        ra, rb = _role(tree.ports, a, path), _role(tree.ports, b, path)
        if ra == "src" and rb == "dst":
            s, d = a, b
        elif ra == "dst" and rb == "src":
            s, d = b, a
        else:
            ka, kb = tree.ports[a][0].kind, tree.ports[b][0].kind
            raise CosimError(f"{text}: cannot connect a connector of kind {ka} to one of kind {kb}")
        factor, offset, transformed = _transformation(xc, text)
        if d in incoming:
            raise CosimError(f"{text}: input already connected ({incoming[d][3]})")
        incoming[d] = (s, (factor, offset), transformed, text)
    return incoming


def _transformation(xc, text: str) -> tuple:
    """``(factor, offset, transformed)`` of a connection's ``ssc:LinearTransformation`` (fmpy misses it)."""
    factor, offset, transformed = 1.0, 0.0, False
    for child in xc:
        if not isinstance(child.tag, str) or not child.tag.startswith(SSC):
            continue
        local = child.tag[len(SSC):]
        if local == "LinearTransformation":
            factor = _float_attr(child, "factor", text) if child.get("factor") is not None else 1.0
            offset = _float_attr(child, "offset", text) if child.get("offset") is not None else 0.0
            transformed = True
        elif local.endswith("MappingTransformation"):
            raise CosimError(f"{text}: {local} is not supported")
    return factor, offset, transformed


def _links(tree: _Tree, incoming: dict) -> tuple:
    """``([LinkInfo], unconnected system inputs)``: every connected component input traced back through
    system connectors to the component output that feeds it, the transformations on the way composed."""
    links = []
    unconnected_sys = []
    for (owner, conn), (cinfo, kind) in tree.ports.items():
        if kind != "component" or (owner, conn) not in incoming:
            continue
        s, chain_f, chain_o, transformed, texts = _trace(tree, incoming, (owner, conn))
        if s is None:
            unconnected_sys.append(f"{'.'.join(owner)}.{conn}")
            continue
        src_comp = tree.components[s[0]].path
        dst_comp = tree.components[owner].path
        if tree.ports[s][0].kind not in ("output", "calculatedParameter"):
            raise CosimError(f"{texts[-1]}: source {src_comp}.{s[1]} is of kind {tree.ports[s][0].kind}")
        if cinfo.kind == "parameter":
            raise CosimError(f"{texts[0]}: connections into parameters are not supported "
                             f"({dst_comp}.{conn}); use a parameter binding")
        links.append(LinkInfo(src=(src_comp, s[1]), dst=(dst_comp, conn), factor=chain_f, offset=chain_o,
                              transformed=transformed, where=texts[0]))
    return links, unconnected_sys


def _trace(tree: _Tree, incoming: dict, node: tuple) -> tuple:
    """``(source port or None, factor, offset, transformed, connection texts)`` of the input port ``node``:
    value(node) = factor * value(source) + offset; None where a system connector is fed from nowhere."""
    chain_f, chain_o, transformed = 1.0, 0.0, False
    texts = []
    seen = set()
    while True:
        if node in seen:  # pragma: no cover - a cycle of system connectors
            raise CosimError(f"{texts[-1]}: connections through system connectors form a cycle")
        seen.add(node)
        s, (f, o), tr, text = incoming[node]
        texts.append(text)
        # compose: value(node) = f * value(s) + o
        chain_o = chain_f * o + chain_o
        chain_f = chain_f * f
        transformed = transformed or tr
        if tree.ports[s][1] == "component":
            return s, chain_f, chain_o, transformed, texts
        if s not in incoming:  # a system connector fed from nowhere
            return None, chain_f, chain_o, transformed, texts
        node = s


def components_index(components: dict, path: str) -> int:
    for c in components.values():
        if c.path == path:
            return c.index
    return -1


def _role(ports, port, system_path: tuple) -> str:
    """'src' or 'dst' of a connector, seen from inside ``system_path``."""
    cinfo, kind = ports[port]
    k = cinfo.kind
    inside = port[0] == system_path  # the system's own connector
    if kind == "system" and inside:
        return {"input": "src", "output": "dst", "parameter": "src", "calculatedParameter": "dst"}.get(k, "?")
    return {"input": "dst", "output": "src", "parameter": "dst", "calculatedParameter": "src"}.get(k, "?")


def find_parameter_set(pkg: Package, name: str) -> tuple:
    """Resolve a command-line parameter set: a file path, or NAME in a parameter folder.

    Returns (bytes, description).  Search order for NAME (with or without
    ``.ssv``): the path as given; then inside the SSP: ``parameters/``,
    ``resources/``, ``resources/parameters/`` (and a member path as given).
    """
    p = Path(name)
    if p.is_file():
        try:
            return p.read_bytes(), str(p)
        except OSError as exc:
            raise CosimError(f"{p}: cannot read ({exc})")
    stem = name if name.lower().endswith(".ssv") else name + ".ssv"
    base = posixpath.dirname(pkg.ssd_member)
    candidates = [stem, f"parameters/{stem}", f"resources/{stem}", f"resources/parameters/{stem}"]
    for c in candidates:
        member = posixpath.normpath(posixpath.join(base, c))
        if pkg.exists(member):
            return pkg.read(member), pkg.describe(member)
    available = sorted({posixpath.basename(m)[:-4] for m in pkg.members()
                        if m.lower().endswith(".ssv")})
    hint = f" (available: {', '.join(available)})" if available else " (the SSP has no .ssv files)"
    raise CosimError(f"parameter set {name!r}: no such file, and not found in the SSP's parameters/ "
                     f"or resources/ folders{hint}")
