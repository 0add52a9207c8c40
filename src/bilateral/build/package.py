"""The FMU archive of every edition: a zip whose bytes follow from its entries alone."""

from __future__ import annotations

import io
import zipfile
from typing import Mapping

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
