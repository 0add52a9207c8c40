"""Everything that makes the project's artefacts: the FMUs of every edition, their C, the archives.

- :mod:`bilateral.build.dist` -- :func:`~bilateral.build.dist.build_all`: everything
  ``python build_fmu.py`` builds into dist/ (the FMUs, the SSPs, the loop FMU, the cross-check files).
- :mod:`bilateral.build.products` -- a pythonfmu face script's face class (the declaration) and its
  build-time products (start values, resource files), for every edition.
- :mod:`bilateral.build.python_edition` -- the Python edition's FMUs (pythonfmu's FmuBuilder, made
  reproducible).
- :mod:`bilateral.build.modeldesc` -- modelDescription.xml completed from the declaration (units,
  min/max, descriptions, enumerations, ModelStructure), for both FMI 2.0 editions.
- :mod:`bilateral.build.models` -- the native models (face, algorithm, declaration) and their sources.
- :mod:`bilateral.build.cgen` -- the C headers and tables generated from the declarations.
- :mod:`bilateral.build.toolchain` -- the binaries' targets, zig's clang, the universal Mach-O.
- :mod:`bilateral.build.fmi2` -- the native FMI 2.0 FMUs (docs/native.md).
- :mod:`bilateral.build.fmi3` -- the native FMI 3.0 FMUs (docs/fmi3.md).
- :mod:`bilateral.build.loop` -- the closed loop as one FMU, from the SSP (docs/loop.md).
- :mod:`bilateral.build.package` -- the deterministic zip of every FMU.
- :mod:`bilateral.build.crosscheck` -- the FMI cross-check files next to the FMUs.
- :mod:`bilateral.build.docs` -- documentation tables generated from a built FMU.

The run-time layer the FMUs carry is :mod:`bilateral.fmi`; nothing there imports this package.
"""

from pathlib import Path

#: the checkout the artefacts are built from (its native/, plants/, fmu_src/, ssp/)
ROOT = Path(__file__).resolve().parents[3]
