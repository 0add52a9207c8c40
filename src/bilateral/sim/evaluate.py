"""``bilateral evaluate``: run the paper's named scenarios and print their metrics."""

from __future__ import annotations

import argparse
import json
import sys

from bilateral.sim import scenarios


def _load_extensions() -> None:
    """Import the modules that register further scenarios (missing ones are skipped)."""
    import importlib

    for mod in EXTENSIONS:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise


EXTENSIONS = ("bilateral.sim.bench",)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "evaluate",
        description="Run named paper scenarios with the pure-Python closed loop. "
        "Scenarios: the paper's (dob-low, dob-high, gamma, nsmp-delay, bilateral-step, "
        "bilateral-sine; 'paper' runs these six) and the benchmark ones; 'all' runs every one.",
    )
    p.add_argument("scenario", nargs="+", help="scenario name(s) or 'all'")
    p.add_argument("--noise", type=float, default=None,
                   help="measurement/encoder noise std in rad (default: both 0 and 0.01)")
    p.add_argument("--plant", choices=("printed", "continuous"), default="printed",
                   help="printed difference equation or the continuous motor (default: printed)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def table(results: dict) -> str:
    lines = []
    for name, variants in results.items():
        lines.append(f"== {name}")
        rows = []
        for variant, levels in variants.items():
            for level, rec in levels.items():
                rows.append((variant, level, rec))
        keys = [k for k in rows[0][2] if k != "t_diverged"]
        header = ["variant", "noise"] + keys
        body = []
        for variant, level, rec in rows:
            cells = [variant, level.removeprefix("noise-")]
            for k in keys:
                v = rec.get(k)
                if k == "diverged" and v:
                    v = f"at {rec['t_diverged']:.3f} s"
                cells.append(_fmt(v))
            body.append(cells)
        widths = [max(len(str(r[i])) for r in [header] + body) for i in range(len(header))]
        for r in [header] + body:
            lines.append("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))
        lines.append("")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    _load_extensions()
    known = scenarios.REGISTRY
    names = []
    for n in args.scenario:
        expanded = list(known) if n == "all" else list(scenarios.SCENARIOS) if n == "paper" else [n]
        names += [x for x in expanded if x not in names]
    for n in names:
        if n not in known:
            raise ValueError(f"unknown scenario {n!r}; known: {', '.join(known)}, paper, all")
    levels = (0.0, scenarios.DEFAULT_NOISE) if args.noise is None else (args.noise,)
    results = {n: scenarios.evaluate(n, levels, args.plant) for n in names}
    if args.json:
        json.dump(results, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(table(results))
    return 0
