"""The copy of the ``bilateral`` package bundled into each FMU's resources.

pythonfmu puts the FMU's ``resources/`` folder at the *front* of ``sys.path``
at every instantiation, but Python imports a package once per process: the
first ``bilateral`` imported (the host's, or the first FMU's bundled copy)
serves every later import.  The build records a digest of the bundled sources
so that an instance can tell whether the package it runs is the one it was
built with.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Iterator

#: files of the package that are bundled (and hashed); everything else is left out.  The C engine of
#: the compiled step loop (cosim/engine/*.c, .h) too: a process whose `bilateral` is an FMU's copy
#: compiles it from there (bilateral/fmi/boot.py)
BUNDLED_SUFFIXES = (".py", ".json", ".txt", ".csv", ".npz", ".npy", ".c", ".h")


def package_files(root: Path) -> Iterator[tuple[str, Path]]:
    """(posix relative path, path) of the bundled files under ``root``, sorted."""
    root = Path(root)
    found = []
    for path in root.rglob("*"):
        rel = path.relative_to(root)
        if not path.is_file() or "__pycache__" in rel.parts or any(p.startswith(".") for p in rel.parts):
            continue
        if path.suffix not in BUNDLED_SUFFIXES:
            continue
        found.append((rel.as_posix(), path))
    return iter(sorted(found))


def package_digest(root: Path) -> str:
    """sha256 over the bundled files' relative paths and bytes."""
    h = hashlib.sha256()
    for rel, path in package_files(root):
        data = path.read_bytes()
        h.update(rel.encode("utf-8") + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()
