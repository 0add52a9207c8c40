"""FMI 3.0 co-simulation FMUs in the master: fmpy's ``FMU3Slave`` with the FMI 2.0 calls the master makes.

The master is written against FMI 2.0 (``setReal``, ``setupExperiment``, ``fmi2FreeInstance``, ...).
An FMI 3.0 FMU enters it at two places only: :func:`fmi2_types` gives its model variables the FMI 2.0
type names when the system is loaded (``Float64`` -> ``Real``, ``Int32`` -> ``Integer``; an
``Enumeration`` stays one), and :class:`FMI3Instance` maps each call the master makes onto the
FMI 3.0 API:

- ``setReal``/``getReal`` -> ``fmi3SetFloat64``/``fmi3GetFloat64``;
- ``setInteger``/``getInteger`` -> ``fmi3SetInt32``/``fmi3GetInt32``, and ``fmi3SetInt64``/``fmi3GetInt64``
  for the value references of Enumeration variables (FMI 3.0 sets an Enumeration as an Int64);
- ``setupExperiment(startTime, stopTime)`` is kept for ``enterInitializationMode``, which FMI 3.0 gives
  the times to;
- ``doStep(t, h)`` -> ``fmi3DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)``; a refused step is
  fmi3Discard, raised as fmpy's ``FMICallException`` like the FMI 2.0 one;
- the log messages go to the master's log under the instance's name (an FMI 3.0 log callback carries no
  instance name: each instance gets its own callback).

Only the variable types FMI 2.0 has are supported (Float64, Int32, Boolean, String, Enumeration); a
system with another type is refused when it is loaded.  Status names in the master's messages stay
FMI 2.0's (``fmi2Discard``): the two standards number them alike.
"""

from __future__ import annotations

from fmpy.fmi3 import FMU3Slave

from .errors import CosimError

#: FMI 3.0 type -> the FMI 2.0 type name the master uses
FMI2_TYPE = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
             "Enumeration": "Enumeration"}


def is_fmi3(md) -> bool:
    return str(md.fmiVersion).startswith("3.")


def fmi2_types(md, where: str) -> None:
    """Give the model variables of an FMI 3.0 model description the FMI 2.0 type names (in place)."""
    for v in md.modelVariables:  # (the independent variable too: a Float64)
        t = FMI2_TYPE.get(v.type)
        if t is None:
            raise CosimError(f"{where}: variable {v.name} is an FMI 3.0 {v.type}; the master handles "
                             f"{', '.join(FMI2_TYPE)} only")
        if getattr(v, "dimensions", None):
            raise CosimError(f"{where}: variable {v.name} is an array; the master handles scalars only")
        v.type = t


class FMI3Instance(FMU3Slave):
    """An FMI 3.0 co-simulation instance answering the master's FMI 2.0 calls (see the module)."""

    def __init__(self, model_description, **kwargs):
        super().__init__(**kwargs)
        self.enumerations = frozenset(v.valueReference for v in model_description.modelVariables
                                      if v.type == "Enumeration")
        self._experiment = (0.0, None)

    def instantiate(self, callbacks=None, loggingOn: bool = False) -> None:  # noqa: N803 (fmpy's names)
        from .fmulog import dispatch

        name = self.instanceName.encode("utf-8")

        def log(env, status, category, message):
            dispatch(None, name, status, category, message)

        super().instantiate(loggingOn=loggingOn, logMessage=log)

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None) -> None:  # noqa: N802,N803
        self._experiment = (startTime, stopTime)

    def enterInitializationMode(self, tolerance=None, startTime=None, stopTime=None) -> None:  # noqa: N802,N803
        t0, t1 = self._experiment
        super().enterInitializationMode(tolerance=tolerance, startTime=t0 if startTime is None else startTime,
                                        stopTime=t1 if stopTime is None else stopTime)

    def setReal(self, vr, values) -> None:  # noqa: N802
        self.setFloat64(vr, values)

    def getReal(self, vr) -> list:  # noqa: N802
        return self.getFloat64(vr)

    def setInteger(self, vr, values) -> None:  # noqa: N802
        for enum, lo, hi in self._runs(vr):  # one call per run of one type, in the order given
            (self.setInt64 if enum else self.setInt32)(list(vr[lo:hi]), list(values[lo:hi]))

    def getInteger(self, vr) -> list:  # noqa: N802
        out: list = []
        for enum, lo, hi in self._runs(vr):
            out += (self.getInt64 if enum else self.getInt32)(list(vr[lo:hi]))
        return out

    def _runs(self, vr) -> list:
        """``(is Enumeration, lo, hi)``: the value references cut into runs of one FMI 3.0 type."""
        runs: list = []
        for i, r in enumerate(vr):
            enum = r in self.enumerations
            if runs and runs[-1][0] == enum:
                runs[-1][2] = i + 1
            else:
                runs.append([enum, i, i + 1])
        return runs

    def doStep(self, currentCommunicationPoint, communicationStepSize,  # noqa: N802,N803
               noSetFMUStatePriorToCurrentPoint=True):
        return super().doStep(currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)

    def fmi2FreeInstance(self, component) -> None:  # noqa: N802 (the pool's call)
        self.fmi3FreeInstance(component)
