"""ValueAccess: a face's ``get_*``/``set_*`` (pythonfmu callbacks), mixed into :class:`bilateral.fmi.face.FmuFace`.

Every value lives in ``self.values`` (name -> value).  The checked path refuses, with a logged reason naming
the variable, a wrong type, an output, a fixed parameter after initialization, a non-finite or out-of-range
value; the fast paths (generated per list of value references, kept per instance) serve the values a
master exchanges every step and fall back to the checked path for anything else.
"""

from __future__ import annotations

import math

from .modes import DEFAULT, ERROR, INIT_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED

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
    lines = ["def put(store, values):",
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


class ValueAccess:
    """The getters and setters of :class:`~bilateral.fmi.face.FmuFace` (its instance attributes: ``values``,
    ``mode``, the value-reference tables ``_specs``, ``_names``, ``_real_names``, ``_int_names``,
    ``_free_real_inputs``, the accessor caches, ``_rejected``, ``_retuned``, ``_dirty``; its ``_fail``,
    ``_reject``, ``_fault``, ``_check_all_parameters``, ``_build``)."""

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
                    out.append(cast(DEFAULT[kind]) if kind != "Real" else math.nan)
                else:
                    out.append(cast(values[names[vr]]))
            return out
        except BaseException as exc:
            self._fault(f"get{kind}", exc)
            return [math.nan if kind == "Real" else cast(DEFAULT[kind]) for _ in vrs]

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
