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

What pythonfmu 0.7.0 maps return values to (``PySlaveInstance.cpp``,
``fmi2.cpp``): only ``do_step`` has a meaningful return value -- truthy ->
fmi2OK, falsy -> fmi2Discard (and ``fmi2GetBooleanStatus(fmi2Terminated)``
turns true for good).  Every other callback returns fmi2OK whatever it
returns, or fmi2Fatal if an exception escapes.  fmi2Error is unreachable from
Python.  So a refusal that FMI would answer with fmi2Error is logged with
status error at once and makes the next ``doStep`` return fmi2Discard.
"""

from __future__ import annotations

import copy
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

from .variables import Var, Variables

#: name of the file that the build (bilateral.build.python_edition) writes into each FMU's resources
BUILD_INFO = "bilateral_fmu_build.json"
STATE_FORMAT = "bilateral-fmu-state/1"

# calling-sequence modes (the FMI 2.0 co-simulation state machine)
INSTANTIATED = "instantiated"
INIT_MODE = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
TERMINATED = "terminated"
ERROR = "error"

_PYFMU_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_DEFAULT = {"Real": 0.0, "Integer": 0, "Enumeration": 1, "Boolean": False, "String": ""}
_MAX_MSG = 1500  # fmpy's logger proxy formats into a 2048-byte buffer
#: digest of the host's ``bilateral`` package per folder, computed at the first instantiation
#: (the package a process imported does not change under it)
_HOST_DIGESTS: dict = {}
#: generated accessors kept per instance and kind (a host that asks for ever new lists of value
#: references gets correct answers without the cache)
_MAX_ACCESSORS = 256


def _getter(names: tuple, cast: str):
    """``f(values) -> [cast(values[n0]), cast(values[n1]), ...]`` for one list of value references
    (a list display, no comprehension frame: the getters run once per FMU and step)."""
    items = ", ".join(f"c(v[{n!r}])" for n in names)
    ns: dict = {}
    exec(f"def get(v, c={cast}):\n    return [{items}]\n", {}, ns)
    return ns["get"]


def _setter(names: tuple):
    """``f(store, values) -> bool`` for one list of free Real inputs: stores the values and
    returns True if every value is finite, else stores nothing and returns False."""
    xs = [f"x{i}" for i in range(len(names))]
    lines = [f"def put(store, values):",
             f"    {', '.join(xs)}, = values",
             # x - x is 0.0 for finite values, NaN for NaN and +-inf
             f"    if {' or '.join(f'{x} - {x} != 0.0' for x in xs)}:",
             "        return False"]
    lines += [f"    store[{n!r}] = {x}" for n, x in zip(names, xs)]
    lines.append("    return True")
    ns: dict = {}
    exec("\n".join(lines) + "\n", {}, ns)
    return ns["put"]


#: module namespaces kept alive on behalf of pythonfmu (see _OneClassPerModule)
_PINNED: list = []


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


class _OneClassPerModule(type(Fmi2Slave)):
    """Re-running an FMU script's ``class`` statement gives back the module's existing class.

    pythonfmu 0.7.0 (``findClass`` in ``PySlaveInstance.cpp``) imports the script as a module
    once, then at *every* ``fmi2Instantiate`` executes the script's source again with the
    module's namespace as globals and a fresh dict as locals, and instantiates the module's
    class (``getattr(module, name)``), not the one that second execution made.  That new class
    is garbage, but pythonfmu leaks it (a ``PySequence_List`` of its ``__mro__`` is never
    released): about 170 kB per instantiate for the controller.  Returning the module's class
    from the re-executed statement leaves nothing new to leak.

    The same function also ``Py_DECREF``s the module's namespace, which it only borrowed, once per
    instantiate; the leaked classes' functions used to make up for it.  So a reused class pins
    the namespace once in ``_PINNED`` (8 bytes per instantiate instead of ~170 kB).
    """

    def __new__(mcls, name, bases, ns, **kwargs):
        existing = _module_class(name, ns)
        if existing is not None:
            return existing
        return super().__new__(mcls, name, bases, ns, **kwargs)


def _module_class(name: str, ns: dict):
    """The module's class ``name`` if this class statement is pythonfmu re-running a script's
    module-level code with separate locals (else None)."""
    try:
        frame = sys._getframe(2)  # the statement's frame (1 is _OneClassPerModule.__new__)
    except ValueError:  # pragma: no cover
        return None
    g = frame.f_globals
    if frame.f_code.co_name != "<module>" or frame.f_locals is g or "<locals>" in ns.get("__qualname__", "<locals>"):
        return None
    existing = g.get(name)
    if (isinstance(existing, _OneClassPerModule) and existing.__module__ == ns.get("__module__")
            and existing.__qualname__ == ns.get("__qualname__") and g.get("__name__") == existing.__module__):
        _PINNED.append(g)
        return existing
    return None


class FmuFace(Fmi2Slave, metaclass=_OneClassPerModule):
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
            self.values[var.name] = var.start if var.start is not None else _DEFAULT[var.type]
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
                    try:
                        self.step(t, h)
                    except ValueError as exc:
                        return self._refuse_step(str(exc))
                    self.time = t + h
                    return True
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
            try:
                self.step(t, h)
            except ValueError as exc:
                return self._refuse_step(str(exc))
            self.time = t + h
            return True
        except BaseException as exc:
            self._fault("doStep", exc)
            return False

    @_fmi_call("terminate", (STEP_COMPLETE, STEP_FAILED, ERROR))
    def terminate(self):
        if self.mode != ERROR:
            self.mode = TERMINATED

    # getters: always return exactly len(vrs) values of the right Python type,
    # or pythonfmu's C++ reads past the list with an exception pending.
    def _get(self, kind: str, vrs, cast):
        try:
            if self._dirty and self.mode == INIT_MODE:
                # outputs read during initialization: compute them now
                if not self._check_all_parameters():
                    self._build(start=True)
            values = self.values
            names = self._names
            specs = self._specs
            out = []
            for vr in vrs:
                spec = specs.get(vr)
                if spec is None or spec.pythonfmu_type != kind:
                    self._fail(f"get{kind}: value reference {vr} is not a {kind} variable")
                    out.append(cast(_DEFAULT[kind]) if kind != "Real" else math.nan)
                else:
                    out.append(cast(values[names[vr]]))
            return out
        except BaseException as exc:
            self._fault(f"get{kind}", exc)
            return [math.nan if kind == "Real" else cast(_DEFAULT[kind]) for _ in vrs]

    def _fast_getter(self, cache: dict, names: dict, key: tuple, cast: str):
        """The generated getter of ``key`` (None if a reference is not of the type)."""
        try:
            f = _getter(tuple(names[vr] for vr in key), cast)
        except KeyError:
            f = None
        if len(cache) < _MAX_ACCESSORS:
            cache[key] = f
        return f

    def _get_numbers(self, vrs, kind: str, getters: dict, names: dict, cast_name: str, cast):
        try:
            if not self._dirty or self.mode != INIT_MODE:
                # fast path: a generated getter per list of value references (Reals, Integers)
                key = tuple(vrs)
                f = getters.get(key)
                if f is None and key not in getters:
                    f = self._fast_getter(getters, names, key, cast_name)
                if f is not None:
                    return f(self.values)
        except BaseException:
            pass
        return self._get(kind, vrs, cast)

    def get_real(self, vrs):
        return self._get_numbers(vrs, "Real", self._real_getters, self._real_names, "float", float)

    def get_integer(self, vrs):
        return self._get_numbers(vrs, "Integer", self._int_getters, self._int_names, "int", int)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs, bool)

    def get_string(self, vrs):
        return self._get("String", vrs, str)

    def _set(self, kind: str, vrs, values) -> None:
        try:
            mode = self.mode
            for vr, value in zip(vrs, values):
                spec = self._specs.get(vr)
                if spec is None or spec.pythonfmu_type != kind:
                    self._fail(f"set{kind}: value reference {vr} is not a {kind} variable")
                    continue
                name = spec.name
                if spec.causality == "output":
                    self._reject(name, value, "it is an output and cannot be set")
                    continue
                if mode in (STEP_FAILED, TERMINATED, ERROR):
                    self._reject(name, value, f"variables cannot be set in mode {mode}")
                    continue
                if mode == STEP_COMPLETE and spec.causality == "parameter":
                    if spec.variability == "fixed":
                        self._reject(
                            name, value,
                            f"{name} is a fixed parameter; it cannot be changed after initialization "
                            f"(it stays {self.values[name]!r})",
                        )
                        continue
                reason = spec.check_value(value)
                if reason:
                    self._reject(name, value, reason)
                    continue
                self.values[name] = spec.coerce(value)
                if self._rejected:
                    self._rejected.pop(name, None)
                if mode == STEP_COMPLETE:
                    if spec.causality == "parameter":
                        self._retuned.add(name)
                else:  # before the end of initialization: outputs read now must be recomputed
                    self._dirty = True
        except BaseException as exc:
            self._fault(f"set{kind}", exc)

    def set_real(self, vrs, values):
        try:
            # fast path: inputs without min/max in stepComplete, every value finite; a generated
            # setter per list of value references (anything else: the checked path)
            if self.mode == STEP_COMPLETE:
                key = tuple(vrs)
                put = self._real_setters.get(key)
                if put is None and key not in self._real_setters:
                    free = self._free_real_inputs
                    put = _setter(tuple(free[vr] for vr in key)) if key and all(vr in free for vr in key) else None
                    if len(self._real_setters) < _MAX_ACCESSORS:
                        self._real_setters[key] = put
                if put is not None and len(values) == len(key) and put(self.values, values):
                    if self._rejected:
                        for vr in key:
                            self._rejected.pop(self._free_real_inputs[vr], None)
                    return
        except BaseException:
            pass
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # ------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        try:
            return {
                "format": STATE_FORMAT,
                "model": self.modelName,
                "mode": self.mode,
                "time": self.time,
                "stop_time": self.stop_time,
                "latched_step": self.latched_step,
                "first_step_done": self.first_step_done,
                "step_ref": self._step_ref,
                "built": self.built,
                "dirty": self._dirty,
                "values": dict(self.values),
                "rejected": dict(self._rejected),
                "errors": list(self._errors),
                "retuned": sorted(self._retuned),
                "model_state": copy.deepcopy(self.get_state()) if self.built else None,
            }
        except BaseException as exc:
            self._fault("getFMUstate", exc)
            return {"format": "invalid", "reason": f"getFMUstate failed: {exc!r}"}

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
                reason = state.get("reason") if isinstance(state, dict) else None
                self._fail(f"setFMUstate: not a state of this FMU ({reason or 'unknown format'})")
                return
            if state.get("model") != self.modelName:
                self._fail(f"setFMUstate: state of model {state.get('model')!r}, this is {self.modelName!r}")
                return
            decl = type(self).variables
            values = dict(state["values"])
            if set(values) != {v.name for v in decl}:
                self._fail("setFMUstate: the state's variables do not match this FMU")
                return
            for var in decl:
                values[var.name] = var.coerce(values[var.name])
            self.values = values
            self.time = float(state["time"])
            self.stop_time = state["stop_time"]
            self.latched_step = state["latched_step"]
            self.first_step_done = bool(state["first_step_done"])
            self._step_ref = state.get("step_ref")
            self._rejected = dict(state["rejected"])
            self._errors = list(state["errors"])
            self._retuned = set(state["retuned"])
            self.mode = state["mode"]
            if state["built"]:
                reason = self._build(start=False)
                if reason:
                    self._fail(f"setFMUstate: {reason}")
                    return
                self.set_state(copy.deepcopy(state["model_state"]))
            else:
                self.built = False
            self._dirty = bool(state["dirty"])
        except BaseException as exc:
            self._fault("setFMUstate", exc)

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return json.dumps(state, allow_nan=True, separators=(",", ":")).encode("utf-8")
        except BaseException as exc:
            return json.dumps({"format": "invalid", "reason": f"serialization failed: {exc!r}"}).encode()

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            return json.loads(bytes(data).decode("utf-8"))
        except BaseException as exc:
            return {"format": "invalid", "reason": f"deserialization failed: {exc!r}"}

    def _get_log_queue(self):
        return self.log_queue
