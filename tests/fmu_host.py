"""A small fmpy-based host for one FMU instance: set/get by name, logging captured.

Used by the tests and the benchmarks (tests/ on sys.path: ``from fmu_host import Instance``).  Needs fmpy
(imported here, not by the faces).

    with Instance("dist/MotorPlant.fmu") as m:
        m.initialize(K=700.0)
        m.set(u=1.0)
        status = m.step(0.002)          # 0 = OK, 2 = Discard
        theta, = m.get("theta")
        m.messages                      # [(status, category, text), ...] of this instance

Logging: pythonfmu forwards the FMU's messages only when logging is on for
the instance (``loggingOn`` at instantiate, or fmi2SetDebugLogging), so
:class:`Instance` instantiates with ``logging=True`` by default.  fmpy's
logger proxy keeps ONE process-wide target, so every instance here shares a
single capture callback and messages are told apart by instance name.
"""

from __future__ import annotations

import atexit
import itertools
import shutil
import tempfile
from pathlib import Path
from typing import Any, Optional

from bilateral.cosim.fmulog import add_listener, callbacks  # the one process-wide callbacks struct

_counter = itertools.count(1)
_MESSAGES: list[tuple[str, int, str, str]] = []  # (instance, status, category, message)
_EXTRACTED: dict[str, str] = {}
_TMP: list[str] = []

STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]


_HOST_INSTANCES: set = set()  # names of the instances made by Instance (their messages are kept)


def _capture(inst, status, cat, msg):
    if inst in _HOST_INSTANCES:
        _MESSAGES.append((inst, status, cat, msg))


add_listener(_capture)


def extract(fmu: str | Path) -> str:
    """Extract once per process and keep the folder until exit.

    Keeping it matters: a deleted extraction folder leaves the process with a
    cached ``bilateral`` package whose files are gone (see bilateral/fmi/boot.py).
    """
    import fmpy

    key = str(Path(fmu).resolve())
    if key not in _EXTRACTED:
        tmp = tempfile.mkdtemp(prefix="bilateral_fmu_host_")
        _TMP.append(tmp)
        _EXTRACTED[key] = fmpy.extract(key, unzipdir=tmp)
    return _EXTRACTED[key]


@atexit.register
def _cleanup():  # pragma: no cover - process exit
    for tmp in _TMP:
        shutil.rmtree(tmp, ignore_errors=True)


class Instance:
    """One co-simulation instance of an FMU through fmpy's FMU2Slave."""

    def __init__(self, fmu: str | Path, name: Optional[str] = None, logging: bool = True):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = str(fmu)
        self.unzipdir = extract(fmu)
        self.md = read_model_description(self.unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.name = name or f"{self.md.modelName}_{next(_counter)}"
        from bilateral.fmi.preload import before_fmu

        before_fmu()  # load order matters when slycot runs later in the process (see preload.py)
        self.fmu = FMU2Slave(
            guid=self.md.guid, unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name,
        )
        _HOST_INSTANCES.add(self.name)
        self.fmu.instantiate(callbacks=callbacks(), loggingOn=logging)
        self.time = 0.0
        self.start_time = 0.0
        self.steps = 0
        self._freed = False

    # -- by-name access
    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values: Any) -> None:
        for name, value in values.items():
            v = self.vars[name]
            t = "Integer" if v.type == "Enumeration" else v.type
            getattr(self.fmu, "set" + t)([v.valueReference], [value])

    def get(self, *names: str) -> list:
        out = []
        for name in names:
            v = self.vars[name]
            t = "Integer" if v.type == "Enumeration" else v.type
            out.append(getattr(self.fmu, "get" + t)([v.valueReference])[0])
        return out

    # -- calling sequence
    def initialize(self, start_time: float = 0.0, stop_time: Optional[float] = None, **values: Any) -> None:
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()
        self.time = self.start_time = start_time
        self.steps = 0

    def step(self, h: float) -> int:
        """doStep(time, h); return the fmi2Status (2 = Discard) instead of raising."""
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        except FMICallException as exc:
            return exc.status
        self.steps += 1
        self.time = self.time + h  # the same arithmetic as the FMU's own clock
        return 0

    def drive(self, inputs_at, k0: int, k1: int, outputs, h: float) -> list:
        """Steps ``k0 .. k1 - 1``: set ``inputs_at(k)``, step ``h`` (which must be OK), get ``outputs``; the rows."""
        rows = []
        for k in range(k0, k1):
            self.set(**inputs_at(k))
            assert self.step(h) == 0
            rows.append(self.get(*outputs))
        return rows

    @property
    def messages(self) -> list[tuple[int, str, str]]:
        return [(s, c, m) for (i, s, c, m) in _MESSAGES if i == self.name]

    def text(self) -> str:
        return "\n".join(f"[{STATUS[s]}] {m}" for s, c, m in self.messages)

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            self.fmu.freeInstance()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.free()


def assert_state_round_trip(fmu, m: Instance, drive, k0: int, k1: int) -> None:
    """From ``m`` as it stands: its FMU state saved (and serialized), ``drive(m, k0, k1)``'s rows, the state
    restored, the same rows again; and in a fresh instance of ``fmu`` given the deserialized state, the same
    rows a third time (bit for bit: the rows are compared as Python floats)."""
    st = m.fmu.getFMUstate()
    blob = m.fmu.serializeFMUstate(st)
    t1 = m.time
    first = drive(m, k0, k1)
    m.fmu.setFMUstate(st)
    m.fmu.freeFMUstate(st)  # FMI: free every state before the instance
    m.time = t1
    assert drive(m, k0, k1) == first
    with Instance(fmu) as other:
        s2 = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(s2)
        other.fmu.freeFMUstate(s2)
        other.time = t1
        assert drive(other, k0, k1) == first
