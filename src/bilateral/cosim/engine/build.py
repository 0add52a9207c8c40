"""Compiling the compiled step loop's C engine (``cosim_engine.c``) into a plain shared library.

One code path for every way the library comes to exist: ``pip install`` (setup.py's build_ext
calls :func:`compile_library` with the machine's C compiler), and the first use in a process
that finds no library built from these very sources (an editable checkout whose sources moved,
a user who installed without a compiler): :func:`compile_library` into a cache folder, with the
first of ``$CC``, the compiler Python was built with, ``cc``, ``gcc``, ``clang`` and the ziglang
package's clang that works.  A library carries the digest of the sources and flags it was built
from (``bl_cosim_source_digest``); the loader (:mod:`bilateral.cosim.compiled`) uses only one
whose digest is the current one.

Standard library only: setup.py loads this file by its path, before the package is installed.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCES = ("cosim_engine.c",)
HEADERS = ("cosim_engine.h",)
#: -ffp-contract=off: no fused multiply-add (a LinearTransformation is two roundings, as in Python)
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
         "-Wall", "-Wextra", "-Werror")


def library_name() -> str:
    if sys.platform == "win32":
        return "blcosim.dll"
    return "libblcosim.dylib" if sys.platform == "darwin" else "libblcosim.so"


def source_digest() -> str:
    """The digest of the engine's sources and flags (what a library must carry to be used)."""
    h = hashlib.sha256()
    for name in SOURCES + HEADERS:
        h.update(name.encode() + b"\0" + (HERE / name).read_bytes() + b"\0")
    h.update(" ".join(FLAGS).encode())
    return h.hexdigest()[:20]


def compilers() -> list:
    """Candidate compiler commands, in the order tried."""
    out = []
    for cc in (os.environ.get("CC"), sysconfig.get_config_var("CC")):
        if cc:
            out.append(shlex.split(cc))
    out += [[c] for c in ("cc", "gcc", "clang")]
    out.append([sys.executable, "-m", "ziglang", "cc"])
    seen, unique = set(), []
    for cmd in out:
        if tuple(cmd) not in seen and (len(cmd) > 1 or shutil.which(cmd[0])):
            seen.add(tuple(cmd))
            unique.append(cmd)
    return unique


def compile_library(out: Path, compiler=None, extra=()) -> Path:
    """Build the library at ``out`` (written to a temporary name, then moved into place: another
    process never sees half a file).  ``compiler``: a command (list), else the first of
    :func:`compilers` that succeeds.  RuntimeError with every compiler's reason if none does."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    digest = source_digest()
    reasons = []
    for cmd in [list(compiler)] if compiler else compilers():
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
        os.close(fd)
        args = cmd + list(FLAGS) + list(extra) + [f'-DBL_COSIM_DIGEST="{digest}"', f"-I{HERE}"] + \
            [str(HERE / s) for s in SOURCES] + ["-o", tmp]
        try:
            r = subprocess.run(args, capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.TimeoutExpired) as exc:
            reasons.append(f"{' '.join(cmd)}: {exc}")
            os.unlink(tmp)
            continue
        if r.returncode == 0:
            os.replace(tmp, out)
            return out
        os.unlink(tmp)
        reasons.append(f"{' '.join(cmd)}: {(r.stderr or r.stdout).strip().splitlines()[-1:] or r.returncode}")
    raise RuntimeError("cannot compile the step loop engine: " + "; ".join(map(str, reasons)))


if __name__ == "__main__":  # python src/bilateral/cosim/engine/build.py OUT
    print(compile_library(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / library_name()))
