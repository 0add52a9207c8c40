"""The values of a run and its rows: the value tables the step loops read and write, the chunk
buffer of recorded rows, and the structured arrays handed to the sink."""

from __future__ import annotations

import os
from ctypes import c_double, c_int
from typing import Optional

import numpy as np

from .plan import Slots

_DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.bool_, "String": object}


def result_dtype(values: Slots) -> np.dtype:
    """``time`` then one field per column."""
    return np.dtype([("time", np.float64)] + [(s.column, _DTYPES[s.type]) for s in values.columns])


class Tables:
    """The current values (``V``, ``VI``, ``VS``: see :class:`bilateral.cosim.plan.Slot`) and the
    buffer of the rows not yet handed to the sink (``R``, ``RI``, ``RS``; ``Vn``, ``VIn`` are numpy
    views of ``V``, ``VI`` for copying a row in one assignment)."""

    def __init__(self, values: Slots, capacity: int):
        self.values = values
        self.V = (c_double * max(1, values.n_real))()
        self.VI = (c_int * max(1, values.n_int))()
        self.VS: list = [""] * values.n_str
        self.Vn = np.ctypeslib.as_array(self.V)[: values.n_real]
        self.VIn = np.ctypeslib.as_array(self.VI)[: values.n_int]
        self.capacity = capacity
        self.R = np.empty((capacity, values.n_real), dtype=np.float64)
        self.RI = np.empty((capacity, values.n_int), dtype=np.int32)
        self.RS: list = []

    def table(self, name: str):
        return getattr(self, name)

    def record(self, row: int) -> None:
        """The current values into buffer row ``row``."""
        if self.values.n_real:
            self.R[row] = self.Vn
        if self.values.n_int:
            self.RI[row] = self.VIn
        if self.values.n_str:
            self.RS.append(list(self.VS))

    def rows(self, m: int, t0: float, h: float, first: int) -> np.ndarray:
        """Rows ``first .. first + m - 1`` of the run from the buffer's first ``m`` rows."""
        m = max(0, m)
        out = np.zeros(m, dtype=result_dtype(self.values))
        out["time"] = t0 + np.arange(first, first + m) * h
        R, RI, RS = self.R, self.RI, self.RS
        for s in self.values.columns:
            if s.table == "V":
                out[s.column] = R[:m, s.index]
            elif s.table == "VI":
                out[s.column] = RI[:m, s.index] != 0 if s.type == "Boolean" else RI[:m, s.index]
            else:
                out[s.column] = [row[s.index] for row in RS[:m]]
        return out


class Collect:
    """The default sink: keeps every chunk; ``result()`` joins them."""

    def __init__(self):
        self.chunks: list = []
        self.dtype = None

    def start(self, dtype) -> None:
        self.dtype = dtype

    def write(self, chunk: np.ndarray) -> None:
        self.chunks.append(chunk)

    def result(self) -> np.ndarray:
        if not self.chunks:
            return np.zeros(0, dtype=self.dtype)
        return self.chunks[0] if len(self.chunks) == 1 else np.concatenate(self.chunks)


def available_memory() -> Optional[int]:
    """Bytes of memory available to a new allocation (MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def result_units(system, result: np.ndarray) -> dict:
    """{column: unit or None} from the modelDescriptions ('s' for time)."""
    out = {"time": "s"}
    for name in result.dtype.names[1:]:
        comp, var = system.resolve(name)
        out[name] = comp.unit(var)
    return out

