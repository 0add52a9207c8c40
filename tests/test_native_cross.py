"""The native FMUs' binaries for other platforms (cross-compiled with the ziglang package): each
exports the FMI 2.0 functions and nothing else, and needs nothing beyond the platform's C library;
the build is byte-reproducible.

The first build for a target fills zig's cache (~/.cache/zig: compiler-rt and the target's C
library): measured here darwin64 53 s, the glibc-2.17 baseline 214 s, win64 52 min (MinGW's C
runtime, on a loaded 2-core machine).  So the win64 checks run once zig has built for win64 on this
machine (``make fmus`` / ``make demo`` do; or BILATERAL_CROSS=1 forces them); the others always.
BILATERAL_SKIP_CROSS=1 skips them all."""

from __future__ import annotations

import os
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from bilateral.fmi import native

pytestmark = pytest.mark.skipif(os.environ.get("BILATERAL_SKIP_CROSS") == "1", reason="BILATERAL_SKIP_CROSS=1")

#: the C runtime of each platform (what a binary may import)
WINDOWS_CRT = re.compile(r"(?i)^(kernel32\.dll|api-ms-win-crt-[a-z]+-l1-1-0\.dll|ucrtbase\.dll|msvcrt\.dll)$")
MACOS_LIBC = {"/usr/lib/libSystem.B.dylib"}
LINUX_LIBC = {"libc.so.6", "libm.so.6"}


@pytest.fixture(scope="module")
def sources(built_fmus, tmp_path_factory) -> Path:
    """The native controller's sources/ folder as shipped in its FMU."""
    out = tmp_path_factory.mktemp("cross") / "sources"
    with zipfile.ZipFile(built_fmus / "native" / "BilateralController.fmu") as zf:
        for name in zf.namelist():
            if name.startswith("sources/"):
                (out / Path(name).name).parent.mkdir(parents=True, exist_ok=True)
                (out / Path(name).name).write_bytes(zf.read(name))
    return out


def _build(sources: Path, target: native.Target, tmp: Path) -> Path:
    work = tmp / "src"
    shutil.copytree(sources, work)
    out = tmp / f"BilateralController{target.suffix}"
    return native.compile_binary(work, target, out)


def _exports_only_fmi(link):
    assert set(native.FMI2_FUNCTIONS) <= link.exports, set(native.FMI2_FUNCTIONS) - link.exports
    assert {e for e in link.exports if not e.startswith("fmi2")} <= {"_mh_dylib_header", "__mh_dylib_header", "__dso_handle", "_dso_handle"}, \
        link.exports


def test_linux64_binary_of_the_fmu(built_fmus, tmp_path):
    with zipfile.ZipFile(built_fmus / "native" / "BilateralController.fmu") as zf:
        so = tmp_path / "x.so"
        so.write_bytes(zf.read("binaries/linux64/BilateralController.so"))
    link = native.elf_linkage(so)
    _exports_only_fmi(link)
    assert link.libraries <= LINUX_LIBC, link.libraries


def test_old_glibc_baseline(sources, tmp_path):
    link = native.elf_linkage(_build(sources, native.LINUX_BASELINE, tmp_path))
    _exports_only_fmi(link)
    assert link.libraries <= LINUX_LIBC, link.libraries
    glibc = [tuple(map(int, v.split("_")[1].split("."))) for v in link.versions if v.startswith("GLIBC_")]
    assert glibc and max(glibc) <= (2, 17), link.versions


WIN64_READY = native.zig_warm("x86_64-windows-gnu") or os.environ.get("BILATERAL_CROSS") == "1"


@pytest.mark.skipif(not WIN64_READY, reason="zig has not built for win64 on this machine yet (about 50 min the "
                                            "first time): run make fmus, or BILATERAL_CROSS=1")
def test_win64_dll(sources, tmp_path):
    link = native.pe_linkage(_build(sources, native.TARGETS["win64"], tmp_path))
    _exports_only_fmi(link)
    assert link.libraries and all(WINDOWS_CRT.match(d) for d in link.libraries), link.libraries


def test_darwin64_universal_dylib(sources, tmp_path):
    data = _build(sources, native.TARGETS["darwin64"], tmp_path).read_bytes()
    links = native.macho_linkage(data)
    assert [link.format for link in links] == ["Mach-O x86_64", "Mach-O arm64"]
    for link in links:
        _exports_only_fmi(link)
        assert link.libraries == MACOS_LIBC, link.libraries


def test_native_fmu_build_is_byte_reproducible(tmp_path):
    import build_fmu

    platforms = ("linux64", "darwin64", *(("win64",) if WIN64_READY else ()))
    a = build_fmu.build_native("NoopController", tmp_path / "a", platforms, verbose=False)
    b = build_fmu.build_native("NoopController", tmp_path / "b", platforms, verbose=False)
    with zipfile.ZipFile(a) as za:
        names = za.namelist()
    assert {f"binaries/{p}/NoopController{native.TARGETS[p].suffix}" for p in platforms} <= set(names)
    assert a.read_bytes() == b.read_bytes()
