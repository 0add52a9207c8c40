"""The project's native models: what each native FMU is made of, and its sources.

A :class:`NativeModel` is a face in C (``native/faces/<Model>.c``), the model's algorithm in C
(``native/models/...``) and its declaration: a pythonfmu face script's face class (the declared
variables and the build-time start values, :func:`bilateral.build.products.build_products`) or a
face-like object.  :func:`models` lists them; :func:`source_files` gathers a model's ``sources/``
(the neutral core and its FMI 2.0 face, :data:`LAYER`, the face, the algorithm, the FMI headers and the
generated ``<Model>_ranges.h``).  See docs/native.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

from bilateral.fmi.variables import Var, declare

from . import ROOT, controller_config
from .cgen import designs_table, ranges_header, variables_header

NATIVE = ROOT / "native"
#: the neutral co-simulation core, its FMI 2.0 face, and what they share with the algorithms (bl_repr:
#: Python's repr of a float; bl_strict_fp.h: no FMA contraction; bl_math: the elementary functions, the
#: same bits on every platform, docs/fpmath.md), which live with the plants' algorithms
LAYER = (NATIVE / "core" / "bl_core.c", NATIVE / "core" / "bl_core.h", NATIVE / "fmi2" / "bl_fmi2.c",
         NATIVE / "include" / "bl_model.h",
         *(NATIVE / "models" / "plants" / n for n in ("bl_repr.c", "bl_repr.h", "bl_range.h", "bl_strict_fp.h",
                                                      "bl_math.c", "bl_math.h", "bl_fnv1a.h")))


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
    #: checks, generated into <Model>_ranges.h (:func:`bilateral.build.cgen.ranges_header`)
    ranges: Optional[Callable] = None
    #: () -> C text appended to <Model>_ranges.h: further checks declared in Python (the controller's
    #: design fingerprints, :func:`bilateral.build.cgen.designs_table`)
    ranges_extra: Optional[Callable] = None
    #: () -> {file name: C text}: further generated headers of the algorithm (the controller's config struct,
    #: :mod:`bilateral.build.controller_config`)
    headers: Optional[Callable] = None

    def variables_header(self, face, start: Mapping[str, Any], guid: str, symbol: Optional[str] = None) -> str:
        """``<Model>_variables.h`` as its FMU's build writes it (``symbol``: see
        :func:`bilateral.build.cgen.variables_header`)."""
        extra = self.header_extra(face) if self.header_extra else ()
        step = getattr(getattr(face, "default_experiment", None), "step_size", None)
        return variables_header(self.name, face.variables, start, guid, extra, step, symbol)

    def ranges_header(self) -> str:
        """``<Model>_ranges.h``: :func:`bilateral.build.cgen.ranges_header` and the model's ``ranges_extra``."""
        text = ranges_header(self.name, self.ranges())
        if self.ranges_extra:
            text = text.replace("\n#endif\n", "\n" + self.ranges_extra() + "\n#endif\n")
        return text

    def generated_headers(self) -> dict[str, str]:
        """``{file name: text}``: the headers generated for the algorithm (``<Model>_ranges.h``, ``headers``)."""
        out = {f"{self.name}_ranges.h": self.ranges_header()} if self.ranges else {}
        return {**out, **(self.headers() if self.headers else {})}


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
    3 adaptive only), from the declared variables (:func:`bilateral.fmi.controller.declarations.paper_only`,
    ``robust_only``, ``adaptive_only``: what the face's PAPER_ONLY / ROBUST_ONLY / ADAPTIVE_ONLY are)."""
    from bilateral.fmi.controller.declarations import adaptive_only, paper_only, robust_only

    paper, robust, adaptive = (set(f(face.variables)) for f in (paper_only, robust_only, adaptive_only))
    of = [1 if v.name in paper else 2 if v.name in robust else 3 if v.name in adaptive else 0 for v in face.variables]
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
                    headers=controller_config.controller_headers),
        NativeModel("MotorPlant", faces / "MotorPlant.c", _files(plants, "motor_plant", "noise"),
                    script="plants/bilateral_motor_plant.py", ranges=_motor_ranges),
        NativeModel("TransportDelay", faces / "TransportDelay.c", _files(plants, "transport_delay"),
                    script="plants/bilateral_transport_delay.py"),
        NativeModel("SignalSource", faces / "SignalSource.c", _files(plants, "signal_source"),
                    script="plants/bilateral_signal_source.py", ranges=_signal_ranges),
    ]
    return {m.name: m for m in table if m.face.is_file() and all(Path(a).exists() for a in m.algorithm)}


def _controller_ranges() -> dict:
    from bilateral.fmi.controller.declarations import range_groups

    return range_groups()


def _controller_designs() -> str:
    from bilateral.fmi.controller.fingerprints import DESIGN_BLOCKS

    return designs_table(DESIGN_BLOCKS) + controller_config.controller_fields_table()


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
    out.update((n, text.encode()) for n, text in model.generated_headers().items())
    return out


def write_ranges_headers(folder: Path) -> Path:
    """Every native model's generated algorithm headers (``NativeModel.generated_headers``) into ``folder``
    (for compiling an algorithm on its own, e.g. in the tests); returns ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for m in models().values():
        for n, text in m.generated_headers().items():
            (folder / n).write_text(text)
    return folder

