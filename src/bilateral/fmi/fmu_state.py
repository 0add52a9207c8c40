"""FmuState: the whole state of a face (calling sequence, values, refusals and the model's hidden state) through
pythonfmu's state hooks, mixed into :class:`bilateral.fmi.face.FmuFace`.  A state is JSON (``STATE_FORMAT``):
fmi2SerializeFMUstate gives its bytes."""

from __future__ import annotations

import copy
import json

STATE_FORMAT = "bilateral-fmu-state/1"


class FmuState:
    """``_get_fmu_state``/``_set_fmu_state``/``_fmu_state_to_bytes``/``_fmu_state_from_bytes`` of
    :class:`~bilateral.fmi.face.FmuFace` (its attributes and its ``_build``, ``_fail``, ``_fault`` and the model
    hooks ``get_state``/``set_state``)."""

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
