"""Same bits on every platform: bl_math (native/models/plants/bl_math.c) on linux64 against win64.

Builds benchmarks/fpmath_driver.c with the machine's cc (linux64, glibc) and with zig for
x86_64-windows-gnu (MinGW, the UCRT's libm), runs the .exe under wine64, and counts per function the
arguments where the two platforms' results differ: for the project's bl_* and for the C libraries'
own functions.  Usage: ``python benchmarks/fpmath_platforms.py [n per function]`` (default 20000;
needs wine64 and zig's win64 cache, see tests/test_native_cross.py).
"""

from __future__ import annotations

import collections
import math
import os
import random
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "native" / "models" / "plants"
DRIVER = Path(__file__).with_name("fpmath_driver.c")
FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-I", str(PLANTS)]
FUNCTIONS = ("sin", "cos", "tan", "atan", "acos", "exp", "expm1", "atan2", "pow", "hypot")


def _bits(x: float) -> str:
    return "%016x" % struct.unpack("<Q", struct.pack("<d", x))[0]


def arguments(n: int) -> list[str]:
    rng = random.Random(11)
    lines = []
    for name in FUNCTIONS:
        for i in range(n):
            if name in ("sin", "cos", "tan"):
                x = rng.uniform(-10, 10) if i % 2 else rng.choice((-1, 1)) * math.exp(rng.uniform(-20, 60))
            elif name == "acos":
                x = rng.uniform(-1, 1)
            elif name in ("exp", "expm1"):
                x = rng.uniform(-50, 50) if i % 2 else rng.uniform(-1, 1)
            elif name == "pow":
                x = rng.uniform(0, 2)
            elif name == "atan":
                x = rng.choice((-1, 1)) * math.exp(rng.uniform(-10, 10))
            else:
                x = rng.gauss(0, 1)
            y = rng.uniform(0, 3) if name == "pow" else rng.gauss(0, 1)
            lines.append(f"{name} {_bits(x)} {_bits(y)}\n")
    return lines


def main(n: int = 20000) -> int:
    wine = shutil.which("wine64") or next((p for p in ("/usr/lib/wine/wine64",) if os.path.exists(p)), None)
    if wine is None:
        print("needs wine64 (apt-get install wine64)")
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "args.txt").write_text("".join(arguments(n)))
        sources = [str(DRIVER), str(PLANTS / "bl_math.c")]
        subprocess.run(["cc", *FLAGS, *sources, "-o", str(tmp / "drv"), "-lm"], check=True)
        subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", "x86_64-windows-gnu", *FLAGS, *sources,
                        "-o", str(tmp / "drv.exe")], check=True)
        lin = subprocess.run([str(tmp / "drv"), "args.txt"], cwd=tmp, capture_output=True, text=True,
                             check=True).stdout.splitlines()
        # a wine prefix of its own, kept for the next run; a fresh prefix's first run only sets it up
        env = {**os.environ, "WINEDEBUG": "-all",
               "WINEPREFIX": os.environ.get("WINEPREFIX", str(Path(tempfile.gettempdir()) / "bilateral-wine"))}
        for _ in range(2):
            win = subprocess.run([wine, "drv.exe", "args.txt"], cwd=tmp, env=env, capture_output=True, text=True,
                                 timeout=600).stdout.replace("\r", "").splitlines()
            if win:
                break
    assert len(lin) == len(win) == n * len(FUNCTIONS), (len(lin), len(win))
    tot, ours, libm = collections.Counter(), collections.Counter(), collections.Counter()
    for a, b in zip(lin, win):
        name, x1, y1 = a.split()
        _, x2, y2 = b.split()
        tot[name] += 1
        ours[name] += x1 != x2
        libm[name] += y1 != y2
    print(f"{'function':8} {'args':>6} {'bl_*: linux64 != win64':>23} {'libm: glibc != win64 CRT':>25}")
    for name in FUNCTIONS:
        print(f"{name:8} {tot[name]:6d} {ours[name]:23d} {libm[name]:25d}")
    print(f"{'all':8} {sum(tot.values()):6d} {sum(ours.values()):23d} {sum(libm.values()):25d}")
    return 0 if not sum(ours.values()) else 1


if __name__ == "__main__":
    sys.exit(main(*map(int, sys.argv[1:])))
