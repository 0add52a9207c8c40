"""What a pythonfmu face script declares for the build: its face class and build-time products.

The face scripts (``plants/*.py``, ``fmu_src/*.py``) hold each FMU's declaration (the face class's
variables, model name and flags) and its ``build_hook`` (build-time work, e.g. parameter start
values from the committed designs, docs/designs.md).  Every edition reads them here:
:func:`build_products` gives ``(face, start values, resource files)``, the hook run once per
process (the H-infinity design is slow) and its start values checked against the declaration.

The scripts are not modules of a package (pythonfmu imports a script by its file's name, so
each name is unique): :func:`load_face` imports one by that name from its path.
"""

from __future__ import annotations

import importlib.util
import inspect
import sys
from pathlib import Path

import bilateral.fmi.boot

from . import ROOT

# a face script starts with ``import bilateral_fmu_boot`` (in an FMU the bundled copy of bilateral/fmi/boot.py);
# at build time it is this package's own, so the script runs as it does in an FMU
sys.modules.setdefault("bilateral_fmu_boot", bilateral.fmi.boot)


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
