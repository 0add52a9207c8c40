"""The native FMUs' binaries (all built with the ziglang package's clang): each exports the FMI 2.0
functions and nothing else, and needs nothing beyond the platform's C library; every shipped ELF
(linux64 and aarch64-linux, FMI 2.0, FMI 3.0 and the loop FMU) asks for no glibc symbol version
newer than 2.17; the build is byte-reproducible.

The first build for a target fills zig's cache (~/.cache/zig: compiler-rt and the target's C
library): measured on the shared 2-core machine darwin64 53 s, the glibc-2.17 baselines 53 s
(x86_64) and 33 s (aarch64), win64 5.6 min (MinGW's C runtime; 52 min once under load ~17).  So
the win64 checks run once zig has built for win64 on this machine (``make fmus`` / ``make demo``
do; or BILATERAL_CROSS=1 forces them); the others always.
BILATERAL_SKIP_CROSS=1 skips them all."""

from __future__ import annotations

import os
import re
import shutil
import zipfile
from pathlib import Path

import pytest

import binaries
from bilateral.build import toolchain
from bilateral.build.models import models as native_models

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


def _build(sources: Path, target: toolchain.Target, tmp: Path) -> Path:
    work = tmp / "src"
    shutil.copytree(sources, work)
    out = tmp / f"BilateralController{target.suffix}"
    return toolchain.compile_binary(work, target, out)


def _exports_only_fmi(link):
    assert set(binaries.FMI2_FUNCTIONS) <= link.exports, set(binaries.FMI2_FUNCTIONS) - link.exports
    assert {e for e in link.exports if not e.startswith("fmi2")} <= {"_mh_dylib_header", "__mh_dylib_header", "__dso_handle", "_dso_handle"}, \
        link.exports


def test_linux64_binary_of_the_fmu(built_fmus, tmp_path):
    with zipfile.ZipFile(built_fmus / "native" / "BilateralController.fmu") as zf:
        link = binaries.elf_linkage(zf.read("binaries/linux64/BilateralController.so"))
    _exports_only_fmi(link)
    assert link.libraries <= LINUX_LIBC, link.libraries
    assert binaries.glibc_max(link.versions) <= toolchain.GLIBC_FLOOR, link.versions


def shipped_elves(folder: Path):
    """(FMU, entry, bytes) of every ELF binary in every .fmu under ``folder``."""
    for fmu in sorted(Path(folder).rglob("*.fmu")):
        with zipfile.ZipFile(fmu) as zf:
            for name in zf.namelist():
                data = zf.read(name) if name.startswith("binaries/") else b""
                if data[:4] == b"\x7fELF":
                    yield fmu.relative_to(folder), name, data


@pytest.fixture(scope="module")
def aarch64_and_loop(built_fmus, tmp_path_factory) -> Path:
    """What the test dist/ lacks of the shipped ELF binaries: the aarch64-linux FMI 2.0 and FMI 3.0
    FMUs and the loop FMU (linux64 + aarch64-linux), built from the same checkout."""
    from bilateral.build import dist, fmi2, fmi3

    out = tmp_path_factory.mktemp("elf")
    for name, model in native_models().items():
        if model.script:
            fmi2.build_native(name, out / "native", ("aarch64-linux",), verbose=False)
    # only=: the FMUs without the cross-check files (their references run the FMUs: not on aarch64)
    fmi3.build_all(out / "fmi3", fmi2_platforms=("aarch64-linux",),
                   only=[m for m, spec in native_models().items() if spec.script], verbose=False)
    dist.build_loop_fmu(out, built_fmus / "native", verbose=False, platforms=("linux64", "aarch64-linux"))
    return out


def test_every_shipped_elf_asks_for_glibc_2_17_at_most(built_fmus, aarch64_and_loop):
    """The binaries the project builds: native/, fmi3/, BilateralLoop.fmu.  Not the pythonfmu edition
    (dist/*.fmu): its binary is pythonfmu's own prebuilt one (GLIBC_2.32, libstdc++), and it needs
    a Python 3.11 with numpy in the importing process anyway."""
    ours = lambda fmu: fmu.parts[0] in ("native", "fmi3") or fmu.name == "BilateralLoop.fmu"  # noqa: E731
    rows = [(str(d.name), *row) for d in (built_fmus, aarch64_and_loop) for row in shipped_elves(d) if ours(row[0])]
    seen = {(Path(fmu).name, entry.split("/")[1]) for _, fmu, entry, _ in rows}
    models = [m for m, spec in native_models().items() if spec.script]
    expected = {(f"{m}.fmu", p) for m in models for p in ("linux64", "aarch64-linux", "x86_64-linux")}
    expected |= {("BilateralLoop.fmu", "linux64"), ("BilateralLoop.fmu", "aarch64-linux")}
    assert expected <= seen, expected - seen
    too_new = []
    for where, fmu, entry, data in rows:
        link = binaries.elf_linkage(data)
        newest = binaries.glibc_max(link.versions)
        print(f"{fmu}:{entry}: {link.libraries} GLIBC max {'.'.join(map(str, newest or ()))}")
        assert link.libraries <= LINUX_LIBC, (fmu, entry, link.libraries)
        if newest is None or newest > toolchain.GLIBC_FLOOR:
            too_new.append((str(fmu), entry, sorted(link.versions)))
    assert not too_new, too_new


WIN64_READY = toolchain.zig_warm("x86_64-windows-gnu") or os.environ.get("BILATERAL_CROSS") == "1"


@pytest.mark.skipif(not WIN64_READY, reason="zig has not built for win64 on this machine yet (minutes the "
                                            "first time): run make fmus, or BILATERAL_CROSS=1")
def test_win64_dll(sources, tmp_path):
    link = binaries.pe_linkage(_build(sources, toolchain.TARGETS["win64"], tmp_path))
    _exports_only_fmi(link)
    assert link.libraries and all(WINDOWS_CRT.match(d) for d in link.libraries), link.libraries


def test_darwin64_universal_dylib(sources, tmp_path):
    data = _build(sources, toolchain.TARGETS["darwin64"], tmp_path).read_bytes()
    links = binaries.macho_linkage(data)
    assert [link.format for link in links] == ["Mach-O x86_64", "Mach-O arm64"]
    for link in links:
        _exports_only_fmi(link)
        assert link.libraries == MACOS_LIBC, link.libraries


@pytest.mark.slow
def test_native_fmu_build_is_byte_reproducible(tmp_path):
    from bilateral.build import fmi2

    platforms = ("linux64", "aarch64-linux", "darwin64", *(("win64",) if WIN64_READY else ()))
    a = fmi2.build_native("NoopController", tmp_path / "a", platforms, verbose=False)
    b = fmi2.build_native("NoopController", tmp_path / "b", platforms, verbose=False)
    with zipfile.ZipFile(a) as za:
        names = za.namelist()
    assert {f"binaries/{p}/NoopController{toolchain.TARGETS[p].suffix}" for p in platforms} <= set(names)
    assert a.read_bytes() == b.read_bytes()
