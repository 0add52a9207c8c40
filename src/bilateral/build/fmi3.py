"""The FMI 3.0 edition of the native FMUs, from the same C model code and the same declarations.

Each FMI 3.0 FMU is its FMI 2.0 twin's face, algorithm and generated variable table
(:mod:`bilateral.build.fmi2`) with the FMI 3.0 face ``native/fmi3/bl_fmi3.c`` in place of the
FMI 2.0 face ``bl_fmi2.c``: both map their API onto the same neutral core ``native/core/bl_core.c``,
so both editions compute the same numbers and refuse the same input with the same statuses.  This
module writes what FMI 3.0 describes differently:

- ``modelDescription.xml`` (FMI 3.0): ``Float64``/``Int32``/``Boolean``/``Enumeration``
  variables with units and unit definitions, an ``EnumerationType`` per enumeration,
  ``ModelStructure`` (``Output`` with dependencies by value reference, ``InitialUnknown``),
  ``canHandleVariableCommunicationStepSize`` and ``fixedInternalStepSize`` from the model's
  sampling (a fixed sample period parameter or a latched first step);
- ``sources/buildDescription.xml``: the C files a tool compiles (C99, no FMA contraction);

and builds ``<out>/<Model>.fmu`` reproducibly with binaries for the FMI 3.0 platform tuples
(``x86_64-linux``, ``aarch64-linux`` against the glibc 2.17 baseline, ``x86_64-windows``,
``x86_64-darwin``, ``aarch64-darwin``, all with the ``ziglang`` package's clang).  See docs/fmi3.md.
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

from bilateral.fmi.variables import UNITS, Variables

from . import fmi2, toolchain
from . import models as native_models
from .models import NATIVE, NativeModel, fmi_headers
from .package import digest_token, write_native_fmu
from .toolchain import Target

LAYER3 = NATIVE / "fmi3" / "bl_fmi3.c"
#: the FMI 2.0 face and headers of the twin's sources, which the FMI 3.0 face replaces
FMI2_ONLY = ("bl_fmi2.c", "fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: FMI 3.0 requires one independent variable; its value reference follows the declared ones
TIME_NAME, TIME_UNIT = "time", "s"
#: the namespace of the instantiation tokens (uuid5 of a hash of the FMU's contents)
NAMESPACE = uuid.UUID("5c7e4b0a-3f0e-4c59-9d2e-6a1f0b8e2d71")

TARGETS = {
    "x86_64-linux": Target("x86_64-linux", ".so", toolchain.TARGETS["linux64"].zig),
    "aarch64-linux": Target("aarch64-linux", ".so", toolchain.TARGETS["aarch64-linux"].zig),
    "x86_64-windows": Target("x86_64-windows", ".dll", ("x86_64-windows-gnu",)),
    "x86_64-darwin": Target("x86_64-darwin", ".dylib", ("x86_64-macos",)),
    "aarch64-darwin": Target("aarch64-darwin", ".dylib", ("aarch64-macos",)),
}
PLATFORMS = tuple(TARGETS)

_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
          "Enumeration": "Enumeration"}


def platforms_for(fmi2_platforms: Iterable[str]) -> tuple:
    """The FMI 3.0 platform tuples of a build asked for the FMI 2.0 platforms ``fmi2_platforms``:
    linux64 -> x86_64-linux, win64 -> x86_64-windows, darwin64 -> x86_64-darwin + aarch64-darwin;
    aarch64-linux when asked for (the FMI 2.0 build's own folder of that name) or whenever the build
    cross-compiles anyway."""
    fmi2 = set(fmi2_platforms)
    out = []
    if "linux64" in fmi2:
        out.append("x86_64-linux")
    if fmi2 & {"aarch64-linux", "win64", "darwin64"}:
        out.append("aarch64-linux")
    if "win64" in fmi2:
        out.append("x86_64-windows")
    if "darwin64" in fmi2:
        out += ["x86_64-darwin", "aarch64-darwin"]
    return tuple(out)


# ------------------------------------------------------------------- modelDescription
def fixed_step(face, start: Mapping[str, Any]) -> Optional[float]:
    """The communication step a model requires, if one is fixed at build time (its sample period
    parameter's start value), else None."""
    name = getattr(face, "fixed_step_parameter", None)
    if not name:
        return None
    var = next(v for v in face.variables if v.name == name)
    return float(start.get(name, var.start))


def cosim_attributes(face, start: Mapping[str, Any]) -> dict:
    """The CoSimulation element's attributes (FMI 3.0 names), from the FMI 2.0 edition's flags."""
    flags = fmi2.cosim_flags(face)
    attrs = {
        "needsExecutionTool": flags["needsExecutionTool"],
        "canBeInstantiatedOnlyOncePerProcess": flags["canBeInstantiatedOnlyOncePerProcess"],
        "canGetAndSetFMUState": flags["canGetAndSetFMUstate"],
        "canSerializeFMUState": flags["canSerializeFMUstate"],
        "providesDirectionalDerivatives": False,
        "providesAdjointDerivatives": False,
        "providesPerElementDependencies": False,
        "canHandleVariableCommunicationStepSize": flags["canHandleVariableCommunicationStepSize"],
        "maxOutputDerivativeOrder": 0,
        "providesIntermediateUpdate": False,
        "mightReturnEarlyFromDoStep": False,
        "canReturnEarlyAfterIntermediateUpdate": False,
        "hasEventMode": False,
        "providesEvaluateDiscreteStates": False,
    }
    h = fixed_step(face, start)
    if h is not None:
        attrs["fixedInternalStepSize"] = h
    return attrs


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def model_description(face, variables: Variables, start: Mapping[str, Any], *, token: str, version: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of a native model (deterministic bytes): the FMI 2.0 twin's
    (:func:`bilateral.build.fmi2.model_description`, from the same declaration) translated element
    by element -- ScalarVariable -> Float64/Int32/Boolean/Enumeration with the same attributes,
    SimpleType -> EnumerationType, ModelStructure indices -> value references -- with the FMI 3.0
    CoSimulation capabilities and the independent variable ``time``."""
    from copy import deepcopy

    from lxml import etree

    twin = etree.fromstring(fmi2.model_description(face, variables, start, guid="", sources=(), version=version,
                                                   flags=fmi2.cosim_flags(face)))
    root = etree.Element("fmiModelDescription", fmiVersion="3.0", modelName=twin.get("modelName"),
                         instantiationToken=token)
    for attr in ("description", "author", "version", "copyright", "license"):
        if twin.get(attr) is not None:
            root.set(attr, twin.get(attr))
    root.set("generationTool", "bilateral build_fmu.py (native C edition, FMI 3.0)")
    root.set("variableNamingConvention", twin.get("variableNamingConvention"))
    cs = etree.SubElement(root, "CoSimulation", modelIdentifier=twin.find("CoSimulation").get("modelIdentifier"))
    for key, value in cosim_attributes(face, start).items():
        cs.set(key, _text(value))

    units = deepcopy(twin.find("UnitDefinitions"))
    if units is None:
        units = etree.Element("UnitDefinitions")
    if units.find(f"Unit[@name='{TIME_UNIT}']") is None:  # the unit of the independent variable
        unit = etree.SubElement(units, "Unit", name=TIME_UNIT)
        etree.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[TIME_UNIT].items()})
        units[:] = sorted(units, key=lambda u: u.get("name"))
    root.append(units)
    types = twin.findall("TypeDefinitions/SimpleType")
    if types:
        td = etree.SubElement(root, "TypeDefinitions")
        for st in types:
            et = etree.SubElement(td, "EnumerationType", name=st.get("name"))
            et.extend(deepcopy(item) for item in st.find("Enumeration"))
    cats = deepcopy(twin.find("LogCategories"))
    for c in cats:
        c.set("description", c.get("description").replace("fmi2", "fmi3"))
    root.append(cats)
    if twin.find("DefaultExperiment") is not None:
        root.append(deepcopy(twin.find("DefaultExperiment")))

    mv = etree.SubElement(root, "ModelVariables")
    svs = list(twin.iter("ScalarVariable"))
    if any(sv.get("name") == TIME_NAME for sv in svs):
        raise ValueError(f"{root.get('modelName')}: a variable is named {TIME_NAME!r}, the independent variable")
    etree.SubElement(mv, "Float64", name=TIME_NAME, valueReference=str(len(svs)),
                     description="simulation time (the communication point; read-only)",
                     causality="independent", variability="continuous", unit=TIME_UNIT)
    for sv in svs:
        (typed,) = sv
        etree.SubElement(mv, _TYPES[typed.tag], {**sv.attrib, **typed.attrib})
    vr = {i: sv.get("valueReference") for i, sv in enumerate(svs, start=1)}  # FMI 2.0 indices are 1-based

    ms = etree.SubElement(root, "ModelStructure")
    for u in twin.iterfind("ModelStructure/Outputs/Unknown"):
        o = etree.SubElement(ms, "Output", valueReference=vr[int(u.get("index"))])
        if u.get("dependencies") is not None:
            o.set("dependencies", " ".join(vr[int(i)] for i in u.get("dependencies").split()))
            o.set("dependenciesKind", u.get("dependenciesKind"))
    for u in twin.iterfind("ModelStructure/InitialUnknowns/Unknown"):
        etree.SubElement(ms, "InitialUnknown", valueReference=vr[int(u.get("index"))])
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def build_description(name: str, c_files: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml``: one C99 source set, compiled without FMA contraction (the
    same rounding as the FMI 2.0 edition and the Python one)."""
    from lxml import etree

    root = etree.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = etree.SubElement(root, "BuildConfiguration", modelIdentifier=name)
    fs = etree.SubElement(bc, "SourceFileSet", language="C99", compilerOptions="-ffp-contract=off")
    for f in c_files:
        etree.SubElement(fs, "SourceFile", name=f)
    etree.SubElement(fs, "IncludeDirectory", name=".")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# -------------------------------------------------------------------------- sources
def fmi3_headers() -> list[Path]:
    """The FMI 3.0 standard headers (shipped with fmpy)."""
    return [h.parent / n for h in fmi_headers()[:1]
            for n in ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")]


def fmi3_functions() -> tuple:
    """Every function an FMI 3.0 binary exports, as the standard header declares them."""
    text = fmi3_headers()[0].read_text()
    return tuple(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", text))


def source_files(model: NativeModel) -> dict[str, bytes]:
    """sources/ of the FMI 3.0 FMU: the FMI 2.0 twin's files (the core, the face, the algorithm)
    with bl_fmi3.c and the FMI 3.0 headers in place of the FMI 2.0 face and headers: name -> bytes."""
    files = {n: b for n, b in native_models.source_files(model).items() if n not in FMI2_ONLY}
    for p in (LAYER3, *fmi3_headers()):
        if p.name in files:
            raise ValueError(f"{model.name}: two source files named {p.name}")
        files[p.name] = p.read_bytes()
    return files


# ---------------------------------------------------------------------------- the FMU
def build_fmu(model: NativeModel, face, start: Mapping[str, Any], out: Path, *,
              platforms: Sequence[str] = PLATFORMS, version: str = "0.1.0", verbose: bool = False) -> Path:
    """Build ``out/<Model>.fmu``, the FMI 3.0 edition of ``model`` (byte-reproducible)."""
    variables = face.variables
    name = model.name
    sources = source_files(model)
    header = f"{name}_variables.h"
    c_files = sorted(n for n in [*sources] if n.endswith(".c") and "/" not in n)

    # token = hash of the modelDescription and every source, token blanked
    token = digest_token(NAMESPACE, (model_description(face, variables, start, token="", version=version),
                                     model.variables_header(face, start, "").encode()), sources)

    sources[header] = model.variables_header(face, start, token).encode()  # the FMI 2.0 header, FMI 3.0 token
    sources["buildDescription.xml"] = build_description(name, c_files)
    path = write_native_fmu(out, name, model_description(face, variables, start, token=token, version=version),
                            sources, {p: TARGETS[p] for p in platforms}, "native C edition (FMI 3.0)")
    if verbose:
        print(f"built {path}  token {token}  ({', '.join(platforms)})")
    return path


def build_all(out: Path, *, fmi2_platforms: Sequence[str] = tuple(toolchain.TARGETS),
              only: Optional[Sequence[str]] = None, version: Optional[str] = None,
              verbose: bool = True) -> list[Path]:
    """``out/<Model>.fmu`` for every native model with a face, and (for a full build) the cross-check
    files next to them (:mod:`bilateral.build.crosscheck`: ``<Model>_in.csv``, ``_ref.csv``, ``_ref.opt``).
    The declarations and start values are the FMI 2.0 build's (:func:`bilateral.build.products.build_products`);
    the platforms follow the FMI 2.0 build's (:func:`platforms_for`)."""
    import bilateral

    from . import ROOT
    from .crosscheck import write as write_cross_check
    from .products import build_products

    platforms = platforms_for(fmi2_platforms)
    result = []
    for name, model in native_models.models().items():
        if not model.script or (only and name not in only):
            continue
        face, start = build_products(ROOT / model.script)[:2]
        result.append(build_fmu(model, face, start, Path(out), platforms=platforms,
                                version=version or bilateral.__version__, verbose=verbose))
    if result and not only:
        written = write_cross_check(Path(out))
        tree = cross_check_tree(Path(out), platforms, version or bilateral.__version__)
        if verbose:
            print(f"wrote {len(written)} FMI 3.0 cross-check files into {out} and the cross-check tree {tree}")
    return result


def cross_check_tree(out: Path, platforms: Sequence[str], version: str) -> Path:
    """The FMI cross-check repository's layout (FMI-CROSS-CHECK-RULES.md, 9.1.5) of the FMUs in
    ``out`` and the cross-check files next to them:
    ``out/cross-check/fmus/3.0/cs/<platform tuple>/bilateral/<version>/<Model>/`` holding
    ``<Model>.fmu``, ``<Model>_ref.csv``, ``<Model>_ref.opt`` and ``<Model>_in.csv`` (inputs only)."""
    import shutil

    root = Path(out) / "cross-check"
    if root.exists():
        shutil.rmtree(root)
    for fmu in sorted(Path(out).glob("*.fmu")):
        for platform in platforms:
            folder = root / "fmus" / "3.0" / "cs" / platform / "bilateral" / version / fmu.stem
            folder.mkdir(parents=True)
            for suffix in (".fmu", "_ref.csv", "_ref.opt", "_in.csv"):
                src = Path(out) / f"{fmu.stem}{suffix}"
                if src.is_file():
                    shutil.copyfile(src, folder / src.name)
    return root
