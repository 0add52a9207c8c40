"""Results: CSV with a JSON sidecar for units, and plots with pluggable layouts.

CSV (``write_csv``): one header row ``time,component.variable,...``, then one
row per communication point.  Reals are written with Python's shortest
round-trip repr, Integers as integers, Booleans as 0/1, Strings quoted when
needed.  The file is written to ``OUT.csv.tmp`` and renamed, so an
interrupted write never leaves a half file.

Sidecar (``OUT.csv.json``, same name plus ``.json``)::

    {"format": "bilateral-cosim-result/1", "csv": "OUT.csv",
     "units": {"time": "s", "plant.theta": "rad", "controller.status": null, ...},
     "columns": [{"name": "plant.theta", "type": "Real", "unit": "rad",
                  "causality": "output", "description": "..."}, ...],
     "run": {...}}      # what produced it: SSP, coupling, step, start/stop, stop reason

Units are the modelDescription's unit names (``unit`` or the declaredType's);
``null`` when the FMU declares none.

Plots (``plot_result``): a *layout* says what to draw.  It is ``None`` (one
panel per component), a list of panels ``{"title", "signals", "ylabel"}``
whose signals are column names or sums/differences of columns
(``"master.theta - slave.theta"``), a callable ``f(fig, result, units)``, a
name registered with :func:`register_layout`, ``"module:function"``, or a
JSON file holding a list of panels.  The project registers its own figure
(tracking, synchronisation error, control) under a name.
"""

from __future__ import annotations

import csv
import importlib
import json
import os
import re
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from .errors import CosimError

FORMAT = "bilateral-cosim-result/1"
_LAYOUTS: dict = {}


def sidecar_path(path) -> Path:
    p = Path(path)
    return p.with_name(p.name + ".json")


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path, result: np.ndarray, system=None, units: Optional[dict] = None,
              meta: Optional[dict] = None, sidecar: bool = True) -> Path:
    """Write ``result`` as CSV (+ ``path + '.json'`` with units and ``meta``); returns the path."""
    path = Path(path)
    names = list(result.dtype.names)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(names)
            for row in result.tolist():
                w.writerow([_fmt(v) for v in row])
        os.replace(tmp, path)
    except OSError as exc:
        raise CosimError(f"{path}: cannot write ({exc})")
    finally:
        if tmp.exists():
            tmp.unlink()
    if sidecar:
        cols = []
        if units is None:
            units = {}
            if system is not None:
                from .master import result_units

                units = result_units(system, result)
        for name in names:
            entry = {"name": name, "unit": units.get(name, "s" if name == "time" else None)}
            if name == "time":
                entry["type"] = "Real"
            elif system is not None:
                comp, var = system.resolve(name)
                v = comp.variables[var]
                entry.update(type=v.type, causality=v.causality, description=v.description)
            else:
                entry["type"] = _np_type(result.dtype[name])
            cols.append(entry)
        doc = {"format": FORMAT, "csv": path.name, "units": {c["name"]: c["unit"] for c in cols},
               "columns": cols, "rows": int(len(result)), "run": meta or {}}
        side = sidecar_path(path)
        stmp = side.with_name(side.name + ".tmp")
        try:
            stmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
            os.replace(stmp, side)
        except OSError as exc:
            raise CosimError(f"{side}: cannot write ({exc})")
    return path


def _np_type(dt) -> str:
    if dt.kind == "f":
        return "Real"
    if dt.kind == "b":
        return "Boolean"
    if dt.kind in "iu":
        return "Integer"
    return "String"


def read_csv(path) -> np.ndarray:
    """Read a CSV written by :func:`write_csv` (types from the sidecar when present)."""
    path = Path(path)
    types = {}
    side = sidecar_path(path)
    if side.is_file():
        doc = json.loads(side.read_text(encoding="utf-8"))
        types = {c["name"]: c.get("type", "Real") for c in doc.get("columns", [])}
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise CosimError(f"{path}: empty CSV")
    names, body = rows[0], rows[1:]
    conv = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": lambda s: s == "1",
            "String": str}
    dtypes = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_,
              "String": object}
    dtype = [(n, dtypes[types.get(n, "Real")]) for n in names]
    out = np.zeros(len(body), dtype=dtype)
    for j, n in enumerate(names):
        c = conv[types.get(n, "Real")]
        out[n] = [c(r[j]) for r in body]
    return out


# -------------------------------------------------------------------- plots
def register_layout(name: str, layout: Union[Callable, list]) -> None:
    """Register a plot layout (a callable ``f(fig, result, units)`` or a list of panels)."""
    _LAYOUTS[name] = layout


def _resolve_layout(layout):
    if layout is None or callable(layout) or isinstance(layout, list):
        return layout
    if isinstance(layout, str):
        if layout in _LAYOUTS:
            return _LAYOUTS[layout]
        if layout.lower().endswith(".json"):
            try:
                return json.loads(Path(layout).read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise CosimError(f"plot layout {layout}: {exc}")
        if ":" in layout:
            mod, _, attr = layout.partition(":")
            try:
                obj = getattr(importlib.import_module(mod), attr)
            except (ImportError, AttributeError) as exc:
                raise CosimError(f"plot layout {layout!r}: {exc}")
            return obj
        raise CosimError(f"plot layout {layout!r}: not registered (known: {', '.join(_LAYOUTS) or 'none'}), "
                         "not module:function, not a .json file")
    raise CosimError(f"plot layout {layout!r}: unsupported")


_TERM = re.compile(r"\s+([+-])\s+")


def signal(result: np.ndarray, spec: str) -> np.ndarray:
    """A column, or a sum/difference of columns: 'a.y - b.y + c.y' (spaces around + and -)."""
    parts = _TERM.split(spec.strip())
    total = None
    sign = 1.0
    for i, p in enumerate(parts):
        if i % 2 == 1:
            sign = 1.0 if p == "+" else -1.0
            continue
        if p not in result.dtype.names:
            raise CosimError(f"plot signal {spec!r}: no column {p!r}")
        col = result[p].astype(np.float64)
        total = sign * col if total is None else total + sign * col
    return total


def _default_panels(result) -> list:
    groups: dict = {}
    for n in result.dtype.names[1:]:
        if result.dtype[n].kind in "fiub":
            comp = n.rsplit(".", 1)[0] if "." in n else n
            groups.setdefault(comp, []).append(n)
    panels = [{"title": comp, "signals": sig} for comp, sig in groups.items()]
    return panels[:12]


def plot_result(result: np.ndarray, path, layout=None, units: Optional[dict] = None,
                title: Optional[str] = None) -> Path:
    """Draw ``result`` into an image file (png/pdf/svg by suffix); returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    units = units or {}
    layout = _resolve_layout(layout)
    if callable(layout):
        fig = Figure(figsize=(9, 7))
        FigureCanvasAgg(fig)
        layout(fig, result, units)
    else:
        panels = layout if layout is not None else _default_panels(result)
        if not panels:
            raise CosimError("nothing to plot (no numeric columns)")
        fig = Figure(figsize=(9, max(3.0, 2.2 * len(panels))))
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
        t = result["time"]
        for ax, panel in zip(axes, panels):
            sigs = panel.get("signals", [])
            for spec in sigs:
                y = signal(result, spec)
                u = units.get(spec)
                kind = result.dtype[spec].kind if spec in result.dtype.names else "f"
                draw = ax.step if kind in "iub" else ax.plot
                kw = {"where": "post"} if kind in "iub" else {}
                draw(t, y, label=spec + (f" [{u}]" if u else ""), **kw)
            ax.set_title(panel.get("title", ""), fontsize=9, loc="left")
            if panel.get("ylabel"):
                ax.set_ylabel(panel["ylabel"])
            ax.grid(True, alpha=0.3)
            if sigs:
                ax.legend(fontsize=7, loc="best")
        axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    try:
        fig.savefig(path, dpi=110)
    except (OSError, ValueError) as exc:
        raise CosimError(f"{path}: cannot write the plot ({exc})")
    return path
