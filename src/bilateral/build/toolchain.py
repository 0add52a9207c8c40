"""The C toolchain of the native FMUs: the binaries' targets and the compiler.

Every shipped binary is built with the ``ziglang`` package's clang (:func:`zig_cc`): ``linux64``
against the glibc 2.17 baseline (:data:`GLIBC_FLOOR`: loads on old systems, unlike the machine's
cc), ``aarch64-linux`` (the FMI 3.0 tuple: FMI 2.0 names no ARM platform), ``win64`` and
``darwin64`` (one universal Mach-O holding x86_64 and arm64, :func:`universal_macho`).  The
machine's cc (:data:`MACHINE_CC`) builds only the tests' sanitizer binaries.  See docs/native.md.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

#: warnings are errors; no contraction into FMA (the same rounding as numpy on every target)
CFLAGS = ("-std=c99", "-O2", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror")


@dataclass(frozen=True)
class Target:
    """One binary of the FMU: FMI platform folder, file suffix, compiler targets (several = one
    universal Mach-O)."""

    platform: str
    suffix: str
    zig: tuple = ()  # () = the machine's cc (:data:`MACHINE_CC`)


#: the oldest glibc a shipped Linux binary may ask for (2.17: CentOS 7 and later); the machine's cc
#: would ask for its own (GLIBC_2.35 for hypot, 2.33 for stat on Debian 12)
GLIBC_FLOOR = (2, 17)
TARGETS = {
    "linux64": Target("linux64", ".so", ("x86_64-linux-gnu.2.17",)),
    # FMI 2.0 has no ARM Linux platform name: the FMI 3.0 tuple, as FMI 2.0 importers on ARM look it up
    "aarch64-linux": Target("aarch64-linux", ".so", ("aarch64-linux-gnu.2.17",)),
    "win64": Target("win64", ".dll", ("x86_64-windows-gnu",)),
    "darwin64": Target("darwin64", ".dylib", ("x86_64-macos", "aarch64-macos")),
}
#: the machine's cc (gcc): the tests' sanitizer builds (ASan/UBSan), never shipped
MACHINE_CC = Target("linux64", ".so")


def zig_cc() -> list[str]:
    return [sys.executable, "-m", "ziglang", "cc"]


def _zig_stamp(triple: str) -> Path:
    cache = os.environ.get("ZIG_GLOBAL_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or
                                                           Path.home() / ".cache") / "zig"
    return Path(cache) / f"bilateral-built-{triple}"


def zig_warm(triple: str) -> bool:
    """True once this machine's zig cache holds the target's runtime (a build for it succeeded):
    the first build for a target compiles compiler-rt and its C library (minutes; win64 the most)."""
    return _zig_stamp(triple).is_file()


def compile_binary(src: Path, target: Target, out: Path, *, extra_flags: Sequence[str] = (),
                   cc: Optional[str] = None) -> Path:
    """Compile every .c in ``src`` into one shared library ``out`` for ``target``."""
    cfiles = sorted(p.name for p in src.glob("*.c"))
    common = [*CFLAGS, "-shared", "-I", ".", f"-ffile-prefix-map={src}=.", *extra_flags]
    if not target.zig:
        cmd = [cc or os.environ.get("CC", "cc"), *common, "-fPIC", "-o", str(out), *cfiles, "-lm"]
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
        return out
    slices = []
    for i, triple in enumerate(target.zig):
        # fixed relative names: the output name is written into the binary (PE export name, dylib id)
        name = out.stem + target.suffix
        work = src / f".{triple}"
        work.mkdir(exist_ok=True)
        cmd = [*zig_cc(), "-target", triple, *common, "-o", str(Path(f".{triple}") / name), *cfiles]
        # stripped: no CodeView record (PE) or debug stabs with object paths and times (Mach-O),
        # which carry a fresh GUID / mtime per link
        cmd += ["-s"] if "windows" in triple else ["-s", "-fPIC"]
        if "macos" in triple:
            cmd += [f"-Wl,-install_name,@rpath/{name}"]
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(f"zig cc -target {triple} failed:\n{res.stderr}")
        slices.append((work / name).read_bytes())
        shutil.rmtree(work)
        try:
            _zig_stamp(triple).parent.mkdir(parents=True, exist_ok=True)
            _zig_stamp(triple).touch()
        except OSError:
            pass
    data = slices[0] if len(slices) == 1 else universal_macho(slices)
    out.write_bytes(data)
    return out


def universal_macho(slices: Sequence[bytes]) -> bytes:
    """A universal ("fat") Mach-O of thin slices (what ``lipo -create`` writes): big-endian
    fat_header + fat_arch per slice, each slice aligned to 2^14 bytes."""
    align = 14
    header = struct.pack(">II", 0xCAFEBABE, len(slices))
    offset = 1 << align
    archs, body = b"", b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack("<III", data[:12])
        if magic != 0xFEEDFACF:
            raise ValueError("not a thin 64-bit Mach-O slice")
        pad = (-(offset + len(body))) % (1 << align) if body else 0
        body += b"\0" * pad
        archs += struct.pack(">iiIII", cputype, cpusubtype, offset + len(body), len(data), align)
        body += data
    head = header + archs
    return head + b"\0" * (offset - len(head)) + body


def compile_binaries(name: str, sources: Mapping[str, bytes], targets: Mapping[str, Target]) -> dict[str, bytes]:
    """``{"binaries/<platform>/<name><suffix>": bytes}``: ``sources`` (``{relative path: bytes}``, the
    FMU's sources/) written to a scratch folder and compiled once per ``{platform folder: target}``
    (:func:`compile_binary`).  Shared by the FMI 2.0 and FMI 3.0 builds."""
    out = {}
    with tempfile.TemporaryDirectory(prefix=f"bl_native_{name}_") as tmp:
        src = Path(tmp) / "sources"
        for n, data in sources.items():
            (src / n).parent.mkdir(parents=True, exist_ok=True)
            (src / n).write_bytes(data)
        for platform, target in targets.items():
            binary = Path(tmp) / platform / f"{name}{target.suffix}"
            binary.parent.mkdir()
            compile_binary(src, target, binary)
            out[f"binaries/{platform}/{name}{target.suffix}"] = binary.read_bytes()
    return out
