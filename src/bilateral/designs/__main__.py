"""``python -m bilateral.designs verify|write|list``: the committed designs (docs/designs.md).

- ``verify`` re-synthesises every committed design on this machine and checks what it means
  (:func:`bilateral.shipped_designs.verify`); exit 1 naming each failing design.
- ``write`` writes every design the project ships to ``src/bilateral/designs/data/`` and prints what
  moved: the committed record where a design's inputs are unchanged, a synthesis on this machine where
  they are new -- after an intentional change of a design's inputs (then ``python -m bilateral.project``
  regenerates the parameter sets).  ``write --fresh`` synthesises every one again.
- ``list`` prints each committed design's kind, inputs and figures of merit.

A command, not part of the store's layer: it runs the design-time :mod:`bilateral.shipped_designs`
(which builds the project), and nothing imports it (tests/test_layers.py).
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
    from bilateral import shipped_designs

    if args.command == "verify":
        found = shipped_designs.verify(kinds=args.kind)
        names = list(dict.fromkeys(name for name, _ in found))
        failed = list(dict.fromkeys(name for name, f in found if not f.ok))
        for name in names:
            if args.verbose or name in failed:
                print(name)
                for n, f in found:
                    if n == name and (args.verbose or not f.ok):
                        print(f"    {'ok  ' if f.ok else 'FAIL'} {f.text}")
        print(f"{len(names) - len(failed)} of {len(names)} committed designs verified here ({shipped_designs.kernel()})"
              + (f"; failed: {', '.join(failed)}" if failed else ""))
        return 1 if failed else 0
    if args.command == "write":
        old = {k: designs.records(k) for k in shipped_designs.KINDS}
        new = shipped_designs.shipped(fresh=args.fresh)
        for kind in shipped_designs.KINDS:
            print(designs.write(kind, new.get(kind, [])))
        after = {k: designs.records(k) for k in shipped_designs.KINDS}
        for line in shipped_designs.moved(old, after) or ["nothing moved"]:
            print(line)
        return 0
    for kind in shipped_designs.KINDS:
        for k, rec in designs.records(kind).items():
            merit = ", ".join(f"{n} {v:.6g}" for n, v in rec["merit"].items())
            print(f"{kind} {k}\n    {merit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
