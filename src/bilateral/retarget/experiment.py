"""The identification experiment: an excitation run through a plant FMU (fmpy), or a measured data file.

Any FMI 2.0 or 3.0 co-simulation plant with a named real input (the torque) and a named real output (the
position) serves: :func:`run_fmu` checks the names against the model description, drives the input with
the held samples of :func:`bilateral.control.identification.excitation` (``fmpy.simulate_fmu`` with an
input signal, one communication step per sample) and returns the output at the communication points.
:func:`read_data` reads the columns of a CSV or Parquet file (pyarrow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _variables(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def check_fmu(path, input_name: str, output_name: str):
    """The model description of ``path``; ValueError (one line) naming what is missing."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such FMU")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises many kinds for a file that is not an FMU
        raise ValueError(f"{path}: not an FMU ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") \
            from None
    if md.coSimulation is None:
        raise ValueError(f"{path}: no co-simulation interface (model exchange only)")
    variables = _variables(md)
    for name, causality in ((input_name, "input"), (output_name, "output")):
        v = variables.get(name)
        if v is None or v.causality != causality:
            have = ", ".join(x.name for x in md.modelVariables if x.causality == causality) or "none"
            raise ValueError(f"{path}: no {causality} variable {name!r} (its {causality}s: {have}); "
                             f"name it with --{causality}")
        if v.type not in ("Real", "Float64", "Float32"):
            raise ValueError(f"{path}: {causality} {name!r} is {v.type}, not a real number")
    return md


def run_fmu(path, input_name: str, output_name: str, u: np.ndarray, dt: float, start_values=None) -> np.ndarray:
    """theta(k dt), k = 0 .. len(u) - 1: the FMU's ``output_name`` at the communication points, with
    ``input_name`` = u(k) held over [k dt, (k+1) dt)."""
    from fmpy import simulate_fmu

    md = check_fmu(path, input_name, output_name)
    n = len(u)
    t = np.arange(n + 1) * dt
    # a held input: each value at both ends of its sample (fmpy takes the later row at a repeated time)
    times = np.repeat(t, 2)[1:-1]
    values = np.repeat(np.asarray(u, float), 2)
    # the FMU's other real inputs held at their start values (fmpy warns about any input left out)
    others = [v for v in md.modelVariables if v.causality == "input" and v.name != input_name
              and v.type in ("Real", "Float64", "Float32")]
    signal = np.zeros(times.size, dtype=[("time", np.float64), (input_name, np.float64)]
                      + [(v.name, np.float64) for v in others])
    signal["time"], signal[input_name] = times, values
    for v in others:
        signal[v.name] = float(v.start) if v.start not in (None, "") else 0.0
    res = simulate_fmu(str(path), model_description=md, start_time=0.0, stop_time=n * dt, step_size=dt,
                       output_interval=dt, input=signal, output=[output_name], start_values=start_values or {},
                       validate=False, record_events=False)
    y = np.asarray(res[output_name], float)
    if y.size < n:
        raise ValueError(f"{path}: the run stopped after {y.size} of {n} samples")
    return y[:n]


TIME_COLUMNS = ("time", "t")
"""A data file's time column, if it has one (or name it with ``time_column``)."""


def read_data(path, u_column: str = "u", theta_column: str = "theta", time_column: str | None = None,
              dt: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """``(u, theta, dt)``: the columns ``u_column`` and ``theta_column`` of a CSV or Parquet file (empty cells
    become NaN).  With a time column (``time_column``, else ``time`` or ``t`` if present) the rows must be evenly
    spaced (a missing row is a gap: ValueError naming where) and ``dt`` is taken from it unless given (then they
    must agree)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such data file")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            table = pq.read_table(path)
        else:
            import pyarrow.csv as pcsv

            table = pcsv.read_csv(path)
    except Exception as exc:
        raise ValueError(f"{path}: not a readable CSV/Parquet table ({str(exc).splitlines()[0]})") from None
    cols = []
    for name in (u_column, theta_column):
        if name not in table.column_names:
            raise ValueError(f"{path}: no column {name!r} (columns: {', '.join(table.column_names)}); "
                             f"name it with --u-column / --theta-column")
        col = table.column(name)
        try:
            cols.append(np.asarray(col.to_numpy(zero_copy_only=False), dtype=float))
        except (TypeError, ValueError):
            raise ValueError(f"{path}: column {name!r} is not numeric") from None
    tname = time_column or next((c for c in TIME_COLUMNS if c in table.column_names), None)
    if time_column and time_column not in table.column_names:
        raise ValueError(f"{path}: no column {time_column!r} (columns: {', '.join(table.column_names)})")
    if tname is not None:
        t = np.asarray(table.column(tname).to_numpy(zero_copy_only=False), dtype=float)
        steps = np.diff(t)
        if t.size < 2 or not np.all(np.isfinite(t)):
            raise ValueError(f"{path}: the time column {tname!r} has missing values")
        step = float(np.median(steps))
        bad = np.nonzero(np.abs(steps - step) > 1e-6 * max(step, 1e-300) + 1e-12)[0]
        if not step > 0 or bad.size:
            k = int(bad[0]) if bad.size else 0
            raise ValueError(f"{path}: the rows are not evenly spaced in {tname!r} (a gap between t = {t[k]:g} and "
                             f"{t[k + 1]:g} s, the step is {step:g} s): fill or cut the gap")
        if dt is not None and abs(dt - step) > 1e-6 * step:
            raise ValueError(f"{path}: --dt {dt:g} s differs from the time column's step {step:g} s")
        dt = step
    if dt is None:
        raise ValueError(f"{path}: no time column ({' or '.join(TIME_COLUMNS)}): give the sample time with --dt")
    return cols[0], cols[1], float(dt)
