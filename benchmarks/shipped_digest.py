#!/usr/bin/env python3
"""What a build ships, as one digest a line: the proof that a change which should move nothing moved nothing.

    python benchmarks/shipped_digest.py DIST > after.txt     # DIST: a folder build_fmu.py --out wrote
    diff before.txt after.txt                               # empty: nothing changed

One line per

- FMU (``DIST/**/*.fmu``): the SHA-256 of its ``modelDescription.xml`` without its ``guid`` (FMI 2.0) or
  ``instantiationToken`` (FMI 3.0), and that token beside it: the build makes it from a digest of the FMU's
  sources (the bundled package, the C sources), so it moves with any change of them while the interface stays;
- archive (``DIST/*.ssp``) and parameter set in it (``parameters/*.ssv``): the SHA-256 of the rows the master
  records over the archive's default experiment (every variable, the default loop), with the row count and how
  the run ended (``ok`` or the reason it stopped, e.g. ``diverged``: the rows up to there are digested);
- ``--report``: the published figures, ``bilateral report --results`` (docs/results.md's text) digested.

Binaries are not digested: a refactoring of C code may change them while their results stay the same bits.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


TOKEN = re.compile(rb'\b(guid|instantiationToken)="([^"]*)"')


def model_descriptions(dist: Path):
    for fmu in sorted(dist.rglob("*.fmu")):
        with zipfile.ZipFile(fmu) as z:
            text = z.read("modelDescription.xml")
        token = TOKEN.search(text)
        blanked = TOKEN.sub(rb'\1=""', text, count=1)
        yield f"md   {fmu.relative_to(dist)}  {sha(blanked)}  token {token.group(2).decode() if token else '-'}"


def parameter_sets(archive: Path) -> list[str]:
    with zipfile.ZipFile(archive) as z:
        return sorted(Path(n).stem for n in z.namelist() if n.startswith("parameters/") and n.endswith(".ssv"))


def runs(dist: Path):
    from bilateral.cosim import SimulationStopped, load_system, simulate_system

    for archive in sorted(dist.glob("*.ssp")):
        for name in parameter_sets(archive):
            with load_system(archive, parameter_set=name) as system:
                try:
                    rows, end = simulate_system(system, logging_on=False), "ok"
                except SimulationStopped as stop:
                    rows, end = stop.result, stop.reason
            yield f"run  {archive.name}  {name}  {sha(rows.tobytes())}  {len(rows)} rows  {end}"


def report(dist: Path):
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results.md"
        subprocess.run([sys.executable, "-m", "bilateral", "report", "--ssp", str(dist / "bilateral.ssp"),
                        "--out", tmp, "--no-progress", "--results", str(out)], check=True, stdout=subprocess.DEVNULL)
        yield f"report  results.md  {sha(out.read_bytes())}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dist", type=Path)
    parser.add_argument("--report", action="store_true", help="also digest the published figures (minutes)")
    args = parser.parse_args(argv)
    for line in model_descriptions(args.dist):
        print(line, flush=True)
    for line in runs(args.dist):
        print(line, flush=True)
    if args.report:
        for line in report(args.dist):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
