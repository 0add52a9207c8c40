"""Golden results: read, write (``--update-references``) and compare signal by signal.

Two rules:

- ``tube`` (default): fmpy's :func:`fmpy.util.validate_signal`, the FMI cross-check's rule (a band
  around the reference: ``dx`` samples of a 1000-point grid wide, ``dy`` times the reference's
  range high, above and below; samples of the result outside it are outliers).  Reused as is,
  on a copy of the reference's time (it moves duplicate times in place).
- ``tolerance``: the result interpolated at the reference's times,
  ``|y - y_ref| <= abs_tol + rel_tol * |y_ref|`` at every sample (OMSimulator's
  ``compareSimulationResults(relTol, absTol)`` rule).

A reference file is a CSV (``time`` then the signals, ``%.12g``) or, when its name ends in
``.parquet``, a Parquet file (float64, exact): every ``decimate``-th row of the run (the last one
always).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .checksfile import ChecksFileError, Reference
from .verdict import Verdict


def read_reference(ref: Reference, case) -> dict:
    """{"time": array, signal: array} of a reference file, CSV or Parquet (ChecksFileError if
    missing or bad)."""
    if ref.file.suffix.lower() == ".parquet":
        return _read_parquet(ref, case)
    try:
        with open(ref.file, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except OSError:
        raise ChecksFileError(case.source, ref.line, f"case {case.name!r}: no reference file {ref.file} "
                              "(write it with --update-references)") from None
    except ValueError as exc:
        raise ChecksFileError(case.source, ref.line, f"reference {ref.file}: not a numeric CSV ({exc})") from None
    if not header or header[0] != "time" or data.shape[1] != len(header):
        raise ChecksFileError(case.source, ref.line, f"reference {ref.file}: the header must be time,signal,...")
    return {name: data[:, i] for i, name in enumerate(header)}


def _read_parquet(ref: Reference, case) -> dict:
    import pyarrow.parquet as pq

    if not ref.file.is_file():
        raise ChecksFileError(case.source, ref.line, f"case {case.name!r}: no reference file {ref.file} "
                              "(write it with --update-references)")
    try:
        table = pq.read_table(ref.file)
    except Exception as exc:  # pyarrow's errors: ArrowInvalid, OSError, ...
        raise ChecksFileError(case.source, ref.line, f"reference {ref.file}: not a Parquet file ({exc})") from None
    if not table.column_names or table.column_names[0] != "time":
        raise ChecksFileError(case.source, ref.line, f"reference {ref.file}: the first column must be time")
    return {name: np.asarray(table.column(name).to_numpy(), dtype=float) for name in table.column_names}


def reference_bytes(result: np.ndarray, signals, every: int, parquet: bool) -> bytes:
    """The content of a reference file: CSV text (``%.12g``) or Parquet (float64, exact)."""
    if not parquet:
        return reference_text(result, signals, every).encode()
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = decimated(result, every)
    cols = ["time", *signals]
    table = pa.table({c: np.asarray(rows[c], dtype=float) for c in cols})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def decimated(result: np.ndarray, every: int) -> np.ndarray:
    """Every ``every``-th row of a result, the last one always included."""
    idx = np.arange(0, len(result), every)
    if len(result) and idx[-1] != len(result) - 1:
        idx = np.append(idx, len(result) - 1)
    return result[idx]


def reference_text(result: np.ndarray, signals, every: int) -> str:
    """The CSV text of a reference file."""
    rows = decimated(result, every)
    cols = ["time", *signals]
    data = np.column_stack([np.asarray(rows[c], dtype=float) for c in cols])
    lines = [",".join(cols)] + [",".join(f"{x:.12g}" for x in row) for row in data]
    return "\n".join(lines) + "\n"


def write_atomic(path: Path, data) -> None:
    """Write a file (text or bytes) whole or not at all (a temporary beside it, then os.replace)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def missing_signals(ref: Reference, result: np.ndarray, case) -> None:
    names = set(result.dtype.names)
    for s in ref.signals:
        if s not in names:
            raise ChecksFileError(case.source, ref.line, f"case {case.name!r}, reference {ref.file.name}: "
                                  f"no recorded signal {s!r} in this run")


def tube(t, y, t_ref, y_ref, dx: int, dy: float) -> tuple:
    """(t_band, y_min, y_max, outlier mask) by fmpy's validate_signal."""
    from fmpy.util import validate_signal

    return validate_signal(np.asarray(t, float), np.asarray(y, float), np.array(t_ref, float),
                           np.asarray(y_ref, float), num=1000, dx=dx, dy=dy)


def compare_signal(ref: Reference, t, y, t_ref, y_ref) -> dict:
    """Compare one signal: {"passed", "outliers", "max_dev", "t_worst", "band": (t, lo, hi), "mask"}."""
    if ref.method == "tube":
        t_band, lo, hi, out = tube(t, y, t_ref, y_ref, ref.dx, ref.dy)
        lo_i, hi_i = np.interp(t, t_band, lo), np.interp(t, t_band, hi)
        dev = np.maximum(lo_i - y, y - hi_i).clip(min=0)
        band = (t_band, lo, hi)
        tt = t
    else:
        yi = np.interp(t_ref, t, y)
        allowed = ref.abs_tol + ref.rel_tol * np.abs(y_ref)
        dev = (np.abs(yi - y_ref) - allowed).clip(min=0)
        out = np.abs(yi - y_ref) > allowed
        band = (np.asarray(t_ref), y_ref - allowed, y_ref + allowed)
        tt = t_ref
    n_out = int(np.count_nonzero(out))
    k = int(np.argmax(dev)) if len(dev) else 0
    return {"passed": n_out <= ref.max_outliers, "outliers": n_out, "max_dev": float(dev[k]) if len(dev) else 0.0,
            "t_worst": float(tt[k]) if len(dev) else 0.0, "band": band, "mask": out, "t": tt}


def compare_reference(case, ref: Reference, result: np.ndarray) -> list:
    """One :class:`~bilateral.check.verdict.Verdict` per signal of a reference."""

    missing_signals(ref, result, case)
    golden = read_reference(ref, case)
    out = []
    t = np.asarray(result["time"], float)
    for s in ref.signals:
        name = f"{ref.file.name}:{s}"
        if s not in golden:
            out.append(Verdict(case.name, "reference", name, False, f"{s} is not in {ref.file.name}: "
                               "--update-references writes it"))
            continue
        y = np.asarray(result[s], float)
        c = compare_signal(ref, t, y, golden["time"], golden[s])
        rule = (f"tube dx={ref.dx} dy={ref.dy:g}" if ref.method == "tube"
                else f"abs_tol={ref.abs_tol:g} rel_tol={ref.rel_tol:g}")
        window = (float(golden["time"][0]), float(golden["time"][-1]))
        if c["passed"]:
            msg = f"within the {rule} over [{window[0]:g}, {window[1]:g}] s ({c['outliers']} outliers)"
        else:
            msg = (f"{c['outliers']} samples outside the {rule} over [{window[0]:g}, {window[1]:g}] s "
                   f"(at most {ref.max_outliers}); worst {c['max_dev']:.6g} past the tube at t = {c['t_worst']:.6g} s")
        plot = None
        if not c["passed"]:
            plot = {"t": t, "y": y, "t_ref": golden["time"], "y_ref": golden[s], "band": c["band"],
                    "mask": c["mask"], "t_mask": c["t"], "label": s, "title": f"{s} vs {ref.file.name} ({rule})"}
        out.append(Verdict(case.name, "reference", name, c["passed"], msg, float(c["outliers"]),
                           float(ref.max_outliers), window, None, plot))
    return out


def update_reference(case, ref: Reference, result: np.ndarray) -> list:
    """Write a reference from a run; the lines saying what moved by how much (per signal, the
    largest |change| at the reference's times), or that it is new."""
    missing_signals(ref, result, case)
    data = reference_bytes(result, ref.signals, ref.decimate, ref.file.suffix.lower() == ".parquet")
    lines = []
    old = None
    if ref.file.is_file():
        try:
            old = read_reference(ref, case)
        except ChecksFileError:
            old = None
    if old is None:
        lines.append(f"{case.name}: new reference {ref.file} ({len(ref.signals)} signals)")
    else:
        t_new = np.asarray(result["time"], float)
        for s in ref.signals:
            if s not in old:
                lines.append(f"{case.name}: {ref.file.name}: {s} added")
                continue
            moved = np.abs(np.interp(old["time"], t_new, np.asarray(result[s], float)) - old[s])
            k = int(np.argmax(moved))
            lines.append(f"{case.name}: {ref.file.name}: {s} moved by at most {moved[k]:.6g} (at t = "
                         f"{old['time'][k]:.6g} s)" if moved[k] > 0 else f"{case.name}: {ref.file.name}: {s} unchanged")
    lines.extend(self_check(case, ref, result))
    return [(ref.file, data, lines)]


def self_check(case, ref: Reference, result: np.ndarray) -> list:
    """Warnings when a reference about to be written does not hold the run it comes from (too much
    decimation for its tube: the tube is drawn around the decimated samples)."""
    rows = decimated(result, ref.decimate)
    t = np.asarray(result["time"], float)
    out = []
    for s in ref.signals:
        c = compare_signal(ref, t, np.asarray(result[s], float), np.asarray(rows["time"], float),
                           np.asarray(rows[s], float))
        if not c["passed"]:
            out.append(f"{case.name}: warning: {ref.file.name}: {s}: the new reference does not hold its own run "
                       f"({c['outliers']} outliers, worst {c['max_dev']:.3g} at t = {c['t_worst']:.6g} s): "
                       "widen the tube or decimate less")
    return out
