"""What the tests read in the native FMUs' binaries: exports, needed libraries, symbol versions.

ELF with pyelftools (a test dependency), PE with binutils' ``objdump -p``, Mach-O (thin or
universal) by hand.  Test code: the build (:mod:`bilateral.build`) never reads its binaries back.
"""

from __future__ import annotations

import io
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

#: the FMI 2.0 functions a co-simulation FMU exports (common + co-simulation)
FMI2_FUNCTIONS = tuple("fmi2" + n for n in (
    "GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance SetupExperiment "
    "EnterInitializationMode ExitInitializationMode Terminate Reset GetReal GetInteger GetBoolean GetString "
    "SetReal SetInteger SetBoolean SetString GetFMUstate SetFMUstate FreeFMUstate SerializedFMUstateSize "
    "SerializeFMUstate DeSerializeFMUstate GetDirectionalDerivative SetRealInputDerivatives "
    "GetRealOutputDerivatives DoStep CancelStep GetStatus GetRealStatus GetIntegerStatus GetBooleanStatus "
    "GetStringStatus").split())


@dataclass
class Linkage:
    """What a shared library exports and what it needs from outside."""

    format: str  # "ELF", "PE", "Mach-O <arch>"
    exports: set
    libraries: set  # DT_NEEDED / imported DLLs / LC_LOAD_DYLIB
    versions: set = field(default_factory=set)  # ELF: symbol versions needed (GLIBC_2.2.5, ...)


def elf_linkage(path) -> Linkage:
    """Exports (defined, global or weak, default visibility), NEEDED libraries and the symbol
    versions the dynamic loader will ask for (.gnu.version_r: GLIBC_2.2.5, ...), read with
    pyelftools (a test dependency).  ``path``: a file or the binary's bytes."""
    from elftools.elf.dynamic import DynamicSection
    from elftools.elf.elffile import ELFFile
    from elftools.elf.gnuversions import GNUVerNeedSection

    exports, libs, versions = set(), set(), set()
    with (io.BytesIO(path) if isinstance(path, (bytes, bytearray)) else open(path, "rb")) as fh:
        elf = ELFFile(fh)
        for sec in elf.iter_sections():
            if isinstance(sec, DynamicSection):
                libs |= {t.needed for t in sec.iter_tags() if t.entry.d_tag == "DT_NEEDED"}
            elif isinstance(sec, GNUVerNeedSection):
                versions |= {aux.name for _, auxes in sec.iter_versions() for aux in auxes}
        dynsym = elf.get_section_by_name(".dynsym")
        for sym in dynsym.iter_symbols() if dynsym else ():
            if (sym.name and sym["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK") and sym["st_shndx"] != "SHN_UNDEF"
                    and sym["st_other"]["visibility"] == "STV_DEFAULT"):
                exports.add(sym.name)
    return Linkage("ELF", exports, libs, versions)


def glibc_max(versions: set) -> Optional[tuple]:
    """The newest GLIBC_x.y[.z] among symbol versions, as a tuple (None: no glibc version)."""
    glibc = [tuple(int(n) for n in v.split("_", 1)[1].split(".")) for v in versions
             if v.startswith("GLIBC_") and v[6:7].isdigit()]
    return max(glibc) if glibc else None


def pe_linkage(path: Path) -> Linkage:
    """The export table and the imported DLLs of a PE DLL (binutils' objdump -p)."""
    text = subprocess.run(["objdump", "-p", str(path)], capture_output=True, text=True, check=True).stdout
    exports, libs, in_exports = set(), set(), False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("DLL Name:"):
            libs.add(s.split(":", 1)[1].strip())
        if s.startswith("[Ordinal/Name Pointer] Table"):
            in_exports = True
            continue
        if in_exports:
            if not s.startswith("["):
                in_exports = False
                continue
            exports.add(s.split()[-1])
    return Linkage("PE", exports, libs)


def macho_linkage(data: bytes) -> list[Linkage]:
    """Per slice of a (universal) Mach-O: exported symbols (external, defined in a section; without
    the leading '_') and the LC_LOAD_DYLIB libraries."""
    import struct as st

    slices = []
    if data[:4] == b"\xca\xfe\xba\xbe":
        n = st.unpack(">I", data[4:8])[0]
        for i in range(n):
            _, _, off, size, _ = st.unpack(">iiIII", data[8 + 20 * i:28 + 20 * i])
            slices.append(data[off:off + size])
    else:
        slices.append(data)
    archs = {0x01000007: "x86_64", 0x0100000C: "arm64"}
    out = []
    for sl in slices:
        magic, cputype, _, _, ncmds, _, _, _ = st.unpack("<IiiIIIII", sl[:32])
        if magic != 0xFEEDFACF:
            raise ValueError("not a 64-bit Mach-O slice")
        exports, libs, off = set(), set(), 32
        for _ in range(ncmds):
            cmd, size = st.unpack("<II", sl[off:off + 8])
            if cmd in (0xC, 0x80000018):  # LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB
                name_off = st.unpack("<I", sl[off + 8:off + 12])[0]
                libs.add(sl[off + name_off:off + size].split(b"\0")[0].decode())
            elif cmd == 0x2:  # LC_SYMTAB
                symoff, nsyms, stroff, _ = st.unpack("<IIII", sl[off + 8:off + 24])
                for k in range(nsyms):
                    strx, ntype, _, _, _ = st.unpack("<IBBHQ", sl[symoff + 16 * k:symoff + 16 * k + 16])
                    if ntype & 0x01 and (ntype & 0x0E) == 0x0E:  # N_EXT and N_SECT
                        name = sl[stroff + strx:].split(b"\0")[0].decode()
                        exports.add(name[1:] if name.startswith("_") else name)
            off += size
        out.append(Linkage(f"Mach-O {archs.get(cputype, hex(cputype))}", exports, libs))
    return out
