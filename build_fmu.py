#!/usr/bin/env python3
"""Build every bilateral FMU into dist/ in one command, reproducibly.

    python build_fmu.py [--out dist/] [--only MotorPlant ...]

For each entry of ``FMUS``:

1. import the face script (each has a unique module name) and take its
   FmuFace subclass: the variable declaration, model name and flags;
2. run the face's ``build_hook`` (build-time work, e.g. parameter start values
   from the committed designs, docs/designs.md: the build synthesises nothing) and write resources/bilateral_fmu_build.json (start-value
   overrides, digest of the bundled sources);
3. build with pythonfmu's FmuBuilder, bundling src/bilateral (-> resources/bilateral);
4. complete modelDescription.xml from the declaration
   (bilateral.fmi.modeldesc.complete) and rewrite the archive
   deterministically: sorted entries, fixed dates and permissions, no
   __pycache__, a GUID derived from a hash of the FMU's contents, no timestamp.

The same sources give byte-identical .fmu files.  Adding an FMU (the
controller) is one more entry in ``FMUS``.  Then dist/bilateral.ssp packs
the SSDs, ssp/parameters/*.ssv and the FMUs (resources/).

The native C edition (bilateral.fmi.native, docs/native.md) is built beside
it from the same declarations and build-time start values into dist/native/:
``--native-platforms linux64 aarch64-linux win64 darwin64`` (the default; all
built with the ziglang package's clang, the Linux ones against glibc 2.17), or
``--native-platforms`` with nothing to skip it.

The FMI 3.0 edition of the same native models goes to dist/fmi3/ (bilateral.fmi.native_fmi3,
docs/fmi3.md), dist/bilateral-native.ssp and dist/bilateral-fmi3.ssp are the SSPs with the native FMI 2.0
and FMI 3.0 FMUs, and
dist/BilateralLoop.fmu is the whole loop as one FMU (bilateral.fmi.loop) from the native FMUs
(``LOOP_FMUS``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import inspect
import io
import json
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "src"
PACKAGE = SRC / "bilateral"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

import bilateral.fmi.boot  # noqa: E402
from bilateral.fmi.bundle import package_digest, package_files  # noqa: E402

#: the scripts' bootstrap, bundled as resources/bilateral_fmu_boot.py (see bilateral/fmi/boot.py)
BOOT = Path(bilateral.fmi.boot.__file__)
sys.modules.setdefault("bilateral_fmu_boot", bilateral.fmi.boot)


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

#: fixed zip metadata: the DOS epoch, unix permissions
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
NAMESPACE = uuid.UUID("6f1c1d8e-5b1a-4c43-9a57-2f0d3c8e4b11")


def load_face(script: Path):
    """Import a face script by its own (unique) module name; return its face class."""
    from bilateral.fmi.face import FmuFace

    name = script.stem
    module = sys.modules.get(name)
    if module is None or Path(getattr(module, "__file__", "")).resolve() != script.resolve():
        spec = importlib.util.spec_from_file_location(name, script)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    faces = [
        obj for obj in vars(module).values()
        if inspect.isclass(obj) and issubclass(obj, FmuFace) and obj is not FmuFace
        and obj.__module__ == module.__name__
    ]
    if len(faces) != 1:
        raise SystemExit(f"{script}: expected exactly one FmuFace subclass, found {faces}")
    return faces[0]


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


def _zip_bytes(entries: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix, so external_attr holds the mode
            mode = 0o755 if name.startswith("binaries/") else 0o644
            info.external_attr = (0o100000 | mode) << 16
            zf.writestr(info, entries[name], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
    return buf.getvalue()


_HOOKS: dict = {}  # script -> the build hook's products (run once per process: the H-inf design is slow)


def build_products(script: Path) -> tuple:
    """(face, start values, resource files) of a face script: its build_hook, checked."""
    script = Path(script).resolve()
    face = load_face(script)
    name = face.model_name or face.__name__
    if script not in _HOOKS:
        products = face.build_hook({"root": ROOT, "script": script, "model_name": name}) or {}
        start = dict(products.get("start", {}))
        for key, value in start.items():  # refuse a bad build-time start value here, not at run time
            reason = face.variables[key].check_value(value)
            if reason:
                raise SystemExit(f"{name}: build hook start value {key} = {value!r}: {reason}")
        _HOOKS[script] = (start, dict(products.get("files", {})))
    start, files = _HOOKS[script]
    return face, dict(start), dict(files)


def build_one(spec: FmuSpec, out: Path, verbose: bool = True) -> Path:
    import bilateral
    import pythonfmu
    from pythonfmu.builder import FmuBuilder

    from bilateral.fmi.modeldesc import complete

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
    h = hashlib.sha256()
    for fname in sorted(entries):
        h.update(fname.encode() + b"\0" + hashlib.sha256(entries[fname]).digest())
    guid = "{" + str(uuid.uuid5(NAMESPACE, h.hexdigest())) + "}"
    entries["modelDescription.xml"] = md(guid)

    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{name}.fmu"
    target.write_bytes(_zip_bytes(entries))
    if verbose:
        print(f"built {target.relative_to(ROOT) if target.is_relative_to(ROOT) else target}  guid {guid}")
    return target


NATIVE_PLATFORMS = ("linux64", "aarch64-linux", "win64", "darwin64")


def build_native(name: str, out: Path, platforms=NATIVE_PLATFORMS, verbose: bool = True) -> Path:
    """out/<name>.fmu, the native C edition of model ``name`` (bilateral.fmi.native)."""
    import bilateral
    from bilateral.fmi import native

    model = native.models()[name]
    if model.script:
        face, start, _ = build_products(ROOT / model.script)
    else:
        face, start = model.declaration, {}
    return native.build_fmu(model, face, start, Path(out), platforms=platforms, version=bilateral.__version__,
                            verbose=verbose)


#: the FMUs dist/BilateralLoop.fmu embeds, relative to --out: the native edition, so the loop needs no Python
LOOP_FMUS = "native"


def build_loop_fmu(out: Path, fmu_dir=None, verbose: bool = True, platforms=NATIVE_PLATFORMS) -> Path:
    """dist/BilateralLoop.fmu and dist/BilateralLoop/<set>.txt (bilateral.fmi.loop): the native models of
    the FMUs in ``fmu_dir`` (their sources, checked) in the generic system engine, for ``platforms``."""
    import bilateral
    from bilateral.fmi.loop import build_loop

    return build_loop(Path(out) / LOOP_FMUS if fmu_dir is None else Path(fmu_dir), out, build_products,
                      platforms=tuple(platforms), version=bilateral.__version__, verbose=verbose)


def build_all(out: Path, only=None, verbose: bool = True, loop: bool = True,
              native_platforms=NATIVE_PLATFORMS) -> list[Path]:
    """Build into ``out``.  Every design comes from the committed data (docs/designs.md): a design that is
    not committed stops the build (:class:`bilateral.designs.DesignMissing`) instead of being synthesised
    with whatever BLAS kernel this machine runs."""
    from bilateral import designs

    with designs.committed_only():
        return _build_all(out, only, verbose, loop, native_platforms)


def _build_all(out: Path, only, verbose: bool, loop: bool, native_platforms) -> list[Path]:
    from bilateral.fmi import native

    result = []
    for spec in FMUS:
        if only:
            face = load_face((ROOT / spec.script).resolve())
            if (face.model_name or face.__name__) not in only:
                continue
        result.append(build_one(spec, out, verbose))
    if native_platforms:
        for name, model in native.models().items():
            if model.script and (not only or name in only):
                result.append(build_native(name, Path(out) / "native", native_platforms, verbose))
        # the FMI 3.0 edition of the same native models into <out>/fmi3/ (docs/fmi3.md)
        from bilateral.fmi import native_fmi3

        result += native_fmi3.build_all(Path(out) / "fmi3", build_products, fmi2_platforms=native_platforms,
                                        only=only, verbose=verbose)
    if not only:
        result.append(build_ssp(out, verbose))
        native_built = bool(native_platforms) and all(
            (Path(out) / "native" / f"{m}.fmu").is_file()
            for m in ("MotorPlant", "TransportDelay", "SignalSource", "BilateralController"))
        if native_built:
            result.append(build_native_ssp(out, verbose))
            result.append(build_native_ssp(out, verbose, edition="fmi3"))
        if loop and native_built:
            result.append(build_loop_fmu(out, verbose=verbose, platforms=native_platforms))
        from bilateral.fmi.crosscheck import write as write_cross_check

        written = write_cross_check(out)
        if verbose:
            print(f"wrote {len(written)} cross-check files (<Model>_in.csv, _ref.csv, _ref.opt) into {out}")
    return result


def build_native_ssp(out: Path, verbose: bool = True, edition: str = "native") -> Path:
    """dist/bilateral-native.ssp: the same SSD and parameter sets with the native FMUs of dist/native/;
    ``edition="fmi3"``: dist/bilateral-fmi3.ssp with the FMI 3.0 FMUs of dist/fmi3/ (docs/fmi3.md)."""
    from bilateral.project import write_archive

    path = write_archive(Path(out) / edition, name=f"bilateral-{edition}.ssp")
    target = Path(out) / path.name
    path.replace(target)
    if verbose:
        print(f"built {target}")
    return target


def build_ssp(out: Path, verbose: bool = True) -> Path:
    """dist/bilateral.ssp: ssp/SystemStructure.ssd, ssp/parameters/*.ssv and the FMUs (reproducible)."""
    from bilateral.project import write_archive

    path = write_archive(out)
    if verbose:
        print(f"built {path}")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "dist"), help="output folder (default: dist/)")
    ap.add_argument("--only", nargs="*", help="model names to build (default: all)")
    ap.add_argument("--no-loop", action="store_true", help="skip dist/BilateralLoop.fmu")
    ap.add_argument("--loop-from", help=f"build only dist/BilateralLoop.fmu, from the FMUs in this folder "
                                        f"(default when building all: --out/{LOOP_FMUS})")
    ap.add_argument("--native-platforms", nargs="*", default=list(NATIVE_PLATFORMS),
                    help="platforms of the native C edition in <out>/native/ (default: %(default)s; none: skip; "
                         "the loop FMU needs the native edition)")
    ap.add_argument("-q", "--quiet", action="store_true")
    args = ap.parse_args(argv)
    from bilateral import designs

    with designs.committed_only():  # the build synthesises nothing (docs/designs.md)
        return _main(args)


def _main(args) -> int:
    if args.loop_from:
        from bilateral.fmi.crosscheck import write as write_cross_check

        build_loop_fmu(Path(args.out).resolve(), Path(args.loop_from).resolve(), verbose=not args.quiet,
                       platforms=args.native_platforms or ("linux64",))
        write_cross_check(Path(args.out).resolve(), ["BilateralLoop"])
        return 0
    build_all(Path(args.out).resolve(), args.only, verbose=not args.quiet, loop=not args.no_loop,
              native_platforms=args.native_platforms)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
