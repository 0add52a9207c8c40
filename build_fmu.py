#!/usr/bin/env python3
"""Build every bilateral FMU into dist/ in one command, reproducibly.

    python build_fmu.py [--out dist/] [--only MotorPlant ...]

The command line of :func:`bilateral.build.dist.build_all` (the code is in src/bilateral/build/):

- dist/<Model>.fmu: the Python edition on pythonfmu (bilateral.build.python_edition, docs/fmi.md);
- dist/native/: the native C edition (bilateral.build.fmi2, docs/native.md), from the same
  declarations and build-time start values: ``--native-platforms linux64 aarch64-linux win64
  darwin64`` (the default; all built with the ziglang package's clang, the Linux ones against
  glibc 2.17), or ``--native-platforms`` with nothing to skip it;
- dist/fmi3/: the FMI 3.0 edition of the same native models (bilateral.build.fmi3, docs/fmi3.md);
- dist/bilateral.ssp, dist/bilateral-native.ssp and dist/bilateral-fmi3.ssp: the SSDs,
  ssp/parameters/*.ssv and each edition's FMUs;
- dist/BilateralLoop.fmu: the whole loop as one FMU (bilateral.build.loop) from the native FMUs;
- the FMI cross-check files next to the FMUs (bilateral.build.crosscheck).

The same sources give byte-identical files.  Every design comes from the committed data
(docs/designs.md): the build synthesises nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "src"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

from bilateral.build import dist  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "dist"), help="output folder (default: dist/)")
    ap.add_argument("--only", nargs="*", help="model names to build (default: all)")
    ap.add_argument("--no-loop", action="store_true", help="skip dist/BilateralLoop.fmu")
    ap.add_argument("--loop-from", help=f"build only dist/BilateralLoop.fmu, from the FMUs in this folder "
                                        f"(default when building all: --out/{dist.LOOP_FMUS})")
    ap.add_argument("--native-platforms", nargs="*", default=list(dist.NATIVE_PLATFORMS),
                    help="platforms of the native C edition in <out>/native/ (default: %(default)s; none: skip; "
                         "the loop FMU needs the native edition)")
    ap.add_argument("-q", "--quiet", action="store_true")
    args = ap.parse_args(argv)
    from bilateral import designs

    with designs.committed_only():  # the build synthesises nothing (docs/designs.md)
        if args.loop_from:
            dist.build_loop_only(Path(args.out).resolve(), Path(args.loop_from).resolve(), verbose=not args.quiet,
                                 platforms=args.native_platforms or ("linux64",))
        else:
            dist.build_all(Path(args.out).resolve(), args.only, verbose=not args.quiet, loop=not args.no_loop,
                           native_platforms=args.native_platforms)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
