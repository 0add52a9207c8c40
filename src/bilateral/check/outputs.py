"""What CI reads: JUnit XML (``--junit``), a Markdown table (``--summary``, for
``$GITHUB_STEP_SUMMARY``) and an HTML report with one PNG per failure (``--report``).

Every writer builds its text (or files in a scratch folder) first and moves it into place at the
end, so a failed write leaves no half file.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import tempfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from .reference import write_atomic


def verdicts_of(results) -> list:
    return [v for r in results for v in r.verdicts]


def testcase_name(v) -> str:
    return f"{v.kind}: {v.name}"


def junit_xml(results, suite: str = "bilateral check") -> str:
    """JUnit XML: a testsuite per case, a testcase per requirement / reference signal / early stop;
    a failure's message gives the measured value, the bound and the window."""
    root = ET.Element("testsuites", name=suite)
    tot_tests = tot_fail = 0
    tot_time = 0.0
    for r in results:
        fails = sum(not v.passed for v in r.verdicts)
        ts = ET.SubElement(root, "testsuite", name=r.case.name, tests=str(len(r.verdicts)),
                           failures=str(fails), errors="0", skipped="0", time=f"{r.wall_s:.3f}")
        props = ET.SubElement(ts, "properties")
        for k, val in (("system", str(r.case.system)), ("parameter_set", r.case.parameter_set or ""),
                       ("engine", r.case.engine), ("rows", str(r.rows))):
            ET.SubElement(props, "property", name=k, value=val)
        for v in r.verdicts:
            tc = ET.SubElement(ts, "testcase", classname=r.case.name, name=testcase_name(v), time="0")
            if not v.passed:
                f = ET.SubElement(tc, "failure", message=v.message, type=v.kind)
                f.text = f"{r.case.name}: {v.name}: {v.message}"
            else:
                ET.SubElement(tc, "system-out").text = v.message
        tot_tests += len(r.verdicts)
        tot_fail += fails
        tot_time += r.wall_s
    root.set("tests", str(tot_tests))
    root.set("failures", str(tot_fail))
    root.set("errors", "0")
    root.set("time", f"{tot_time:.3f}")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def summary_markdown(results) -> str:
    """A Markdown table of every verdict, failures first, with a one-line headline."""
    vs = verdicts_of(results)
    n_fail = sum(not v.passed for v in vs)
    tally = f"{n_fail} of {len(vs)} checks fail" if n_fail else f"all {len(vs)} checks pass"
    head = f"### bilateral check: {tally} ({len(results)} cases)\n\n"
    rows = ["| | case | check | result |", "|---|---|---|---|"]
    for v in sorted(vs, key=lambda v: v.passed):
        rows.append(f"| {'✅' if v.passed else '❌'} | {_md(v.case)} | {_md(testcase_name(v))} | {_md(v.message)} |")
    return head + "\n".join(rows) + "\n"


def png_name(v, i: int) -> str:
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{v.case}-{v.name}")[:80].strip("_")
    return f"{i:03d}-{slug}.png"


def plot_verdict(v, path: Path) -> None:
    """The picture of a failure: a requirement's signal, its bound and window; a reference's
    result, tube and outliers."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    p = v.plot
    fig = Figure(figsize=(8, 3.6), dpi=80)
    ax = fig.add_subplot(1, 1, 1)
    if v.kind == "reference":
        tb, lo, hi = p["band"]
        ax.fill_between(tb, lo, hi, color="tab:green", alpha=0.25, label="tube")
        ax.plot(p["t_ref"], p["y_ref"], color="tab:green", lw=1, label="reference")
        ax.plot(p["t"], p["y"], color="tab:blue", lw=1, label="result")
        m = np.asarray(p["mask"], bool)
        tm = np.asarray(p["t_mask"])
        ym = np.interp(tm, p["t"], p["y"])
        ax.plot(tm[m], ym[m], "x", color="tab:red", ms=4, label=f"outliers ({int(m.sum())})")
    else:
        ax.plot(p["t"], p["y"], color="tab:blue", lw=1, label=p["label"] or "signal")
        if p.get("window"):
            ax.axvspan(p["window"][0], p["window"][1], color="tab:orange", alpha=0.12, label="window")
        if p.get("bound") is not None and not p.get("bound_is_value"):
            ax.axhline(p["bound"], color="tab:red", ls="--", lw=1, label=f"bound {p['bound']:g}")
        elif p.get("bound") is not None:
            ax.axhline(p["bound"], color="tab:red", ls="--", lw=1, label=f"bound {p['bound']:g} (on the metric)")
            if v.measured is not None:
                ax.axhline(v.measured, color="tab:purple", ls=":", lw=1, label=f"measured {v.measured:.4g}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{p.get('label', '')}" + (f" ({p['unit']})" if p.get("unit") else ""))
    ax.set_title(f"{v.case}: {p.get('title', v.name)}"[:110], fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")  # ("best" and tight_layout would draw the figure twice)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.14, top=0.9)
    fig.savefig(path)


def report_html(results, images: dict) -> str:
    """index.html: a headline, then every case with its verdicts; a failure shows its PNG."""
    vs = verdicts_of(results)
    n_fail = sum(not v.passed for v in vs)
    out = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\"><title>bilateral check</title>",
           "<style>body{font-family:sans-serif;margin:1.5em}td,th{padding:2px 8px;text-align:left}"
           ".fail{color:#b00}.pass{color:#070}img{max-width:100%;border:1px solid #ccc}</style></head><body>",
           f"<h1 id=\"headline\" class=\"{'fail' if n_fail else 'pass'}\">bilateral check: "
           f"{n_fail} of {len(vs)} checks fail</h1>" if n_fail else
           f"<h1 id=\"headline\" class=\"pass\">bilateral check: all {len(vs)} checks pass</h1>"]
    for r in results:
        c = r.case
        out.append(f"<h2>{html.escape(c.name)}</h2><p>{html.escape(str(c.system))}, set "
                   f"{html.escape(str(c.parameter_set))}, engine {html.escape(c.engine)}, {r.rows} rows, "
                   f"{r.wall_s:.2f} s</p><table><tr><th></th><th>check</th><th>result</th></tr>")
        for v in r.verdicts:
            cls = "pass" if v.passed else "fail"
            out.append(f"<tr class=\"{cls}\"><td>{'pass' if v.passed else 'FAIL'}</td>"
                       f"<td>{html.escape(testcase_name(v))}</td><td>{html.escape(v.message)}</td></tr>")
        out.append("</table>")
        for v in r.verdicts:
            if id(v) in images:
                out.append(f"<figure><img src=\"{images[id(v)]}\" alt=\"{html.escape(v.name)}\">"
                           f"<figcaption>{html.escape(v.message)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_report(results, folder) -> Path:
    """Write ``folder/index.html`` and one PNG per failed check (the folder's old PNGs are replaced)."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}."))
    try:
        images = {}
        i = 0
        for v in verdicts_of(results):
            if not v.passed and v.plot is not None:
                name = png_name(v, i)
                plot_verdict(v, tmp / name)
                images[id(v)] = name
                i += 1
        (tmp / "index.html").write_text(report_html(results, images), encoding="utf-8")
        if folder.exists():
            for old in list(folder.glob("*.png")) + [folder / "index.html"]:
                old.unlink(missing_ok=True)
        folder.mkdir(exist_ok=True)
        for f in tmp.iterdir():
            os.replace(f, folder / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder / "index.html"


def write_text(path, text: str) -> None:
    write_atomic(Path(path), text)
