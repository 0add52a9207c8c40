"""The Python edition's FMUs: pythonfmu's FmuBuilder over a face script, made reproducible.

For each entry of :data:`FMUS`, :func:`build_one`

1. takes the face script's face class and build-time products
   (:func:`bilateral.build.products.build_products`) and writes resources/bilateral_fmu_build.json
   (start-value overrides, digest of the bundled sources, :mod:`bilateral.fmi.bundle`);
2. builds with pythonfmu's FmuBuilder, bundling src/bilateral (-> resources/bilateral) and the
   bootstrap (bilateral/fmi/boot.py -> resources/bilateral_fmu_boot.py);
3. completes modelDescription.xml from the declaration (:func:`bilateral.build.modeldesc.complete`)
   and rewrites the archive deterministically (:func:`bilateral.build.package.zip_entries`): no
   __pycache__, a GUID derived from a hash of the FMU's contents, no timestamp.

The same sources give byte-identical .fmu files.  Adding an FMU is one more entry in :data:`FMUS`.
See docs/fmi.md.
"""

from __future__ import annotations

import json
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import bilateral.fmi.boot
from bilateral.fmi.bundle import package_digest, package_files

from . import ROOT
from .package import digest_token, write_fmu
from .products import build_products

PACKAGE = ROOT / "src" / "bilateral"
#: the scripts' bootstrap, bundled as resources/bilateral_fmu_boot.py (see bilateral/fmi/boot.py)
BOOT = Path(bilateral.fmi.boot.__file__)
#: the namespace of the GUIDs (uuid5 of a hash of the FMU's contents)
NAMESPACE = uuid.UUID("6f1c1d8e-5b1a-4c43-9a57-2f0d3c8e4b11")


@dataclass(frozen=True)
class FmuSpec:
    """One FMU to build: its face script (file name = unique module name)."""

    script: str
    #: extra files/folders (relative to the repo) copied into resources/
    extra: tuple = field(default_factory=tuple)


FMUS = [
    FmuSpec("plants/bilateral_motor_plant.py"),
    FmuSpec("plants/bilateral_transport_delay.py"),
    FmuSpec("plants/bilateral_signal_source.py"),
    FmuSpec("fmu_src/bilateral_controller.py"),
]


def cosim_flags(face) -> dict:
    """The CoSimulation capability flags, derived from the face (and true)."""
    variable = not (face.constant_step or face.fixed_step_parameter)
    return {
        "canHandleVariableCommunicationStepSize": variable,
        "canGetAndSetFMUstate": True,  # the face saves the whole state (see FmuFace)
        "canSerializeFMUstate": True,
        "canBeInstantiatedOnlyOncePerProcess": False,
        "canInterpolateInputs": False,
        "needsExecutionTool": True,  # needs a Python interpreter with numpy in the host
    }


def build_one(spec: FmuSpec, out: Path, verbose: bool = True) -> Path:
    """``out/<Model>.fmu``, the Python edition's FMU of ``spec`` (byte-reproducible)."""
    import bilateral
    import pythonfmu
    from pythonfmu.builder import FmuBuilder

    from .modeldesc import complete

    script = (ROOT / spec.script).resolve()
    face, start, files = build_products(script)
    name = face.model_name or face.__name__

    with tempfile.TemporaryDirectory(prefix="bilateral_fmu_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        stage.mkdir()
        info = {
            "model_name": name,
            "bundle_digest": package_digest(PACKAGE),
            "start": start,
        }
        (stage / "bilateral_fmu_build.json").write_text(
            json.dumps(info, sort_keys=True, indent=1) + "\n", encoding="utf-8")
        (stage / "bilateral_fmu_boot.py").write_bytes(BOOT.read_bytes())
        extra_paths = [stage / "bilateral_fmu_build.json", stage / "bilateral_fmu_boot.py"]
        for rel, data in files.items():
            p = stage / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
            if p.parent == stage:
                extra_paths.append(p)
        for top in {Path(rel).parts[0] for rel in files if len(Path(rel).parts) > 1}:
            extra_paths.append(stage / top)
        extra_paths += [(ROOT / e).resolve() for e in spec.extra]
        built = FmuBuilder.build_FMU(
            script,
            dest=tmp / f"{name}.fmu",
            project_files=[PACKAGE, *extra_paths],
            **cosim_flags(face),
        )
        with zipfile.ZipFile(built) as zf:
            raw = {i.filename: zf.read(i) for i in zf.infolist() if not i.is_dir()}

    # keep only what the FMU needs; the bundled package exactly as bundle.package_files lists it
    bundled = {f"resources/bilateral/{rel}" for rel, _ in package_files(PACKAGE)}
    entries = {}
    for fname, data in raw.items():
        parts = Path(fname).parts
        if "__pycache__" in parts or fname.endswith(".pyc"):
            continue
        if fname.startswith("resources/bilateral/") and fname not in bundled:
            continue
        entries[fname] = data
    missing = bundled - set(entries)
    if missing:
        raise SystemExit(f"{name}: bundled files missing from the FMU: {sorted(missing)[:5]}")

    tool = f"bilateral build_fmu.py (PythonFMU {pythonfmu.__version__})"

    def md(guid: str) -> bytes:
        return complete(
            raw["modelDescription.xml"], face.variables, guid=guid, start=start,
            cosim_flags=cosim_flags(face), generation_tool=tool, version=bilateral.__version__,
        )

    # GUID = hash of every entry, with the GUID itself blanked
    entries["modelDescription.xml"] = md("")
    guid = digest_token(NAMESPACE, (), entries)
    entries["modelDescription.xml"] = md(guid)

    target = write_fmu(out, name, entries)
    if verbose:
        print(f"built {target.relative_to(ROOT) if target.is_relative_to(ROOT) else target}  guid {guid}")
    return target

