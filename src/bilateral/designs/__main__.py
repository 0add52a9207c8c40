"""``python -m bilateral.designs verify|write|list``: the committed designs (docs/designs.md).

- ``verify`` re-synthesises every committed design on this machine and checks what it means
  (:func:`bilateral.designs.catalogue.verify`); exit 1 naming each failing design.
- ``write`` writes every design the project ships to ``src/bilateral/designs/data/`` and prints what
  moved: the committed record where a design's inputs are unchanged, a synthesis on this machine where
  they are new -- after an intentional change of a design's inputs (then ``python -m bilateral.project``
  regenerates the parameter sets).  ``write --fresh`` synthesises every one again.
- ``list`` prints each committed design's kind, inputs and figures of merit.
"""

from __future__ import annotations

import argparse
import sys

from bilateral import designs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bilateral.designs", description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=("verify", "write", "list"))
    ap.add_argument("--kind", action="append", help="verify: only this kind (repeatable): paper-rdob, band-rdob, lqg")
    ap.add_argument("-v", "--verbose", action="store_true", help="verify: every check with what it measured")
    ap.add_argument("--fresh", action="store_true", help="write: synthesise every design again, committed or not")
    args = ap.parse_args(argv)
    from bilateral.designs import catalogue

    if args.command == "verify":
        found = catalogue.verify(kinds=args.kind)
        names = list(dict.fromkeys(name for name, _ in found))
        failed = list(dict.fromkeys(name for name, f in found if not f.ok))
        for name in names:
            if args.verbose or name in failed:
                print(name)
                for n, f in found:
                    if n == name and (args.verbose or not f.ok):
                        print(f"    {'ok  ' if f.ok else 'FAIL'} {f.text}")
        print(f"{len(names) - len(failed)} of {len(names)} committed designs verified here ({catalogue.kernel()})"
              + (f"; failed: {', '.join(failed)}" if failed else ""))
        return 1 if failed else 0
    if args.command == "write":
        old = {k: designs.records(k) for k in catalogue.KINDS}
        new = catalogue.shipped(fresh=args.fresh)
        for kind in catalogue.KINDS:
            print(designs.write(kind, new.get(kind, [])))
        after = {k: designs.records(k) for k in catalogue.KINDS}
        for line in catalogue.moved(old, after) or ["nothing moved"]:
            print(line)
        return 0
    for kind in catalogue.KINDS:
        for k, rec in designs.records(kind).items():
            merit = ", ".join(f"{n} {v:.6g}" for n, v in rec["merit"].items())
            print(f"{kind} {k}\n    {merit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
