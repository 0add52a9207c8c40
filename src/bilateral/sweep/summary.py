"""Summary of a campaign's table: worst case, percentiles, fraction diverged; a plot.

Figures are over the samples that ran to the stop time (status ``ok``); a
diverged sample has no figures (the evaluate record's convention), so the
fraction diverged is reported next to them -- with any divergence, the true
worst case is "diverged".
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np

from .campaign import Campaign
from .worker import STATUSES

PERCENTILES = (5, 50, 95)


def summarize(campaign: Campaign, rows: list) -> dict:
    n = len(rows)
    counts = {s: 0 for s in STATUSES}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    out = {"campaign": campaign.name, "campaign_hash": campaign.digest, "samples": n, "status": counts,
           "fraction_diverged": counts["diverged"] / n if n else None,
           "fraction_failed": (counts["fmu-error"] + counts["error"] + counts["crashed"]) / n if n else None,
           "t_ss": campaign.t_ss, "stop_time": campaign.stop_time, "metrics": {}}
    first_div = [r for r in rows if r["status"] == "diverged"]
    if first_div and "t_diverged" in campaign.metrics:
        t = [r["t_diverged"] for r in first_div if r.get("t_diverged") is not None]
        out["earliest_divergence_s"] = min(t) if t else None
    for m in campaign.metrics:
        if m in ("diverged", "t_diverged"):
            continue
        vals = [(r[m], r) for r in rows if r["status"] == "ok" and isinstance(r.get(m), (int, float))
                and math.isfinite(r[m])]
        if not vals:
            out["metrics"][m] = {"n": 0}
            continue
        x = np.array([v for v, _ in vals])
        worst_v, worst_r = max(vals, key=lambda p: (p[0], -p[1]["sample"]))
        stats = {"n": len(x), "min": float(x.min()), "mean": float(x.mean())}
        for p in PERCENTILES:
            stats[f"p{p}"] = float(np.percentile(x, p))
        stats["max"] = float(x.max())
        stats["worst_sample"] = int(worst_r["sample"])
        stats["worst_values"] = {v.name: worst_r[v.name] for v in campaign.variables}
        out["metrics"][m] = stats
    # per grid point (the sweep view): median of the summary metric and fraction diverged
    grid = campaign.grid
    if grid:
        by: dict = {}
        for r in rows:
            by.setdefault(tuple(r[v.name] for v in grid), []).append(r)
        pts = []
        sm = campaign.summary_metric
        for key, rs in by.items():
            ok = [r[sm] for r in rs if r["status"] == "ok" and r.get(sm) is not None]
            pts.append({**{v.name: k for v, k in zip(grid, key)}, "n": len(rs),
                        "diverged": sum(r["status"] == "diverged" for r in rs),
                        f"{sm}_median": float(np.median(ok)) if ok else None,
                        f"{sm}_max": float(np.max(ok)) if ok else None})
        out["grid"] = pts
    return out


def _g(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def format_summary(s: dict, campaign: Campaign) -> str:
    n = s["samples"]
    st = s["status"]
    lines = [f"campaign {s['campaign']!r} (hash {s['campaign_hash']}): {n} samples, metrics over "
             f"[{_g(s['t_ss'])}, {_g(s['stop_time'])}] s",
             "  status: " + ", ".join(f"{k} {v}" for k, v in st.items() if v or k in ("ok", "diverged")),
             f"  fraction diverged: {_g(s['fraction_diverged'])}"
             + (f" (earliest at {_g(s['earliest_divergence_s'])} s)" if s.get("earliest_divergence_s") else "")]
    if s["fraction_failed"]:
        lines.append(f"  fraction failed (FMU error, error, crashed): {_g(s['fraction_failed'])}")
    head = ["metric", "n", "min", "p5", "p50", "p95", "max", "worst sample"]
    table = []
    for m, d in s["metrics"].items():
        if not d.get("n"):
            table.append([m, "0", "-", "-", "-", "-", "-", "-"])
            continue
        table.append([m, str(d["n"]), _g(d["min"]), _g(d["p5"]), _g(d["p50"]), _g(d["p95"]), _g(d["max"]),
                      f"#{d['worst_sample']}"])
    widths = [max(len(r[i]) for r in [head] + table) for i in range(len(head))]
    for r in [head] + table:
        lines.append("  " + "  ".join(c.ljust(w) if i in (0, 7) else c.rjust(w)
                                      for i, (c, w) in enumerate(zip(r, widths))).rstrip())
    w = s["metrics"].get(campaign.summary_metric) or {}
    if w.get("n"):
        wv = ", ".join(f"{k} = {_g(v)}" for k, v in w["worst_values"].items())
        lines.append(f"  worst {campaign.summary_metric} among the runs: {_g(w['max'])} at sample "
                     f"#{w['worst_sample']}" + (f" ({wv})" if wv else ""))
    if s.get("grid"):
        sm = campaign.summary_metric
        names = [v.name for v in campaign.grid]
        lines.append(f"  per grid point ({sm}, over the samples that ran):")
        gh = names + ["n", "diverged", f"{sm} median", f"{sm} max"]
        gt = [[_g(p[k]) for k in names] + [str(p["n"]), str(p["diverged"]), _g(p[f"{sm}_median"]),
                                             _g(p[f"{sm}_max"])] for p in s["grid"]]
        gw = [max(len(r[i]) for r in [gh] + gt) for i in range(len(gh))]
        for r in [gh] + gt:
            lines.append("    " + "  ".join(c.rjust(w) for c, w in zip(r, gw)))
    return "\n".join(lines)


def plot_summary(campaign: Campaign, rows: list, path, metric: Optional[str] = None) -> Path:
    """The summary metric against each varied variable (diverged samples marked on top), and its
    histogram.  Matplotlib's Agg canvas, no pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    metric = metric or campaign.summary_metric
    # every varied number but the sequences (noise seeds: identifiers, not magnitudes)
    varied = [v for v in campaign.variables if len({r[v.name] for r in rows}) > 1
              and v.type in ("Real", "Integer") and v.distribution != "sequence"]
    n = len(varied) + 1
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 3.3 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    ok = [r for r in rows if r["status"] == "ok" and r.get(metric) is not None]
    bad = [r for r in rows if r["status"] == "diverged"]
    failed = [r for r in rows if r["status"] not in ("ok", "diverged")]
    top = max((r[metric] for r in ok), default=1.0)
    for i, v in enumerate(varied):
        ax = fig.add_subplot(nrows, cols, i + 1)
        ax.plot([r[v.name] for r in ok], [r[metric] for r in ok], ".", ms=5, label="ran")
        if bad:
            ax.plot([r[v.name] for r in bad], [top * 1.05] * len(bad), "x", color="C3", label="diverged")
        if failed:
            ax.plot([r[v.name] for r in failed], [top * 1.1] * len(failed), "s", mfc="none", color="C7",
                    label="failed")
        if v.distribution == "grid":
            med = {}
            for r in ok:
                med.setdefault(r[v.name], []).append(r[metric])
            xs = sorted(med)
            ax.plot(xs, [float(np.median(med[x])) for x in xs], "-", color="C1", label="median")
        ax.set_xlabel(v.name)
        ax.set_ylabel(metric)
        ax.locator_params(axis="x", nbins=5)
        ax.grid(True, alpha=0.3)
        if bad or failed or v.distribution == "grid":
            ax.legend(fontsize="small")
    ax = fig.add_subplot(nrows, cols, n)
    if ok:
        ax.hist([r[metric] for r in ok], bins=min(30, max(5, len(ok) // 3)))
    ax.set_xlabel(metric)
    ax.set_ylabel("samples")
    ax.set_title(f"{len(ok)} ran, {len(bad)} diverged" + (f", {len(failed)} failed" if failed else ""),
                 fontsize="medium")
    fig.suptitle(f"campaign {campaign.name}: {len(rows)} samples")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def summary_paths(out: Path) -> tuple:
    """(summary .json, plot .png) next to the table: OUT without its suffix + .summary.json / .png."""
    out = Path(out)
    stem = out.with_suffix("")
    return Path(str(stem) + ".summary.json"), Path(str(stem) + ".png")


def write_summary(campaign: Campaign, rows: list, out: Path) -> tuple:
    s = summarize(campaign, rows)
    js, png = summary_paths(out)
    js.write_text(json.dumps(s, indent=1, sort_keys=False) + "\n", encoding="utf-8")
    plot_summary(campaign, rows, png)
    return s, js, png
