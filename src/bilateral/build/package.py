"""The FMU archive of every edition: a zip whose bytes follow from its entries alone, and the FMU's
identity (GUID, instantiation token) from a digest of what it is made of."""

from __future__ import annotations

import hashlib
import io
import uuid
import zipfile
from pathlib import Path
from typing import Iterable, Mapping

#: fixed zip metadata: the DOS epoch (and unix permissions, :func:`zip_entries`)
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def zip_entries(entries: Mapping[str, bytes]) -> bytes:
    """The archive of ``{name: bytes}``: sorted entries, fixed dates, mode 0755 under ``binaries/``
    and 0644 elsewhere, deflated at level 9 -- the same entries give the same bytes."""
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


def digest_token(namespace: uuid.UUID, head: Iterable[bytes], files: Mapping[str, bytes]) -> str:
    """``{uuid5}`` of a SHA-256 over ``head`` (e.g. the modelDescription with its token blanked) and every
    file's name and digest, in name order: the same inputs give the same token, any change another."""
    h = hashlib.sha256()
    for part in head:
        h.update(part)
    for name in sorted(files):
        h.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return "{" + str(uuid.uuid5(namespace, h.hexdigest())) + "}"


def write_fmu(out: Path, name: str, entries: Mapping[str, bytes]) -> Path:
    """``out/<name>.fmu`` holding ``entries`` (:func:`zip_entries`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.fmu"
    path.write_bytes(zip_entries(entries))
    return path


def write_native_fmu(out: Path, name: str, model_description: bytes, sources: Mapping[str, bytes], targets,
                     edition: str) -> Path:
    """``out/<name>.fmu`` of a native edition (FMI 2.0 or 3.0): its model description, ``sources/``, a
    ``resources/`` folder (so that every legal resource location names an existing folder) and the binaries
    compiled from ``sources`` for ``targets`` (``{platform: Target}``)."""
    from .toolchain import compile_binaries

    entries = {"modelDescription.xml": model_description, **{f"sources/{n}": d for n, d in sources.items()}}
    entries["resources/README.txt"] = (f"{name}: {edition} of the bilateral project; "
                                       "this model needs no resource files.\n").encode()
    entries.update(compile_binaries(name, sources, targets))
    return write_fmu(out, name, entries)
