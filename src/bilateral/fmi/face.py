"""FmuFace: the shared FMI face on top of ``pythonfmu.Fmi2Slave``.

A face subclass declares its variables once (``variables = declare(...)``)
and implements a few model hooks; this class does everything FMI:

- registers the declaration with pythonfmu (value reference = position);
- stores every variable's value in ``self.values`` (name -> value) and answers
  ``get_*``/``set_*`` from there, checking the calling sequence, finiteness,
  min/max, enumeration range and ``fixed`` parameters in one place;
- builds the pure-Python model at ``exit_initialization_mode`` (hook
  ``setup``), computes the outputs at the start time (hook ``start``) and
  advances it in ``do_step`` (hook ``step``);
- enforces an optional fixed communication step (a parameter) or a constant
  step (the first step latched);
- saves and restores the *whole* state through pythonfmu's state hooks
  (``_get_fmu_state``/``_set_fmu_state``/``_fmu_state_to_bytes``/
  ``_fmu_state_from_bytes``), including the model's hidden state from the
  hook ``get_state``/``set_state``;
- never lets a Python exception escape into pythonfmu's C++ layer (an escaped
  exception makes pythonfmu release the instance twice and the host crashes
  later in garbage collection).

The getters and setters are :class:`bilateral.fmi.access.ValueAccess`, the FMU
state :class:`bilateral.fmi.fmu_state.FmuState` (mixed in); the metaclass that
keeps pythonfmu from leaking a class per instantiation is
:class:`bilateral.fmi.class_reuse.OneClassPerModule`; the calling-sequence
modes are :mod:`bilateral.fmi.modes`.

What pythonfmu 0.7.0 maps return values to (``PySlaveInstance.cpp``,
``fmi2.cpp``): only ``do_step`` has a meaningful return value -- truthy ->
fmi2OK, falsy -> fmi2Discard (and ``fmi2GetBooleanStatus(fmi2Terminated)``
turns true for good).  Every other callback returns fmi2OK whatever it
returns, or fmi2Fatal if an exception escapes.  fmi2Error is unreachable from
Python.  So a refusal that FMI would answer with fmi2Error is logged with
status error at once and makes the next ``doStep`` return fmi2Discard.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import traceback
from pathlib import Path
from typing import Any, ClassVar, Optional

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .access import ValueAccess
from .class_reuse import OneClassPerModule
from .fmu_state import FmuState
from .modes import DEFAULT, ERROR, INIT_MODE, INSTANTIATED, STEP_COMPLETE, STEP_FAILED, TERMINATED
from .variables import Var, Variables

#: name of the file that the build (bilateral.build.python_edition) writes into each FMU's resources
BUILD_INFO = "bilateral_fmu_build.json"

_PYFMU_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_MAX_MSG = 1500  # fmpy's logger proxy formats into a 2048-byte buffer
#: digest of the host's ``bilateral`` package per folder, computed at the first instantiation
#: (the package a process imported does not change under it)
_HOST_DIGESTS: dict = {}


def _fmi_call(call: str, allowed: tuple):
    """A pythonfmu callback: refused with a logged reason outside the ``allowed`` modes, and no exception
    escapes it (an escaping one crashes the host later: docs/fmi.md)."""
    def wrap(method):
        @functools.wraps(method)
        def guarded(self, *args, **kwargs):
            try:
                if self._sequence_error(call, allowed):
                    return None
                return method(self, *args, **kwargs)
            except BaseException as exc:
                self._fault(call, exc)
        return guarded
    return wrap


class FmuFace(ValueAccess, FmuState, Fmi2Slave, metaclass=OneClassPerModule):
    """Base class of every bilateral FMU face.  See the module docstring.

    Class attributes a face sets:

    ``variables``        the declaration (:func:`bilateral.fmi.declare`)
    ``model_name``       model name / modelIdentifier / FMU file name
    ``description``      one line for the modelDescription
    ``fixed_step_parameter``  name of a parameter the communication step
                         must equal (or override :meth:`fixed_step`)
    ``constant_step``    the first step size is latched; other sizes refused
    ``default_experiment``  pythonfmu DefaultExperiment

    Hooks a face implements (plain Python, may raise ValueError with a
    message naming the parameter; the face turns that into a refusal):

    ``setup()``          build the model objects from ``self.values``
    ``start()``          write the outputs at the start time into ``self.values``
    ``step(t, h)``       advance the model from t to t+h with the inputs in
                         ``self.values`` held, write the outputs at t+h
    ``get_state()`` / ``set_state(s)``  every hidden state (JSON-able)
    ``check_step(h)``    step-dependent parameter rules, called at the first step
    ``check_parameters()`` model rules across parameters at exit of initialization
    ``retune(names)``    apply tunable parameters set after initialization
    ``build_hook(ctx)``  classmethod, build time only (see bilateral.build.products)
    """

    variables: ClassVar[Variables]
    model_name: ClassVar[Optional[str]] = None
    description: ClassVar[Optional[str]] = None
    author: ClassVar[Optional[str]] = "bilateral project"
    license: ClassVar[Optional[str]] = "MIT"
    version: ClassVar[Optional[str]] = None
    fixed_step_parameter: ClassVar[Optional[str]] = None
    constant_step: ClassVar[bool] = False
    default_experiment: ClassVar[Optional[DefaultExperiment]] = DefaultExperiment(
        start_time=0.0, stop_time=1.0, step_size=0.002
    )
    #: relative tolerance on step sizes and communication points
    time_tolerance: ClassVar[float] = 1e-9

    # ------------------------------------------------------------------ setup
    def __init__(self, **kwargs):
        # Everything in here is guarded too: an exception escaping __init__
        # makes fmi2Instantiate fail (and Reset would crash the host).
        try:
            super().__init__(**kwargs)
        except BaseException as exc:  # pragma: no cover - pythonfmu's own init
            self.vars = {}
            self.log_queue = []
            self.instance_name = str(kwargs.get("instance_name"))
            self.resources = kwargs.get("resources")
            self._broken = f"Fmi2Slave.__init__ failed: {exc!r}"
        else:
            self._broken = None
        cls = type(self)
        self.modelName = cls.model_name or cls.__name__
        self.values: dict[str, Any] = {}
        self.mode = INSTANTIATED
        self.time = 0.0
        self.stop_time: Optional[float] = None
        self.latched_step: Optional[float] = None
        self._step_ref: Optional[float] = None
        self.first_step_done = False
        self.built = False
        self._dirty = True
        self._rejected: dict[str, str] = {}  # variable -> reason (sticky until a valid set)
        self._errors: list[str] = []  # refusals not tied to a value (calling sequence, init)
        self._retuned: set[str] = set()
        self._specs: dict[int, Var] = {}
        self._free_real_inputs: dict[int, str] = {}  # Real inputs without min/max: vr -> name
        self._names: dict[int, str] = {}
        # vr -> name per pythonfmu type: the getters' fast paths serve only variables of the
        # requested type (anything else takes the checked path, which refuses it)
        self._real_names: dict[int, str] = {}
        self._int_names: dict[int, str] = {}
        # tuple(vrs) -> generated accessor (None: not for the fast path), built at first use
        self._real_getters: dict = {}
        self._int_getters: dict = {}
        self._real_setters: dict = {}
        self.build_info: dict[str, Any] = {}
        try:
            self._register()
            self._read_build_info()
            self._check_bundle()
        except BaseException as exc:
            self._fault("instantiate", exc)
        if self._broken:
            self._fail(self._broken)

    def _register(self) -> None:
        decl = type(self).variables
        for vr, var in enumerate(decl):
            self.values[var.name] = var.start if var.start is not None else DEFAULT[var.type]
            self._specs[vr] = var
            if var.causality == "input" and var.type == "Real" and var.min is None and var.max is None:
                self._free_real_inputs[vr] = var.name
            self._names[vr] = var.name
            if var.pythonfmu_type == "Real":
                self._real_names[vr] = var.name
            elif var.pythonfmu_type == "Integer":
                self._int_names[vr] = var.name
            kwargs = dict(
                causality=getattr(Fmi2Causality, var.causality),
                variability=getattr(Fmi2Variability, var.variability),
                description=var.description or None,
                getter=(lambda n=var.name: self.values[n]),
                setter=(lambda x, n=var.name: self.values.__setitem__(n, x)),
            )
            if var.initial is not None:
                kwargs["initial"] = getattr(Fmi2Initial, var.initial)
            pv = _PYFMU_CLASS[var.pythonfmu_type](var.name, **kwargs)
            self.register_variable(pv, nested=False)
            if pv.value_reference != vr:  # pragma: no cover - pythonfmu invariant
                raise RuntimeError(f"{var.name}: value reference {pv.value_reference} != {vr}")

    def _read_build_info(self) -> None:
        """Start values computed at build time (build hook) override the declaration."""
        if not self.resources:
            return
        path = Path(self.resources) / BUILD_INFO
        if not path.is_file():
            return
        self.build_info = json.loads(path.read_text(encoding="utf-8"))
        decl = type(self).variables
        for name, value in self.build_info.get("start", {}).items():
            var = decl[name]
            reason = var.check_value(value)
            if reason:
                raise ValueError(f"build-time start value of {name}: {reason}")
            self.values[name] = var.coerce(value)

    def _check_bundle(self) -> None:
        """Warn when the host's ``bilateral`` (not the bundled copy) runs this FMU
        and its sources differ from the ones the FMU was built from."""
        digest = self.build_info.get("bundle_digest")
        if not digest or not self.resources:
            return
        import bilateral

        from .bundle import package_digest

        here = Path(bilateral.__file__).resolve().parent
        bundled = (Path(self.resources) / "bilateral").resolve()
        if here == bundled:
            return
        host = _HOST_DIGESTS.get(here)
        if host is None:  # hashing the package costs milliseconds: once per process
            host = _HOST_DIGESTS[here] = package_digest(here)
        if host != digest:
            self._log(
                Fmi2Status.warning,
                f"the 'bilateral' package imported in this process ({here}) differs from the copy "
                f"bundled in this FMU; the imported one runs (Python keeps the first 'bilateral' "
                f"it imported).",
            )

    # ---------------------------------------------------------------- logging
    def _log(self, status: Fmi2Status, msg: str) -> None:
        """Queue a message for the FMI logger; never raises.

        pythonfmu passes ``msg`` to the logger as a printf *format* (fmpy's
        proxy runs vsnprintf on it), so '%' is doubled; the proxy's buffer is
        2048 bytes, so the message is shortened.
        """
        try:
            text = str(msg)
            if len(text) > _MAX_MSG:
                text = text[: _MAX_MSG - 3] + "..."
            self.log(text.replace("%", "%%"), status=status)
            if status >= Fmi2Status.warning and os.environ.get("BILATERAL_FMU_STDERR"):
                print(f"[{self.instance_name}] {status.name}: {text}", file=sys.stderr)
        except BaseException:
            pass

    def _fail(self, reason: str) -> None:
        """Record a refusal that will make the next do_step return fmi2Discard."""
        self._errors.append(reason)
        self._log(Fmi2Status.error, reason)

    def _reject(self, name: str, value: Any, reason: str) -> None:
        text = f"{name} = {value!r} refused: {reason}"
        self._rejected[name] = text
        self._log(Fmi2Status.error, text)

    def _fault(self, where: str, exc: BaseException) -> None:
        """An unexpected exception: log it with its traceback, fail from now on."""
        try:
            tb = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            frames = traceback.extract_tb(exc.__traceback__)[-3:]
            loc = "; ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in frames)
            self.mode = ERROR
            self._fail(f"{where}: unexpected {tb} (at {loc})")
        except BaseException:
            pass

    # ------------------------------------------------------ model hooks (API)
    def setup(self) -> None:
        """Build the model objects from ``self.values`` (raise ValueError on a bad parameter)."""

    def start(self) -> None:
        """Write the outputs at the start time."""

    def step(self, t: float, h: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def get_state(self) -> Any:
        """Every hidden state of the model (JSON-able: numbers, strings, lists, dicts)."""
        return None

    def set_state(self, state: Any) -> None:
        """Restore what :meth:`get_state` returned (after :meth:`setup`)."""

    def check_parameters(self) -> None:
        """Model rules across parameters (raise ValueError naming the parameter)."""

    def check_step(self, h: float) -> None:
        """Step-dependent rules, called at the first step (raise ValueError)."""

    def retune(self, names: set[str]) -> None:
        """Apply tunable parameters set after initialization.

        The default refuses (a rebuild would lose the model's state); a face
        whose model can take a new value mid-run overrides this.
        """
        raise ValueError(f"{', '.join(sorted(names))} cannot be changed while running")

    def fixed_step(self) -> Optional[float]:
        """The communication step this model requires, or None."""
        p = type(self).fixed_step_parameter
        return None if p is None else float(self.values[p])

    @classmethod
    def build_hook(cls, ctx: dict) -> dict:
        """Build-time work: return ``{"start": {name: value}, "files": {name: bytes}}``.

        ``start`` overrides parameter start values (written into the XML and
        into resources/bilateral_fmu_build.json, which every instance reads);
        ``files`` are added to the FMU's resources.  Runs at build time only (bilateral.build.products).
        """
        return {}

    # ------------------------------------------------------------- internals
    def _check_all_parameters(self) -> list[str]:
        """Declared ranges of every parameter and input, then the model rules."""
        problems = list(self._rejected.values())
        for var in type(self).variables:
            if var.causality == "output":
                continue
            reason = var.check_value(self.values[var.name])
            if reason:
                problems.append(f"{var.name} = {self.values[var.name]!r}: {reason}")
        if not problems:
            try:
                self.check_parameters()
            except ValueError as exc:
                problems.append(f"parameter check: {exc}")
        return problems

    def _build(self, start: bool = True) -> Optional[str]:
        """setup() (+ start()); return the reason it failed, or None."""
        try:
            self.setup()
            if start:
                self.start()
        except ValueError as exc:
            self.built = False
            return f"model setup refused the parameters: {exc}"
        self.built = True
        self._dirty = False
        return None

    def _refuse_step(self, reason: str) -> bool:
        self._log(Fmi2Status.error, f"doStep at t = {self.time!r} refused: {reason}")
        if self.mode != ERROR:
            self.mode = STEP_FAILED
        return False

    def _sequence_error(self, call: str, allowed: tuple) -> bool:
        """True (and the error recorded) if ``call`` is illegal in the current mode."""
        if self.mode in allowed:
            return False
        self._fail(f"{call} is not allowed in mode {self.mode} (allowed: {', '.join(allowed)})")
        return True

    def _close(self, a: float, b: float) -> bool:
        return abs(a - b) <= type(self).time_tolerance * max(1.0, abs(a), abs(b))

    # ------------------------------------------------------ pythonfmu callbacks
    @_fmi_call("setupExperiment", (INSTANTIATED,))
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self.stop_time = None if stop_time is None else float(stop_time)

    @_fmi_call("enterInitializationMode", (INSTANTIATED,))
    def enter_initialization_mode(self):
        self.mode = INIT_MODE

    @_fmi_call("exitInitializationMode", (INIT_MODE,))
    def exit_initialization_mode(self):
        problems = self._check_all_parameters()
        if not problems:
            reason = self._build(start=True)
            if reason:
                problems.append(reason)
        self.mode = STEP_COMPLETE
        # fmi2ExitInitializationMode returns fmi2OK whatever we do (pythonfmu):
        # log now, refuse at the first doStep.
        for p in problems:
            self._log(Fmi2Status.error, f"exitInitializationMode: {p}; the first doStep will be refused")
            if p not in self._rejected.values():
                self._errors.append(p)

    def do_step(self, current_time, step_size, no_set_fmu_state_prior=None):
        try:
            # fast path: a regular step after the first one, nothing pending
            if (self.first_step_done and self.mode == STEP_COMPLETE
                    and not (self._errors or self._rejected or self._retuned)):
                t, h = current_time, step_size
                ref, tol = self._step_ref, type(self).time_tolerance
                d = abs(t - self.time)  # (d <= tol * max(1, |t|), without the call)
                if (h > 0.0 and (ref is None or abs(h - ref) <= tol * ref)
                        and (d <= tol or d <= tol * abs(t))):
                    return self._advance(t, h)
            return self._do_step_checked(current_time, step_size)
        except BaseException as exc:
            self._fault("doStep", exc)
            return False

    def _reference_step(self) -> Optional[float]:
        """The step every later step must equal (fixed period, or the latched first step)."""
        fixed = self.fixed_step()
        if fixed is not None:
            return float(fixed)
        return self.latched_step if type(self).constant_step else None

    def _do_step_checked(self, current_time, step_size) -> bool:
        try:
            t = float(current_time)
            h = float(step_size)
            if self.mode != STEP_COMPLETE:
                if self.mode == STEP_FAILED:
                    return self._refuse_step("a previous step failed; use setFMUstate, reset or terminate")
                why = f" ({'; '.join(dict.fromkeys(self._errors))})" if self._errors else ""
                return self._refuse_step(f"doStep is not allowed in mode {self.mode}{why}")
            if self._errors or self._rejected:
                reasons = list(self._rejected.values()) + self._errors
                return self._refuse_step("; ".join(dict.fromkeys(reasons)))
            if not (math.isfinite(h) and h > 0.0):
                return self._refuse_step(f"communication step size {h!r} must be > 0")
            if not self._close(t, self.time):
                return self._refuse_step(
                    f"communication point {t!r} does not match the FMU time {self.time!r}"
                )
            fixed = self.fixed_step()
            if fixed is not None and abs(h - fixed) > type(self).time_tolerance * fixed:
                return self._refuse_step(
                    f"communication step {h!r} s differs from the fixed sample period "
                    f"{type(self).fixed_step_parameter or 'of this model'} = {fixed!r} s"
                )
            if type(self).constant_step and self.latched_step is not None:
                if abs(h - self.latched_step) > type(self).time_tolerance * self.latched_step:
                    return self._refuse_step(
                        f"communication step {h!r} s differs from the first step {self.latched_step!r} s; "
                        "this model needs a constant step"
                    )
            if not self.first_step_done:
                problems = self._check_all_parameters()
                if problems:
                    return self._refuse_step("; ".join(problems))
                if not self.built:
                    reason = self._build(start=True)
                    if reason:
                        return self._refuse_step(reason)
                try:
                    self.check_step(h)
                except ValueError as exc:
                    return self._refuse_step(str(exc))
                self.latched_step = h
                self.first_step_done = True
                self._step_ref = self._reference_step()
            if self._retuned:
                names, self._retuned = self._retuned, set()
                try:
                    self.retune(names)
                except ValueError as exc:
                    return self._refuse_step(f"tunable parameter change refused: {exc}")
                self._step_ref = self._reference_step()
            return self._advance(t, h)
        except BaseException as exc:
            self._fault("doStep", exc)
            return False

    def _advance(self, t: float, h: float) -> bool:
        """The model stepped from t to t + h (a ValueError refuses the step)."""
        try:
            self.step(t, h)
        except ValueError as exc:
            return self._refuse_step(str(exc))
        self.time = t + h
        return True

    @_fmi_call("terminate", (STEP_COMPLETE, STEP_FAILED, ERROR))
    def terminate(self):
        if self.mode != ERROR:
            self.mode = TERMINATED

    def _get_log_queue(self):
        return self.log_queue
