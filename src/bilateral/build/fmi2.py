"""The native (C) edition's FMI 2.0 FMUs, generated from the same single declaration.

Each native FMU is the neutral co-simulation core (``native/core/bl_core.c``) under its FMI 2.0
face (``native/fmi2/bl_fmi2.c``), a thin model face (``native/faces/<Model>.c``) and the model's algorithm in C (``native/models/...``), as
:mod:`bilateral.build.models` lists them.  This module writes

- ``modelDescription.xml``: the pythonfmu edition's, completed by the same
  :func:`bilateral.build.modeldesc.complete`, with ``needsExecutionTool="false"``, the memory
  callbacks used and ``<SourceFiles>``;

and builds the FMU reproducibly: ``sources/`` (every C file flat, the generated
``<Model>_variables.h`` and ``<Model>_ranges.h`` of :mod:`bilateral.build.cgen`, so ``fmpy
compile`` builds it as it is) and ``binaries/`` for the platforms of
:data:`bilateral.build.toolchain.TARGETS`.  See docs/native.md.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any, Mapping, Sequence

from bilateral.fmi.variables import Variables

from .models import NativeModel, source_files
from .package import digest_token, write_native_fmu
from .toolchain import TARGETS

#: the log categories of every FMU of the project (pythonfmu's, so both editions declare the same)
LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    ("logStatusDiscard", "Log messages with fmi2Discard status."),
    ("logStatusError", "Log messages with fmi2Error status."),
    ("logStatusFatal", "Log messages with fmi2Fatal status."),
    ("logAll", "Log all messages."),
)
#: the namespace of the GUIDs (uuid5 of a hash of the FMU's contents)
NAMESPACE = uuid.UUID("a3f0e7a2-1f4b-4d8e-9c55-0b7e61d2c9a4")


def model_description(face, variables: Variables, start: Mapping[str, Any], *, guid: str,
                      sources: Sequence[str], version: str, flags: Mapping[str, bool]) -> bytes:
    """The native FMU's modelDescription.xml: the same skeleton pythonfmu writes, completed by
    :func:`bilateral.build.modeldesc.complete` from the declaration, plus ``<SourceFiles>``."""
    from lxml import etree

    from .modeldesc import complete

    name = face.model_name or face.__name__
    root = etree.Element("fmiModelDescription", fmiVersion="2.0", modelName=name, guid="",
                         variableNamingConvention="structured")
    for attr in ("description", "author", "license", "version", "copyright"):
        value = getattr(face, attr, None)
        if value is not None:
            root.set(attr, value)
    cs = etree.SubElement(root, "CoSimulation", modelIdentifier=name)
    files = etree.SubElement(cs, "SourceFiles")
    for s in sources:
        etree.SubElement(files, "File", name=s)
    cats = etree.SubElement(root, "LogCategories")
    for cname, desc in LOG_CATEGORIES:
        etree.SubElement(cats, "Category", name=cname, description=desc)
    de = getattr(face, "default_experiment", None)
    if de is not None:
        attrs = {}
        for key, attr in (("startTime", "start_time"), ("stopTime", "stop_time"), ("stepSize", "step_size"),
                          ("tolerance", "tolerance")):
            if getattr(de, attr, None) is not None:
                attrs[key] = str(getattr(de, attr))
        etree.SubElement(root, "DefaultExperiment", attrs)
    mv = etree.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        etree.SubElement(mv, "ScalarVariable", name=v.name, valueReference=str(vr), causality=v.causality,
                         variability=v.variability)
    skeleton = etree.tostring(root)
    return complete(skeleton, variables, guid=guid, start=start, cosim_flags=flags,
                    generation_tool="bilateral build_fmu.py (native C edition)", version=version)


def cosim_flags(face) -> dict:
    variable = not (getattr(face, "constant_step", False) or getattr(face, "fixed_step_parameter", None))
    return {
        "needsExecutionTool": False,
        "canHandleVariableCommunicationStepSize": variable,
        "canInterpolateInputs": False,
        "canBeInstantiatedOnlyOncePerProcess": False,
        "canGetAndSetFMUstate": True,
        "canSerializeFMUstate": True,
        "canNotUseMemoryManagementFunctions": False,  # the instance lives in the host's allocator
    }


def build_fmu(model: NativeModel, face, start: Mapping[str, Any], out: Path, *,
              platforms: Sequence[str] = tuple(TARGETS), version: str = "0.1.0",
              verbose: bool = False) -> Path:
    """Build ``out/<Model>.fmu`` (byte-reproducible).  ``face``: the declaration's owner (a FmuFace
    subclass or a stand-in with the same attributes); ``start``: the build-time start values."""
    variables = face.variables
    name = model.name
    sources = source_files(model)
    header_name = f"{name}_variables.h"
    names = sorted([*sources, header_name])
    flags = cosim_flags(face)

    def md(guid: str) -> bytes:
        return model_description(face, variables, start, guid=guid, sources=[n for n in names if n.endswith(".c")],
                                 version=version, flags=flags)

    # GUID = hash of the modelDescription and every source, GUID blanked (the binaries follow from them)
    guid = digest_token(NAMESPACE, (md(""), model.variables_header(face, start, "").encode()), sources)

    sources[header_name] = model.variables_header(face, start, guid).encode()
    path = write_native_fmu(out, name, md(guid), sources, {p: TARGETS[p] for p in platforms}, "native C edition")
    if verbose:
        print(f"built {path}  guid {guid}  ({', '.join(platforms)})")
    return path


def build_native(name: str, out: Path, platforms: Sequence[str] = tuple(TARGETS), verbose: bool = True) -> Path:
    """``out/<name>.fmu``, the native FMI 2.0 FMU of model ``name`` (:func:`bilateral.build.models.models`)
    from its declaration and build-time start values (:func:`bilateral.build.products.build_products`)."""
    import bilateral

    from . import ROOT
    from .models import models
    from .products import build_products

    model = models()[name]
    if model.script:
        face, start, _ = build_products(ROOT / model.script)
    else:
        face, start = model.declaration, {}
    return build_fmu(model, face, start, Path(out), platforms=platforms, version=bilateral.__version__,
                     verbose=verbose)
