"""Results: CSV or Parquet streamed to disk with a JSON sidecar, and plots with pluggable layouts.

Writing (:class:`ResultWriter`, used by ``bilateral simulate --output`` and :func:`write_csv`):
the rows arrive in chunks as the run goes and go straight to a unique hidden temporary file
next to the output (``.OUT.XXXXXXXX.part``), so memory stays flat whatever the run's length.
``finish`` writes the sidecar and moves both into place with :func:`os.replace` (atomic); an
exclusive lock (:class:`bilateral.cosim.outputs.OutputLock`) refuses a second run on the same
output.  A run killed with SIGKILL leaves its temporary file: a CSV readable up to its last
complete line, or for Parquet an Arrow IPC stream readable up to its last complete chunk
(:func:`read_result` reads both).

CSV: one header row ``time,component.variable,...``, then one row per communication point.
Reals are written as the shortest text that reads back as the same double (pyarrow's CSV writer,
native code; Python's repr in a file with Strings), Integers as integers, Booleans as 0/1, Strings
quoted when needed.

Parquet (``OUT.parquet``, pyarrow's ``ParquetWriter``): one column per signal (float64, int32,
bool, string), row groups of up to 65 536 rows, the sidecar's document also in the file's
key-value metadata (key ``bilateral-cosim-result``).  During the run the chunks go to an Arrow
IPC stream (``.OUT.XXXXXXXX.arrows``), converted chunk by chunk at the end.

Sidecar (``OUT.csv.json`` / ``OUT.parquet.json``, same name plus ``.json``)::

    {"format": "bilateral-cosim-result/1", "data": "OUT.csv", "csv": "OUT.csv",
     "rows": 30001, "complete": true,       # false: the run stopped early (see run.stopped)
     "checksum": {"sha256": "...", "bytes": 16048814},   # of the data file it describes
     "units": {"time": "s", "plant.theta": "rad", "controller.status": null, ...},
     "columns": [{"name": "plant.theta", "type": "Real", "unit": "rad",
                  "causality": "output", "description": "..."}, ...],
     "run": {...}}      # what produced it: SSP, coupling, step, start/stop, stop reason

The data file is replaced first, then its sidecar (an old sidecar is removed before), so a
reader that finds both compares the checksum: :func:`read_csv` refuses a sidecar that
describes another file.  Units are the modelDescription's unit names (``unit`` or the
declaredType's); ``null`` when the FMU declares none.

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
import hashlib
import importlib
import io
import json
import os
import re
from pathlib import Path
from typing import Callable, Iterable, Optional, Union

import numpy as np

from .errors import CosimError
from .outputs import OutputLock, output_target, remove, temporary

FORMAT = "bilateral-cosim-result/1"
PARQUET_KEY = b"bilateral-cosim-result"
ROW_GROUP = 65536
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


def _csv_bytes(chunk: np.ndarray):
    """The CSV lines of ``chunk`` (no header), bytes or a bytes-like pyarrow Buffer.  Numbers:
    formatted in native code by pyarrow's CSV writer, Reals as the shortest text that reads back as
    the same double (Arrow's double-conversion ``ToShortest``: ``0.1``, ``1e-7``, ``-0``, ``nan``,
    ``inf``; a test reads every value back bit for bit), Booleans as 0/1.  A chunk with Strings:
    ``csv.writer`` of ``_fmt`` cells (Python's repr for Reals, the quoting of the csv module)."""
    if any(chunk.dtype[n].kind == "O" for n in chunk.dtype.names):  # strings: csv quoting
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for row in chunk.tolist():
            w.writerow([_fmt(v) for v in row])
        return buf.getvalue().encode("utf-8")
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    cols = [_arrow(chunk[n].view(np.uint8) if chunk.dtype[n].kind == "b" else chunk[n]) for n in chunk.dtype.names]
    out = pa.BufferOutputStream()
    pa_csv.write_csv(pa.Table.from_arrays(cols, names=[f"c{j}" for j in range(len(cols))]), out,
                     pa_csv.WriteOptions(include_header=False, batch_size=max(1, len(chunk))))
    return out.getvalue()  # (a pyarrow Buffer: written and hashed without a copy into bytes)


def _arrow(values: np.ndarray, typ=None):
    """A column of numbers or Booleans as a pyarrow array (no nulls) made from its bytes: ``pa.array``
    would give the same array but import numpy.ma to ask whether it is a masked one (10 ms of a
    short run)."""
    import pyarrow as pa

    typ = typ if typ is not None else pa.from_numpy_dtype(values.dtype)
    if values.dtype.kind == "b":  # Arrow's Booleans are bits
        data = np.packbits(values, bitorder="little")
    else:
        data = np.ascontiguousarray(values, dtype=typ.to_pandas_dtype())
    return pa.Array.from_buffers(typ, len(values), [None, pa.py_buffer(data)])


def _np_type(dt) -> str:
    if dt.kind == "f":
        return "Real"
    if dt.kind == "b":
        return "Boolean"
    if dt.kind in "iu":
        return "Integer"
    return "String"


def _columns(dtype, system=None, units: Optional[dict] = None) -> list:
    """The sidecar's column entries (name, unit, type; causality and description from the FMU)."""
    names = list(dtype.names)
    if units is None:
        units = {"time": "s"}
        if system is not None:
            for name in names[1:]:
                comp, var = system.resolve(name)
                units[name] = comp.unit(var)
    cols = []
    for name in names:
        entry = {"name": name, "unit": units.get(name, "s" if name == "time" else None)}
        if name == "time":
            entry["type"] = "Real"
        elif system is not None:
            comp, var = system.resolve(name)
            v = comp.variables[var]
            entry.update(type=v.type, causality=v.causality, description=v.description)
        else:
            entry["type"] = _np_type(dtype[name])
        cols.append(entry)
    return cols


def _arrow_schema(dtype):
    import pyarrow as pa

    types = {"f": pa.float64(), "b": pa.bool_(), "O": pa.string()}
    return pa.schema([(n, types.get(dtype[n].kind, pa.int32() if dtype[n].itemsize <= 4 else pa.int64()))
                      for n in dtype.names])


class ResultWriter:
    """Stream a run's rows to ``path`` (CSV, or Parquet when it ends in ``.parquet``).

    ``ResultWriter(path, system=None, units=None, inputs=(), sidecar=True)`` checks the target
    (:func:`bilateral.cosim.outputs.output_target`: never an input of the run, a read-only file
    or something that is not a regular file; a symlink's target is written) and takes the
    output's lock; both raise :class:`CosimError` before anything runs.  Then ``start(dtype)``,
    ``write(chunk)`` (each chunk flushed to the OS: a killed run keeps every chunk but the one
    being written), and ``finish(meta, complete)`` (sidecar, atomic replace, lock released;
    returns the path) or ``abort()`` (temporary files removed, lock released).  It is the
    ``sink`` of :func:`bilateral.cosim.simulate_system`.
    """

    def __init__(self, path, system=None, units: Optional[dict] = None, inputs: Iterable = (),
                 sidecar: bool = True):
        self.path = Path(path)
        self.parquet = self.path.suffix.lower() == ".parquet"
        self.system, self.units, self.sidecar = system, units, sidecar
        self.target = output_target(self.path, inputs)
        if sidecar:
            output_target(sidecar_path(self.path), inputs, what="sidecar")
        self.lock = OutputLock(self.target)
        self.rows = 0
        self.dtype = None
        self._fh = self._ipc = None
        self._hash = hashlib.sha256()
        self._bytes = 0
        self._tmp: list = []
        try:
            self.part = self._temp(".arrows" if self.parquet else ".part")
        except BaseException:
            self.lock.release()
            raise

    def _temp(self, suffix: str) -> Path:
        p = temporary(self.target, suffix)
        self._tmp.append(p)
        return p

    def _oserror(self, exc: OSError):
        return CosimError(f"{self.path}: cannot write ({exc.strerror or exc})")

    # -- sink protocol
    def start(self, dtype) -> None:
        self.dtype = np.dtype(dtype)
        try:
            if self.parquet:
                import pyarrow as pa

                self._schema = _arrow_schema(self.dtype)
                self._fh = pa.OSFile(str(self.part), "wb")
                self._ipc = pa.ipc.new_stream(self._fh, self._schema)
            else:
                self._fh = open(self.part, "wb")
                buf = io.StringIO()
                csv.writer(buf, lineterminator="\n").writerow(list(self.dtype.names))
                self._put(buf.getvalue().encode("utf-8"))
        except OSError as exc:
            raise self._oserror(exc)

    def _put(self, data) -> None:
        self._fh.write(data)
        self._fh.flush()
        self._hash.update(data)
        self._bytes += len(data)

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        try:
            if self.parquet:
                import pyarrow as pa

                schema = self._schema
                arrays = [_arrow(chunk[n], schema.field(n).type) if chunk.dtype[n].kind != "O"
                          else pa.array(chunk[n].tolist(), type=schema.field(n).type) for n in chunk.dtype.names]
                self._ipc.write_batch(pa.RecordBatch.from_arrays(arrays, schema=schema))
                self._fh.flush()
            else:
                self._put(_csv_bytes(chunk))
        except OSError as exc:
            raise self._oserror(exc)
        self.rows += len(chunk)

    # -- the end
    def _doc(self, meta: Optional[dict], complete: bool) -> dict:
        cols = _columns(self.dtype, self.system, self.units)
        doc = {"format": FORMAT, "data": self.target.name}
        if not self.parquet:
            doc["csv"] = self.target.name
        doc.update(rows=self.rows, complete=bool(complete), units={c["name"]: c["unit"] for c in cols},
                   columns=cols, run=meta or {})
        return doc

    def finish(self, meta: Optional[dict] = None, complete: bool = True) -> Path:
        """Close, write the sidecar, move the files into place (atomic replace); returns the path."""
        try:
            doc = self._doc(meta, complete)
            if self.parquet:
                data = self._to_parquet(doc)
            else:
                self._fh.close()
                data = self.part
            doc["checksum"] = {"sha256": self._hash.hexdigest(), "bytes": self._bytes}
            side = sidecar_path(self.target)
            stmp = None
            if self.sidecar:
                stmp = self._temp(".json")
                stmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
                _fsync(stmp)
            _fsync(data)
            os.chmod(data, 0o666 & ~_umask())
            if self.sidecar:
                remove(side)  # no moment where an old sidecar sits next to the new data
            os.replace(data, self.target)
            if stmp is not None:
                os.chmod(stmp, 0o666 & ~_umask())
                os.replace(stmp, side)
        except OSError as exc:
            self.abort()
            raise self._oserror(exc)
        except BaseException:
            self.abort()
            raise
        self._cleanup()
        return self.path

    def _to_parquet(self, doc: dict) -> Path:
        """The IPC stream of the run, converted chunk by chunk into a Parquet file."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._ipc.close()
        self._fh.close()
        out = self._temp(".parquet")
        schema = _arrow_schema(self.dtype).with_metadata({PARQUET_KEY: json.dumps(doc).encode("utf-8")})
        with pa.memory_map(str(self.part)) as src, pq.ParquetWriter(str(out), schema) as w:
            pending, n = [], 0
            for batch in pa.ipc.open_stream(src):
                pending.append(batch)
                n += batch.num_rows
                if n >= ROW_GROUP:
                    w.write_table(pa.Table.from_batches(pending, schema=schema), row_group_size=ROW_GROUP)
                    pending, n = [], 0
            if pending or not self.rows:
                w.write_table(pa.Table.from_batches(pending, schema=schema), row_group_size=ROW_GROUP)
        with open(out, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                self._hash.update(block)
                self._bytes += len(block)
        return out

    def abort(self) -> None:
        """Remove the temporary files and release the lock (the previous output stays)."""
        for fh in (self._ipc, self._fh):
            try:
                if fh is not None:
                    fh.close()
            except Exception:
                pass
        self._cleanup()

    def _cleanup(self) -> None:
        for p in self._tmp:
            remove(p)
        self._tmp = []
        self.lock.release()


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_csv(path, result: np.ndarray, system=None, units: Optional[dict] = None,
              meta: Optional[dict] = None, sidecar: bool = True, inputs: Iterable = ()) -> Path:
    """Write ``result`` as CSV (+ ``path + '.json'`` with units and ``meta``); returns the path.
    (A ``.parquet`` path writes Parquet.)  See :class:`ResultWriter` for the rules."""
    w = ResultWriter(path, system, units=units, inputs=inputs, sidecar=sidecar)
    try:
        w.start(result.dtype)
        for i in range(0, len(result), ROW_GROUP):
            w.write(result[i:i + ROW_GROUP])
    except BaseException:
        w.abort()
        raise
    stopped = (meta or {}).get("stopped")
    return w.finish(meta, complete=not stopped)


def _check_sidecar(path: Path, doc: dict, data: bytes) -> None:
    ck = doc.get("checksum")
    if not ck:
        return
    if ck.get("bytes") != len(data) or ck.get("sha256") != hashlib.sha256(data).hexdigest():
        raise CosimError(f"{sidecar_path(path)} does not describe {path} (checksum differs: the data "
                         "were replaced or edited after it was written); remove the sidecar to read the "
                         "data without it")


_CONV = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": lambda s: s == "1", "String": str}
_NPT = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_,
        "String": object}


def read_csv(path) -> np.ndarray:
    """Read a CSV written by :func:`write_csv` (types from the sidecar when present; a sidecar
    whose checksum does not match is refused).  A last line without its newline (a killed run's
    temporary file) is dropped."""
    path = Path(path)
    types = {}
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CosimError(f"{path}: cannot read ({exc.strerror})")
    side = sidecar_path(path)
    if side.is_file():
        doc = json.loads(side.read_text(encoding="utf-8"))
        _check_sidecar(path, doc, data)
        types = {c["name"]: c.get("type", "Real") for c in doc.get("columns", [])}
    text = data.decode("utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        raise CosimError(f"{path}: empty CSV")
    names, body = rows[0], rows[1:]
    dtype = [(n, _NPT[types.get(n, "Real")]) for n in names]
    out = np.zeros(len(body), dtype=dtype)
    for j, n in enumerate(names):
        c = _CONV[types.get(n, "Real")]
        out[n] = [c(r[j]) for r in body]
    return out


def _from_arrow(table) -> np.ndarray:
    kinds = {"double": np.float64, "int32": np.int32, "int64": np.int64, "bool": np.bool_}
    dtype = [(f.name, kinds.get(str(f.type), object)) for f in table.schema]
    out = np.zeros(table.num_rows, dtype=dtype)
    for f in table.schema:
        col = table.column(f.name)
        out[f.name] = col.to_numpy(zero_copy_only=False) if str(f.type) in kinds else col.to_pylist()
    return out


def read_result(path) -> np.ndarray:
    """Read a result: CSV, Parquet, or a killed run's temporary file (``.part`` CSV, ``.arrows``
    IPC stream: every complete chunk)."""
    path = Path(path)
    name = path.name.lower()
    if name.endswith(".parquet"):
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(str(path))
        except (OSError, ValueError) as exc:
            raise CosimError(f"{path}: not a readable Parquet file ({exc})")
        side = sidecar_path(path)
        if side.is_file():
            _check_sidecar(path, json.loads(side.read_text(encoding="utf-8")), path.read_bytes())
        return _from_arrow(table)
    if name.endswith(".arrows"):
        import pyarrow as pa

        batches = []
        try:
            with pa.memory_map(str(path)) as src:
                reader = pa.ipc.open_stream(src)
                schema = reader.schema
                while True:
                    try:
                        batches.append(reader.read_next_batch())
                    except StopIteration:
                        break
                    except (OSError, ValueError, pa.ArrowInvalid):  # the chunk being written
                        break
        except (OSError, ValueError, pa.ArrowInvalid) as exc:
            raise CosimError(f"{path}: not a readable Arrow IPC stream ({exc})")
        return _from_arrow(pa.Table.from_batches(batches, schema=schema))
    return read_csv(path)


# -------------------------------------------------------------------- plots
PLOT_ROWS = 20000


class Decimated:
    """A run's sink for a plot: at most ``max_rows`` evenly spaced rows (every k-th row, k
    doubling as the run grows) and the last row, so memory stays flat whatever the run's length
    (``bilateral simulate --plot``).  Up to ``max_rows`` rows every row is kept.  ``result()``
    gives them as one array."""

    def __init__(self, max_rows: Optional[int] = None):
        self.max_rows = max(2, int(PLOT_ROWS if max_rows is None else max_rows))
        self.dtype = None
        self.k, self.n = 1, 0
        self._rows: list = []  # (global row indices, rows), every index a multiple of k
        self._count = 0
        self._last = None

    def start(self, dtype) -> None:
        self.dtype = np.dtype(dtype)

    def write(self, chunk: np.ndarray) -> None:
        if not len(chunk):
            return
        idx = np.arange(self.n, self.n + len(chunk), dtype=np.int64)
        keep = idx % self.k == 0
        self._rows.append((idx[keep], chunk[keep].copy()))
        self._count += int(keep.sum())
        self._last = (idx[-1], chunk[-1:].copy())
        self.n += len(chunk)
        while self._count > self.max_rows:  # every other kept row goes: k doubles
            self.k *= 2
            idx_all = np.concatenate([i for i, _ in self._rows])
            rows_all = np.concatenate([r for _, r in self._rows])
            keep = idx_all % self.k == 0
            self._rows = [(idx_all[keep], rows_all[keep])]
            self._count = int(keep.sum())

    def result(self) -> np.ndarray:
        if not self._rows:
            return np.zeros(0, dtype=self.dtype)
        idx = np.concatenate([i for i, _ in self._rows])
        rows = np.concatenate([r for _, r in self._rows])
        if self._last is not None and (not len(idx) or idx[-1] != self._last[0]):
            rows = np.concatenate([rows, self._last[1]])
        return rows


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
