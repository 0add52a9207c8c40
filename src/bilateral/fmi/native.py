"""The native (C) edition of the FMUs, generated from the same single declaration.

Each native FMU is the generic FMI 2.0 layer (``native/fmi2/bl_fmi2.c``), a thin
face (``native/faces/<Model>.c``) and the model's algorithm in C
(``native/models/...``).  This module writes what would otherwise be a second
declaration -- and so is never written by hand:

- ``<Model>_variables.h``: the value references (``VR_<name>``), the
  enumeration items (``BL_<EnumType>_<item>``) and the variable table the
  layer checks every access against (types, causality, variability, start,
  min/max with exclusive bounds, the bounds as the Python edition prints them);
- ``modelDescription.xml``: the pythonfmu edition's, completed by the same
  :func:`bilateral.fmi.modeldesc.complete`, with ``needsExecutionTool="false"``,
  the memory callbacks used and ``<SourceFiles>``;

and builds the FMU reproducibly with the ``ziglang`` package's clang:
``binaries/linux64`` against the glibc 2.17 baseline (loads on old systems,
unlike the machine's cc), ``aarch64-linux`` (the FMI 3.0 tuple: FMI 2.0 names no
ARM platform), ``win64`` and ``darwin64`` (one universal Mach-O holding x86_64
and arm64), and ``sources/`` (every C file flat, so ``fmpy compile`` builds it
as it is).  See docs/native.md.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

from . import native_config
from .variables import Var, Variables, declare

ROOT = Path(__file__).resolve().parents[3]
NATIVE = ROOT / "native"
#: the generic layer and what it shares with the algorithms (bl_repr: Python's repr of a float;
#: bl_strict_fp.h: no FMA contraction; bl_math: the elementary functions, the same bits on every
#: platform, docs/fpmath.md), which live with the plants' algorithms
LAYER = (NATIVE / "fmi2" / "bl_fmi2.c", NATIVE / "include" / "bl_model.h",
         *(NATIVE / "models" / "plants" / n for n in ("bl_repr.c", "bl_repr.h", "bl_range.h", "bl_strict_fp.h",
                                                      "bl_math.c", "bl_math.h", "bl_fnv1a.h")))

#: the log categories of every FMU of the project (pythonfmu's, so both editions declare the same)
LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    ("logStatusDiscard", "Log messages with fmi2Discard status."),
    ("logStatusError", "Log messages with fmi2Error status."),
    ("logStatusFatal", "Log messages with fmi2Fatal status."),
    ("logAll", "Log all messages."),
)
#: warnings are errors; no contraction into FMA (the same rounding as numpy on every target)
CFLAGS = ("-std=c99", "-O2", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
NAMESPACE = uuid.UUID("a3f0e7a2-1f4b-4d8e-9c55-0b7e61d2c9a4")

_TYPES = {"Real": "BL_REAL", "Integer": "BL_INTEGER", "Boolean": "BL_BOOLEAN", "String": "BL_STRING",
          "Enumeration": "BL_ENUMERATION"}
_CAUSALITIES = {"parameter": "BL_PARAMETER", "input": "BL_INPUT", "output": "BL_OUTPUT"}
_VARIABILITIES = {"constant": "BL_CONSTANT", "fixed": "BL_FIXED", "tunable": "BL_TUNABLE",
                  "discrete": "BL_DISCRETE", "continuous": "BL_CONTINUOUS"}


@dataclass(frozen=True)
class Target:
    """One binary of the FMU: FMI platform folder, file suffix, compiler targets (several = one
    universal Mach-O)."""

    platform: str
    suffix: str
    zig: tuple = ()  # () = the machine's cc (:data:`MACHINE_CC`)


#: the oldest glibc a shipped Linux binary may ask for (2.17: CentOS 7 and later); the machine's cc
#: would ask for its own (GLIBC_2.35 for hypot, 2.33 for stat on Debian 12)
GLIBC_FLOOR = (2, 17)
TARGETS = {
    "linux64": Target("linux64", ".so", ("x86_64-linux-gnu.2.17",)),
    # FMI 2.0 has no ARM Linux platform name: the FMI 3.0 tuple, as FMI 2.0 importers on ARM look it up
    "aarch64-linux": Target("aarch64-linux", ".so", ("aarch64-linux-gnu.2.17",)),
    "win64": Target("win64", ".dll", ("x86_64-windows-gnu",)),
    "darwin64": Target("darwin64", ".dylib", ("x86_64-macos", "aarch64-macos")),
}
#: the machine's cc (gcc): the tests' sanitizer builds (ASan/UBSan), never shipped
MACHINE_CC = Target("linux64", ".so")


@dataclass(frozen=True)
class NativeModel:
    """A native FMU: its face (C), its algorithm's sources and where its declaration comes from."""

    name: str
    face: Path
    algorithm: tuple = ()  # the algorithm's C files (or folders of them)
    script: Optional[str] = None  # the pythonfmu face script with the declaration (None: ``declaration``)
    declaration: Any = None  # a face-like object (variables, model_name, ...) when there is no script
    extra_sources: tuple = field(default_factory=tuple)
    #: face class -> extra generated lines of <Model>_variables.h (model facts declared in Python)
    header_extra: Optional[Callable] = None
    #: () -> {group: [(C config field, name in the reason, Param)]}: the declared ranges the algorithm
    #: checks, generated into <Model>_ranges.h (:func:`ranges_header`)
    ranges: Optional[Callable] = None
    #: () -> C text appended to <Model>_ranges.h: further checks declared in Python (the controller's
    #: design fingerprints, :func:`designs_table`)
    ranges_extra: Optional[Callable] = None
    #: () -> {file name: C text}: further generated headers of the algorithm (the controller's config struct,
    #: :mod:`bilateral.fmi.native_config`)
    headers: Optional[Callable] = None


# ------------------------------------------------------------------------------ C table
def _c_double(x: float) -> str:
    r = repr(float(x))
    return r if any(ch in r for ch in ".en") else r + ".0"


def _c_string(s: Optional[str]) -> str:
    if s is None:
        return "NULL"
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _x_macros(variables: Variables) -> list[str]:
    """X-macros over the parameters, inputs and outputs, so a face fills a config struct whose
    field names are the variable names without listing them again: ``SCALAR(name, vr)`` and, for
    ``<base>_<k>`` (a coefficient block), ``ELEMENT(base, k, vr)``."""
    import re

    lines = []
    for causality, macro in (("parameter", "BL_PARAMETERS"), ("input", "BL_INPUTS"), ("output", "BL_OUTPUTS")):
        items = []
        for vr, v in enumerate(variables):
            if v.causality != causality:
                continue
            m = re.fullmatch(r"(.+)_(\d+)", c_name(v.name))
            items.append(f"ELEMENT({m.group(1)}, {m.group(2)}, {vr})" if m else f"SCALAR({c_name(v.name)}, {vr})")
        lines.append(f"#define {macro}(SCALAR, ELEMENT) \\")
        lines += [f"    {item} \\" for item in items]
        lines.append("")
    return lines


def c_name(name: str) -> str:
    """A variable's name as a C identifier (``reference.amplitude`` -> ``reference_amplitude``)."""
    import re

    return re.sub(r"\W", "_", name)


def variables_header(name: str, variables: Variables, start: Mapping[str, Any], guid: str,
                     extra: Sequence[str] = (), default_step: Optional[float] = None,
                     symbol: Optional[str] = None) -> str:
    """``<Model>_variables.h``: value references, enumeration items, the layer's variable table,
    the X-macros over parameters/inputs/outputs and a model's ``extra`` generated lines.
    ``symbol``: the name of the face's model table where it is linked with other models into one
    binary (``BL_MODEL_SYMBOL``, bl_model.h); None: ``bl_model``."""
    lines = [
        f"/* {name}: generated by bilateral.fmi.native from the model's declaration -- do not edit */",
        f"#ifndef BL_{name.upper()}_VARIABLES_H",
        f"#define BL_{name.upper()}_VARIABLES_H",
        *([f"#define BL_MODEL_SYMBOL {symbol}"] if symbol else []),
        '#include "bl_model.h"',
        "",
        f'#define BL_MODEL_NAME "{name}"',
        f'#define BL_GUID "{guid}"',
        f"#define BL_NVARS {len(variables)}u",
        *([f"#define BL_DEFAULT_STEP {_c_double(default_step)} /* DefaultExperiment stepSize */"]
          if default_step else []),
        "",
        "enum {",
    ]
    lines += [f"    VR_{c_name(v.name)} = {vr}," for vr, v in enumerate(variables)]
    lines += ["};", ""]
    enums: dict = {}
    for v in variables:
        if v.type == "Enumeration":
            enums.setdefault(v.enum_type, v.items)
    for etype, items in enums.items():
        import re

        names = [re.sub(r"\W", "_", item) for item in items]
        lines.append(f"enum {{ {', '.join(f'BL_{etype}_{n} = {i}' for i, n in enumerate(names, 1))} }};")
    lines += ["", "static const BLVar BL_VARIABLES[BL_NVARS] = {"]
    for v in variables:
        value = start.get(v.name, v.start)
        flags = []
        if v.min is not None:
            flags.append("BL_HAS_MIN")
        if v.max is not None:
            flags.append("BL_HAS_MAX")
        if v.min_exclusive:
            flags.append("BL_MIN_EXCLUSIVE")
        if v.max_exclusive:
            flags.append("BL_MAX_EXCLUSIVE")
        x = 0.0 if value is None else float(v.coerce(value))
        lines.append(
            f"    {{{_c_string(v.name)}, {_TYPES[v.type]}, {_CAUSALITIES[v.causality]}, "
            f"{_VARIABILITIES[v.variability]}, {' | '.join(flags) or '0'}, {_c_double(x)}, "
            f"{_c_double(v.min if v.min is not None else 0.0)}, {_c_double(v.max if v.max is not None else 0.0)}, "
            f"{_c_string(None if v.min is None else str(v.min))}, {_c_string(None if v.max is None else str(v.max))}}},"
        )
    lines += ["};", ""]
    lines += _x_macros(variables)
    lines += [*extra, "", "#endif", ""]
    return "\n".join(lines)


def model_header(model: "NativeModel", face, start: Mapping[str, Any], guid: str,
                 symbol: Optional[str] = None) -> str:
    """``<Model>_variables.h`` of a native model as its FMU's build writes it (``symbol``: see
    :func:`variables_header`)."""
    extra = model.header_extra(face) if model.header_extra else ()
    step = getattr(getattr(face, "default_experiment", None), "step_size", None)
    return variables_header(model.name, face.variables, start, guid, extra, step, symbol)


# ---------------------------------------------------------------------- range checks
def _range_row(field_name: str, shown: str, param) -> str:
    r = param.range
    flags = [f for f, on in (("BLR_MIN", r.min is not None), ("BLR_MAX", r.max is not None),
                             ("BLR_MIN_OPEN", r.min_open), ("BLR_MAX_OPEN", r.max_open)) if on]
    return (f"CHECK(cfg, {field_name}, {_c_string(shown)}, {int(param.type == 'Integer')}, "
            f"{' | '.join(flags) or '0u'}, {_c_double(r.min if r.min is not None else 0.0)}, "
            f"{_c_double(r.max if r.max is not None else 0.0)}, {_c_string(str(r))})")


def ranges_header(name: str, groups: Mapping[str, Sequence]) -> str:
    """``<Model>_ranges.h``: per group an X-macro ``BLR_<GROUP>(CHECK, cfg)`` listing, in the order the
    Python edition checks them, the Real and Integer parameters with the declared range
    (:class:`bilateral.parameters.Range`: bounds, open or closed, its text) -- so that the C algorithm
    refuses exactly what the declaration refuses, worded as :meth:`bilateral.parameters.Param.check`
    words it (``native/models/plants/bl_range.h``: ``BLR_CHECK``).  Enumerations and Booleans are
    the algorithm's own (their FMU values are numbers)."""
    lines = [f"/* {name}: the declared ranges, generated by bilateral.fmi.native from bilateral.parameters -- "
             "do not edit */",
             f"#ifndef BL_{name.upper()}_RANGES_H", f"#define BL_{name.upper()}_RANGES_H",
             '#include "bl_range.h"', "",
             "/* CHECK(cfg, field, name, is_int, flags, min, max, range text) */"]
    for group, rows in groups.items():
        rows = [row for row in rows if row[2].type in ("Real", "Integer")]
        lines.append(f"#define BLR_{group}(CHECK, cfg) \\")
        lines += [f"    {_range_row(*row)} \\" for row in rows]
        lines.append("")
    lines += ["#endif", ""]
    return "\n".join(lines)


def model_ranges_header(model: "NativeModel") -> str:
    """``<Model>_ranges.h`` of ``model``: :func:`ranges_header` and the model's ``ranges_extra``."""
    text = ranges_header(model.name, model.ranges())
    if model.ranges_extra:
        text = text.replace("\n#endif\n", "\n" + model.ranges_extra() + "\n#endif\n")
    return text


def designs_table(blocks) -> str:
    """The controller's design fingerprints in C (:data:`bilateral.fmi.controller_presets.DESIGN_BLOCKS`):
    ``BLD_BLOCKS[]``, per block the preset, the messages' names, the config offsets of the run-time inputs,
    of the design parameters and of every value the fingerprint covers (in its order), and of the
    fingerprint; ``BLD_<preset>_<suffix>`` its index.  The algorithm computes and compares as
    :func:`~bilateral.fmi.controller_presets.fingerprint` and :func:`~bilateral.fmi.controller_presets.check_design`."""
    import re

    def off(name: str) -> str:
        m = re.fullmatch(r"(.+)_(\d+)", c_name(name))
        if m:
            return f"offsetof(blc_Config, {m.group(1)}) + {m.group(2)} * sizeof(double)"
        return f"offsetof(blc_Config, {c_name(name)})"

    n_in, n_hash = max(len(b.inputs) for b in blocks), max(len(b.hashed) for b in blocks)
    lines = ["/* the design fingerprints (bilateral.fmi.controller_presets.DESIGN_BLOCKS): checked at set-up */",
             f"#define BLD_MAX_INPUTS {n_in}", f"#define BLD_MAX_HASHED {n_hash}",
             "typedef struct {",
             "    const char *preset, *block, *designs, *fingerprint_name; /* names in the messages */",
             "    size_t fingerprint; /* the int field */",
             "    int n_inputs;",
             "    const char *input_name[BLD_MAX_INPUTS], *design_name[BLD_MAX_INPUTS];",
             "    size_t input[BLD_MAX_INPUTS], design[BLD_MAX_INPUTS]; /* double fields */",
             "    int n_hashed;",
             "    size_t hashed[BLD_MAX_HASHED]; /* double fields, in the fingerprint's order */",
             "} BLDesignBlock;",
             f"static const BLDesignBlock BLD_BLOCKS[{len(blocks)}] = {{"]
    for b in blocks:
        sfx = b.block.rsplit("_", 1)[1]
        lines += [f"    {{{_c_string(b.preset)}, {_c_string(b.block)}, {_c_string(f'{b.prefix}design_*_{sfx}')}, "
                  f"{_c_string(b.fingerprint)}, {off(b.fingerprint)}, {len(b.inputs)},",
                  f"     {{{', '.join(_c_string(r) for r, _ in b.inputs)}}},",
                  f"     {{{', '.join(_c_string(d) for _, d in b.inputs)}}},",
                  f"     {{{', '.join(off(r) for r, _ in b.inputs)}}},",
                  f"     {{{', '.join(off(d) for _, d in b.inputs)}}},",
                  f"     {len(b.hashed)}, {{{', '.join(off(n) for n in b.hashed)}}}}},"]
    lines.append("};")
    lines += [f"#define BLD_{b.preset}_{b.block.rsplit('_', 1)[1]} {i}" for i, b in enumerate(blocks)]
    return "\n".join(lines) + "\n"


def generated_headers(model: "NativeModel") -> dict[str, str]:
    """``{file name: text}``: the headers generated for ``model``'s algorithm (``<Model>_ranges.h``, its
    ``headers``)."""
    out = {f"{model.name}_ranges.h": model_ranges_header(model)} if model.ranges else {}
    return {**out, **(model.headers() if model.headers else {})}


def write_ranges_headers(folder: Path) -> Path:
    """Every native model's generated algorithm headers (:func:`generated_headers`) into ``folder`` (for
    compiling an algorithm on its own, e.g. in the tests); returns ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for m in models().values():
        for n, text in generated_headers(m).items():
            (folder / n).write_text(text)
    return folder


# ------------------------------------------------------------------- modelDescription
def model_description(face, variables: Variables, start: Mapping[str, Any], *, guid: str,
                      sources: Sequence[str], version: str, flags: Mapping[str, bool]) -> bytes:
    """The native FMU's modelDescription.xml: the same skeleton pythonfmu writes, completed by
    :func:`bilateral.fmi.modeldesc.complete` from the declaration, plus ``<SourceFiles>``."""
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


# -------------------------------------------------------------------------- compiling
def fmi_headers() -> list[Path]:
    """The FMI 2.0 standard headers (shipped with fmpy)."""
    import fmpy

    code = Path(fmpy.__file__).parent / "c-code"
    return [code / h for h in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")]


def source_files(model: NativeModel) -> dict[str, bytes]:
    """Every file of the FMU's sources/ (flat) except the generated variables header: name -> bytes
    (the generated ranges header included)."""
    paths = list(LAYER) + [model.face] + [Path(p) for p in model.extra_sources]
    for item in map(Path, model.algorithm):  # a folder: all its C files; or files
        paths += sorted(p for p in item.iterdir() if p.suffix in (".c", ".h")) if item.is_dir() else [item]
    paths += fmi_headers()
    out: dict[str, bytes] = {}
    seen: set = set()
    for p in paths:
        if p.resolve() in seen:
            continue
        seen.add(p.resolve())
        if p.name in out:
            raise ValueError(f"{model.name}: two source files named {p.name}")
        out[p.name] = p.read_bytes()
    out.update((n, text.encode()) for n, text in generated_headers(model).items())
    return out


def zig_cc() -> list[str]:
    return [sys.executable, "-m", "ziglang", "cc"]


def _zig_stamp(triple: str) -> Path:
    cache = os.environ.get("ZIG_GLOBAL_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or
                                                           Path.home() / ".cache") / "zig"
    return Path(cache) / f"bilateral-built-{triple}"


def zig_warm(triple: str) -> bool:
    """True once this machine's zig cache holds the target's runtime (a build for it succeeded):
    the first build for a target compiles compiler-rt and its C library (minutes; win64 the most)."""
    return _zig_stamp(triple).is_file()


def compile_binary(src: Path, target: Target, out: Path, *, extra_flags: Sequence[str] = (),
                   cc: Optional[str] = None) -> Path:
    """Compile every .c in ``src`` into one shared library ``out`` for ``target``."""
    cfiles = sorted(p.name for p in src.glob("*.c"))
    common = [*CFLAGS, "-shared", "-I", ".", f"-ffile-prefix-map={src}=.", *extra_flags]
    if not target.zig:
        cmd = [cc or os.environ.get("CC", "cc"), *common, "-fPIC", "-o", str(out), *cfiles, "-lm"]
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
        return out
    slices = []
    for i, triple in enumerate(target.zig):
        # fixed relative names: the output name is written into the binary (PE export name, dylib id)
        name = out.stem + target.suffix
        work = src / f".{triple}"
        work.mkdir(exist_ok=True)
        cmd = [*zig_cc(), "-target", triple, *common, "-o", str(Path(f".{triple}") / name), *cfiles]
        # stripped: no CodeView record (PE) or debug stabs with object paths and times (Mach-O),
        # which carry a fresh GUID / mtime per link
        cmd += ["-s"] if "windows" in triple else ["-s", "-fPIC"]
        if "macos" in triple:
            cmd += [f"-Wl,-install_name,@rpath/{name}"]
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(f"zig cc -target {triple} failed:\n{res.stderr}")
        slices.append((work / name).read_bytes())
        shutil.rmtree(work)
        try:
            _zig_stamp(triple).parent.mkdir(parents=True, exist_ok=True)
            _zig_stamp(triple).touch()
        except OSError:
            pass
    data = slices[0] if len(slices) == 1 else universal_macho(slices)
    out.write_bytes(data)
    return out


def universal_macho(slices: Sequence[bytes]) -> bytes:
    """A universal ("fat") Mach-O of thin slices (what ``lipo -create`` writes): big-endian
    fat_header + fat_arch per slice, each slice aligned to 2^14 bytes."""
    align = 14
    header = struct.pack(">II", 0xCAFEBABE, len(slices))
    offset = 1 << align
    archs, body = b"", b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack("<III", data[:12])
        if magic != 0xFEEDFACF:
            raise ValueError("not a thin 64-bit Mach-O slice")
        pad = (-(offset + len(body))) % (1 << align) if body else 0
        body += b"\0" * pad
        archs += struct.pack(">iiIII", cputype, cpusubtype, offset + len(body), len(data), align)
        body += data
    head = header + archs
    return head + b"\0" * (offset - len(head)) + body


def compile_binaries(name: str, sources: Mapping[str, bytes], targets: Mapping[str, Target]) -> dict[str, bytes]:
    """``{"binaries/<platform>/<name><suffix>": bytes}``: ``sources`` (``{relative path: bytes}``, the
    FMU's sources/) written to a scratch folder and compiled once per ``{platform folder: target}``
    (:func:`compile_binary`).  Shared by the FMI 2.0 and FMI 3.0 builds."""
    out = {}
    with tempfile.TemporaryDirectory(prefix=f"bl_native_{name}_") as tmp:
        src = Path(tmp) / "sources"
        for n, data in sources.items():
            (src / n).parent.mkdir(parents=True, exist_ok=True)
            (src / n).write_bytes(data)
        for platform, target in targets.items():
            binary = Path(tmp) / platform / f"{name}{target.suffix}"
            binary.parent.mkdir()
            compile_binary(src, target, binary)
            out[f"binaries/{platform}/{name}{target.suffix}"] = binary.read_bytes()
    return out


# ---------------------------------------------------------------------------- the FMU
def _zip(entries: Mapping[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3
            mode = 0o755 if name.startswith("binaries/") else 0o644
            info.external_attr = (0o100000 | mode) << 16
            zf.writestr(info, entries[name], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
    return buf.getvalue()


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
    h = hashlib.sha256(md(""))
    h.update(model_header(model, face, start, "").encode())
    for n in sorted(sources):
        h.update(n.encode() + b"\0" + hashlib.sha256(sources[n]).digest())
    guid = "{" + str(uuid.uuid5(NAMESPACE, h.hexdigest())) + "}"

    entries: dict[str, bytes] = {"modelDescription.xml": md(guid)}
    sources[header_name] = model_header(model, face, start, guid).encode()
    for n, data in sources.items():
        entries[f"sources/{n}"] = data
    # a resources folder, so that every legal resource location names an existing folder
    entries["resources/README.txt"] = (f"{name}: native C edition of the bilateral project; "
                                       "this model needs no resource files.\n").encode()
    entries.update(compile_binaries(name, sources, {p: TARGETS[p] for p in platforms}))
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.fmu"
    path.write_bytes(_zip(entries))
    if verbose:
        print(f"built {path}  guid {guid}  ({', '.join(platforms)})")
    return path


# ------------------------------------------------------------------ the project's models
class NoopFace:
    """The no-op model of the benchmarks: the controller's inputs and two outputs, nothing computed
    (the FMI floor a native FMU pays per call).  A declaration like a face's, for the generator."""

    model_name = "NoopController"
    description = "No-op FMU with the BilateralController's inputs and two outputs (benchmark floor)"
    author = "bilateral project"
    license = "MIT"
    version = None
    fixed_step_parameter = "dt"
    constant_step = False
    default_experiment = None
    variables = declare(
        *(Var(n, "input", start=0.0) for n in ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I")),
        Var("u_s", "output"),
        Var("u_I", "output"),
        Var("dt", "parameter", start=0.002, min=0.0, min_exclusive=True, unit="s"),
    )


def _controller_extra(face) -> list[str]:
    """Which preset reads each parameter (0 all / not a parameter, 1 paper only, 2 robust (and adaptive),
    3 adaptive only): the pythonfmu face's PAPER_ONLY / ROBUST_ONLY / ADAPTIVE_ONLY."""
    module = sys.modules[face.__module__]
    adaptive_only = getattr(module, "ADAPTIVE_ONLY", ())
    of = [1 if v.name in module.PAPER_ONLY else 2 if v.name in module.ROBUST_ONLY else 3 if v.name in adaptive_only
          else 0 for v in face.variables]
    rows = [", ".join(map(str, of[i:i + 32])) for i in range(0, len(of), 32)]
    return ["/* 1: read by the paper preset only, 2: by the robust and adaptive presets (ROBUST_ONLY), 3: by the",
            "   adaptive preset only (PAPER_ONLY / ROBUST_ONLY / ADAPTIVE_ONLY) */",
            "static const unsigned char BL_PRESET_OF[BL_NVARS] = {", *(f"    {r}," for r in rows), "};"]


def models() -> dict[str, NativeModel]:
    """The native models whose C sources exist in this checkout (name -> NativeModel)."""
    faces, plants = NATIVE / "faces", NATIVE / "models" / "plants"
    table = [
        NativeModel("NoopController", faces / "NoopController.c", declaration=NoopFace),
        NativeModel("BilateralController", faces / "BilateralController.c", (NATIVE / "models" / "controller",),
                    script="fmu_src/bilateral_controller.py", header_extra=_controller_extra,
                    ranges=_controller_ranges, ranges_extra=_controller_designs,
                    headers=native_config.controller_headers),
        NativeModel("MotorPlant", faces / "MotorPlant.c", _files(plants, "motor_plant", "noise"),
                    script="plants/bilateral_motor_plant.py", ranges=_motor_ranges),
        NativeModel("TransportDelay", faces / "TransportDelay.c", _files(plants, "transport_delay"),
                    script="plants/bilateral_transport_delay.py"),
        NativeModel("SignalSource", faces / "SignalSource.c", _files(plants, "signal_source"),
                    script="plants/bilateral_signal_source.py", ranges=_signal_ranges),
    ]
    return {m.name: m for m in table if m.face.is_file() and all(Path(a).exists() for a in m.algorithm)}


def _controller_ranges() -> dict:
    from .controller_presets import range_groups

    return range_groups()


def _controller_designs() -> str:
    from .controller_presets import DESIGN_BLOCKS

    return designs_table(DESIGN_BLOCKS) + native_config.controller_fields_table()


def _motor_ranges() -> dict:
    """MotorPlant.validate: MOTOR.check on the plant, i.e. the declared parameters that are its attributes."""
    from bilateral.parameters.motor import MOTOR
    from bilateral.plants.motor import MotorPlant

    plant = MotorPlant()
    return {"MOTOR": [(p.name, p.name, p) for p in MOTOR if hasattr(plant, p.name)]}


def _signal_ranges() -> dict:
    """Signal.validate: SIGNAL.check on the signal's fields, named as it names them."""
    from dataclasses import fields

    from bilateral.parameters.signal import SIGNAL
    from bilateral.plants.signals import CHECK_NAMES, Signal

    own = {f.name for f in fields(Signal)}
    return {"SIGNAL": [(p.name, CHECK_NAMES[p.name], p) for p in SIGNAL if p.name in own]}


def _files(folder: Path, *stems: str) -> tuple:
    return tuple(folder / f"{s}{ext}" for s in stems for ext in (".c", ".h"))


# ------------------------------------------------------------------ reading the binaries
#: the FMI 2.0 functions a co-simulation FMU exports (common + co-simulation)
FMI2_FUNCTIONS = tuple("fmi2" + n for n in (
    "GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance SetupExperiment "
    "EnterInitializationMode ExitInitializationMode Terminate Reset GetReal GetInteger GetBoolean GetString "
    "SetReal SetInteger SetBoolean SetString GetFMUstate SetFMUstate FreeFMUstate SerializedFMUstateSize "
    "SerializeFMUstate DeSerializeFMUstate GetDirectionalDerivative SetRealInputDerivatives "
    "GetRealOutputDerivatives DoStep CancelStep GetStatus GetRealStatus GetIntegerStatus GetBooleanStatus "
    "GetStringStatus").split())


@dataclass
class Linkage:
    """What a shared library exports and what it needs from outside."""

    format: str  # "ELF", "PE", "Mach-O <arch>"
    exports: set
    libraries: set  # DT_NEEDED / imported DLLs / LC_LOAD_DYLIB
    versions: set = field(default_factory=set)  # ELF: symbol versions needed (GLIBC_2.2.5, ...)


def elf_linkage(path) -> Linkage:
    """Exports (defined, global or weak, default visibility), NEEDED libraries and the symbol
    versions the dynamic loader will ask for (.gnu.version_r: GLIBC_2.2.5, ...), read with
    pyelftools (a test dependency).  ``path``: a file or the binary's bytes."""
    from elftools.elf.dynamic import DynamicSection
    from elftools.elf.elffile import ELFFile
    from elftools.elf.gnuversions import GNUVerNeedSection

    exports, libs, versions = set(), set(), set()
    with (io.BytesIO(path) if isinstance(path, (bytes, bytearray)) else open(path, "rb")) as fh:
        elf = ELFFile(fh)
        for sec in elf.iter_sections():
            if isinstance(sec, DynamicSection):
                libs |= {t.needed for t in sec.iter_tags() if t.entry.d_tag == "DT_NEEDED"}
            elif isinstance(sec, GNUVerNeedSection):
                versions |= {aux.name for _, auxes in sec.iter_versions() for aux in auxes}
        dynsym = elf.get_section_by_name(".dynsym")
        for sym in dynsym.iter_symbols() if dynsym else ():
            if (sym.name and sym["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK") and sym["st_shndx"] != "SHN_UNDEF"
                    and sym["st_other"]["visibility"] == "STV_DEFAULT"):
                exports.add(sym.name)
    return Linkage("ELF", exports, libs, versions)


def glibc_max(versions: set) -> Optional[tuple]:
    """The newest GLIBC_x.y[.z] among symbol versions, as a tuple (None: no glibc version)."""
    glibc = [tuple(int(n) for n in v.split("_", 1)[1].split(".")) for v in versions
             if v.startswith("GLIBC_") and v[6:7].isdigit()]
    return max(glibc) if glibc else None


def pe_linkage(path: Path) -> Linkage:
    """The export table and the imported DLLs of a PE DLL (binutils' objdump -p)."""
    text = subprocess.run(["objdump", "-p", str(path)], capture_output=True, text=True, check=True).stdout
    exports, libs, in_exports = set(), set(), False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("DLL Name:"):
            libs.add(s.split(":", 1)[1].strip())
        if s.startswith("[Ordinal/Name Pointer] Table"):
            in_exports = True
            continue
        if in_exports:
            if not s.startswith("["):
                in_exports = False
                continue
            exports.add(s.split()[-1])
    return Linkage("PE", exports, libs)


def macho_linkage(data: bytes) -> list[Linkage]:
    """Per slice of a (universal) Mach-O: exported symbols (external, defined in a section; without
    the leading '_') and the LC_LOAD_DYLIB libraries."""
    import struct as st

    slices = []
    if data[:4] == b"\xca\xfe\xba\xbe":
        n = st.unpack(">I", data[4:8])[0]
        for i in range(n):
            _, _, off, size, _ = st.unpack(">iiIII", data[8 + 20 * i:28 + 20 * i])
            slices.append(data[off:off + size])
    else:
        slices.append(data)
    archs = {0x01000007: "x86_64", 0x0100000C: "arm64"}
    out = []
    for sl in slices:
        magic, cputype, _, _, ncmds, _, _, _ = st.unpack("<IiiIIIII", sl[:32])
        if magic != 0xFEEDFACF:
            raise ValueError("not a 64-bit Mach-O slice")
        exports, libs, off = set(), set(), 32
        for _ in range(ncmds):
            cmd, size = st.unpack("<II", sl[off:off + 8])
            if cmd in (0xC, 0x80000018):  # LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB
                name_off = st.unpack("<I", sl[off + 8:off + 12])[0]
                libs.add(sl[off + name_off:off + size].split(b"\0")[0].decode())
            elif cmd == 0x2:  # LC_SYMTAB
                symoff, nsyms, stroff, _ = st.unpack("<IIII", sl[off + 8:off + 24])
                for k in range(nsyms):
                    strx, ntype, _, _, _ = st.unpack("<IBBHQ", sl[symoff + 16 * k:symoff + 16 * k + 16])
                    if ntype & 0x01 and (ntype & 0x0E) == 0x0E:  # N_EXT and N_SECT
                        name = sl[stroff + strx:].split(b"\0")[0].decode()
                        exports.add(name[1:] if name.startswith("_") else name)
            off += size
        out.append(Linkage(f"Mach-O {archs.get(cputype, hex(cputype))}", exports, libs))
    return out
