"""Everything ``python build_fmu.py`` builds into dist/, in one call (:func:`build_all`).

- ``<out>/<Model>.fmu``: the Python edition (:mod:`bilateral.build.python_edition`);
- ``<out>/native/``: the native C edition, FMI 2.0 (:mod:`bilateral.build.fmi2`, docs/native.md),
  from the same declarations and build-time start values, for :data:`NATIVE_PLATFORMS` (all built
  with the ziglang package's clang, the Linux ones against glibc 2.17; none: skipped);
- ``<out>/fmi3/``: the FMI 3.0 edition of the same native models (:mod:`bilateral.build.fmi3`,
  docs/fmi3.md);
- ``<out>/bilateral.ssp``, ``bilateral-native.ssp``, ``bilateral-fmi3.ssp``: the SSD and parameter
  sets with each edition's FMUs (:func:`bilateral.project.write_archive`);
- ``<out>/BilateralLoop.fmu``: the whole loop as one FMU (:mod:`bilateral.build.loop`) from the
  native FMUs (:data:`LOOP_FMUS`);
- the FMI cross-check files next to the FMUs (:mod:`bilateral.build.crosscheck`).
"""

from __future__ import annotations

from pathlib import Path

from .toolchain import TARGETS

NATIVE_PLATFORMS = tuple(TARGETS)  # linux64, aarch64-linux, win64, darwin64
#: the FMUs dist/BilateralLoop.fmu embeds, relative to --out: the native edition, so the loop needs no Python
LOOP_FMUS = "native"


def build_loop_fmu(out: Path, fmu_dir=None, verbose: bool = True, platforms=NATIVE_PLATFORMS) -> Path:
    """dist/BilateralLoop.fmu and dist/BilateralLoop/<set>.txt (:mod:`bilateral.build.loop`): the native
    models of the FMUs in ``fmu_dir`` (default: ``out/``:data:`LOOP_FMUS`; their sources, checked) in the
    generic system engine, for ``platforms``."""
    import bilateral

    from .loop import build_loop

    return build_loop(Path(out) / LOOP_FMUS if fmu_dir is None else Path(fmu_dir), out,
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
    from . import ROOT, fmi3
    from .crosscheck import write as write_cross_check
    from .fmi2 import build_native
    from .models import models
    from .products import load_face
    from .python_edition import FMUS, build_one

    result = []
    for spec in FMUS:
        if only:
            face = load_face((ROOT / spec.script).resolve())
            if (face.model_name or face.__name__) not in only:
                continue
        result.append(build_one(spec, out, verbose))
    if native_platforms:
        for name, model in models().items():
            if model.script and (not only or name in only):
                result.append(build_native(name, Path(out) / "native", native_platforms, verbose))
        # the FMI 3.0 edition of the same native models into <out>/fmi3/ (docs/fmi3.md)
        result += fmi3.build_all(Path(out) / "fmi3", fmi2_platforms=native_platforms, only=only, verbose=verbose)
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


def build_loop_only(out: Path, fmu_dir: Path, verbose: bool = True, platforms=("linux64",)) -> Path:
    """``out/BilateralLoop.fmu`` alone from the native FMUs in ``fmu_dir``, and its cross-check files."""
    from .crosscheck import write as write_cross_check

    target = build_loop_fmu(out, fmu_dir, verbose=verbose, platforms=platforms)
    write_cross_check(Path(out), ["BilateralLoop"])
    return target
