"""Extracted FMUs and their parsed model descriptions kept between processes.

Extracting an FMU, reading its ``modelDescription.xml`` and validating it against the FMI schema
(fmpy's ``read_model_description(validate=True)`` builds the XML schema each time) and, at the end,
removing the extracted files were most of a short run's load and close (docs/cosim.md, "Every
engine side by side").  An FMU's content decides all three, so :func:`entry` keeps them in a user
cache folder, one entry per FMU content:

- the key is the SHA-256 of the FMU file's bytes, with this platform's binary folders (only those
  are extracted), fmpy's version (the pickled model description is fmpy's object) and
  :data:`FORMAT`: a changed FMU is a new entry, never a stale one;
- an entry is a folder ``<root>/<key>/`` holding the FMU extracted as :func:`fmpy.extract` does
  (this platform's binaries only) and ``.entry.pickle``: the model description, the schema
  validation's complaint (None if valid) and the size of every extracted file.  It is built in a
  temporary folder beside it and renamed into place (atomic): another process sees a whole entry
  or none, and of two processes building it at once one rename wins and the other uses the
  winner's entry;
- an entry that does not read back -- its pickle unreadable, a file missing or of another size --
  is moved aside, removed and built again (a file changed in place at its size is not noticed);
- an entry is every later run's folder of that FMU: what an FMU writes into its own folder stays
  (a pythonfmu FMU's ``__pycache__`` in ``resources/``: files the check does not list).

The same folder remembers which XML documents passed their schema validation (:func:`validated`:
an SSD or parameter set validated once is not validated again; its other checks still run).

The root: ``$BILATERAL_FMU_CACHE`` (``off`` turns the cache off), else ``$XDG_CACHE_HOME`` (if an
absolute path), else ``~/.cache``, then ``bilateral/fmu``.  It is made private (0700) and used only
if it belongs to this user (a pickle is loaded from it) and its path is plain enough for every FMU's
resource URI (:func:`bilateral.cosim.outputs._plain`); otherwise the FMUs are extracted per run as
before.  Nothing is ever evicted: the folder may be removed whenever no run is using it.
"""

from __future__ import annotations

import copyreg
import hashlib
import os
import pickle
import shutil
import tempfile
import time
from collections import deque
from itertools import repeat
from pathlib import Path
from typing import Callable, Optional

#: the entry's layout; a new value makes new entries
FORMAT = "bilateral-fmu-cache/2"
ENV = "BILATERAL_FMU_CACHE"
OFF = ("off", "0", "no", "false", "none")
META = ".entry.pickle"
_STALE_S = 3600.0  # a temporary folder this old is a killed builder's


class Entry:
    """A cache entry: ``unzipdir`` (the extracted FMU), ``model_description`` (fmpy's, a fresh
    copy for each load) and ``invalid`` (the schema validation's complaint, or None)."""

    def __init__(self, unzipdir: str, model_description, invalid: Optional[str]):
        self.unzipdir, self.model_description, self.invalid = unzipdir, model_description, invalid


def root() -> Optional[Path]:
    """The cache folder (made if missing), or None when the cache is off or cannot be used."""
    env = os.environ.get(ENV)
    if env is not None and env.strip().lower() in OFF:
        return None
    if env:
        path = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME", "")
        if not os.path.isabs(base):
            base = os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "bilateral" / "fmu"
    if path in _USABLE and path.is_dir():  # checked before in this process
        return path
    from .outputs import _plain

    if not _plain(str(path)):  # (before anything is made there)
        return None
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = path.stat()
        if hasattr(os, "getuid") and st.st_uid != os.getuid():
            return None
        if not os.access(path, os.W_OK | os.X_OK):
            return None
    except OSError:
        return None
    _USABLE.add(path)
    return path


_USABLE: set = set()


def key(data: bytes, platforms: tuple) -> str:
    """The entry name for an FMU whose file is ``data``."""
    import fmpy

    h = hashlib.sha256()
    for part in (FORMAT, fmpy.__version__, *platforms):
        h.update(part.encode("utf-8") + b"\0")
    h.update(hashlib.sha256(data).digest())
    return h.hexdigest()


class _Pickler(pickle.Pickler):
    """fmpy's model description objects (attrs classes) pickled as a tuple of their fields' values,
    set back by :func:`_set_fields` in one C loop: attrs' own ``__setstate__`` takes a Python loop
    per object, twice the time for a controller's 400 variables."""

    def reducer_override(self, obj):
        cls = type(obj)
        if isinstance(cls, type) and _has_fields(cls):
            return copyreg.__newobj__, (cls,), tuple(getattr(obj, n) for n in _fields(cls)), None, None, _set_fields
        return NotImplemented


_FIELDS: dict = {}


def _has_fields(cls) -> bool:
    import attr

    return attr.has(cls)


def _fields(cls) -> tuple:
    names = _FIELDS.get(cls)
    if names is None:
        import attr

        names = _FIELDS[cls] = tuple(a.name for a in attr.fields(cls))
    return names


def _set_fields(obj, values: tuple) -> None:
    """The unpickling of a :class:`_Pickler` object: its fields set as attrs' ``__setstate__`` does."""
    deque(map(object.__setattr__, repeat(obj), _fields(type(obj)), values), 0)


def _read(folder: Path) -> Optional[Entry]:
    """The entry in ``folder`` if it is whole (its pickle loads, every file has its size), else None."""
    try:
        with open(folder / META, "rb") as fh:
            meta = pickle.load(fh)
        if meta.get("format") != FORMAT:
            return None
        for rel, size in meta["files"]:
            if os.stat(folder / rel).st_size != size:
                return None
        return Entry(str(folder), meta["model_description"], meta["invalid"])
    except Exception:  # missing, truncated, another layout: not an entry
        return None


def _files(folder: Path) -> list:
    out = []
    for dirpath, _dirs, names in os.walk(folder):
        for n in names:
            p = Path(dirpath, n)
            out.append((p.relative_to(folder).as_posix(), p.stat().st_size))
    return sorted(out)


def _clean_stale(base: Path) -> None:
    """Remove what killed builders left (temporary and set-aside folders older than an hour)."""
    now = time.time()
    try:
        names = [n for n in os.listdir(base) if n.startswith(".")]
    except OSError:
        return
    for n in names:
        p = base / n
        try:
            if p.is_dir() and now - p.stat().st_mtime > _STALE_S:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            pass


def entry(data: bytes, platforms: tuple, extract: Callable[[str], str],
          describe: Callable[[str], tuple]) -> Optional[Entry]:
    """The cache entry of the FMU whose file is ``data``, built if missing; None if the cache is off.

    ``extract(folder)`` unpacks the FMU into ``folder``; ``describe(unzipdir)`` returns
    ``(model description, complaint or None)``.  Their exceptions pass through (nothing is cached);
    an entry that cannot be written (a full disk, a model description that does not pickle) gives
    None too.
    """
    base = root()
    if base is None:
        return None
    name = key(data, platforms)
    final = base / name
    found = _read(final)
    if found is not None:
        return found
    if final.exists():  # a broken entry: set aside (atomic), then removed
        aside = Path(tempfile.mkdtemp(prefix=f".broken-{name[:16]}-", dir=base))
        try:
            os.rename(final, aside / "entry")
        except OSError:
            pass  # another process moved it first
        shutil.rmtree(aside, ignore_errors=True)
    _clean_stale(base)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{name[:16]}-", dir=base))
    except OSError:
        return None
    try:
        unzipdir = tmp / "entry"
        extract(str(unzipdir))
        md, invalid = describe(str(unzipdir))
        try:
            meta = {"format": FORMAT, "files": _files(unzipdir), "model_description": md, "invalid": invalid}
            with open(unzipdir / META, "wb") as fh:
                _Pickler(fh, protocol=pickle.HIGHEST_PROTOCOL).dump(meta)
        except Exception:  # (OSError, PicklingError, ...): the run goes on uncached
            return None
        try:
            os.rename(unzipdir, final)
        except OSError:  # another process's entry is in place: use it
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    found = _read(final)
    if found is None:  # (lost a race against a broken entry, a read-only cache...): uncached
        return None
    return found


def validated(data: bytes, schema: str, validate: Callable[[], None]) -> None:
    """``validate()`` (raising if the document ``data`` does not pass ``schema``) unless these bytes
    passed that schema before: a marker file ``<root>/xml-valid/<digest>`` says so."""
    base = root()
    if base is None:
        validate()
        return
    from lxml import etree
    import fmpy

    h = hashlib.sha256()
    for part in (FORMAT, fmpy.__version__, ".".join(map(str, etree.LXML_VERSION)), schema):
        h.update(part.encode("utf-8") + b"\0")
    h.update(hashlib.sha256(data).digest())
    marker = base / "xml-valid" / h.hexdigest()
    if marker.is_file():
        return
    validate()
    try:
        marker.parent.mkdir(mode=0o700, exist_ok=True)
        marker.touch()
    except OSError:
        pass
