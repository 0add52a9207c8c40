"""The one controller interface the closed-loop simulator and the controller FMUs drive.

RUN TIME, plain Python floats (no numpy), so the same classes can run inside
an FMU.  Every controller of the project -- the paper's compound controller
(:class:`bilateral.control.nsmp.CompoundController`), the robust and adaptive
modes (:mod:`bilateral.control.robust`, :mod:`bilateral.control.adaptive`) and
the baselines (:mod:`bilateral.control.pid_smith`, :mod:`bilateral.control.lqg`)
-- derives from :class:`AxisController` and is stepped once per sample::

    status = ctrl.step(yr, yr_next, y_meas, enc)   # 0 = OK, 1 = DIVERGED (latched)
    ctrl.u, ctrl.uf, ctrl.d_hat, ctrl.y_hat, ctrl.s  # one float per axis

``y_meas`` is the delayed position measurement, ``enc`` the undelayed
encoder (one value per axis), ``yr_next`` the one-sample reference preview.
``u`` is the total plant input, ``uf`` the nominal (closed-loop) part,
``d_hat`` the disturbance estimate (``u = uf - d_hat``), ``y_hat`` the
controller's estimate of the present output, ``s`` its error/sliding
variable.  ``get_state()`` returns a JSON-able dict of lists of floats,
``set_state()`` restores it exactly (FMI get/setFMUstate).

Divergence (:data:`bilateral.parameters.sampled.SAMPLED` ``divergence_bound``):
when ``u``, ``uf``, ``y_hat`` or ``s`` of an axis becomes non-finite or exceeds
the bound, the status latches to :data:`DIVERGED`; the outputs of that sample
are kept where they are within the bound and set to 0 where not (a host never
reads a NaN), ``tripped`` keeps them as computed (for the message), and later
steps change nothing.

Retuning while running: :meth:`AxisController.set_gains` (``axis`` the index,
or None for gains that both axes share) and :meth:`AxisController.set_beta`
(the coupling gain); a controller without tunables refuses with ValueError.
``names`` maps a parameter to the name an error should use (e.g. the FMU's).
"""

from __future__ import annotations

OK = 0
DIVERGED = 1

OUTPUTS = ("u", "uf", "d_hat", "y_hat", "s")
"""The per-axis outputs, in the order of a row of :meth:`AxisController._step`."""
CHECKED = (0, 1, 3, 4)
"""The outputs the divergence check reads (u, uf, y_hat, s: the declaration of ``divergence_bound``)."""


def _output(k: int, name: str) -> property:
    return property(lambda self: [o[k] for o in self._out], doc=f"``{name}`` of the last step, one value per axis")


class AxisController:
    """Base class: per-axis output lists, divergence latch, state save/restore, retuning.

    Subclasses implement :meth:`_step` (which returns a list of
    ``[u, uf, d_hat, y_hat, s]`` per axis, :data:`OUTPUTS`), :meth:`_get_state` /
    :meth:`_set_state` for their own memory, and, where they have tunables,
    :meth:`set_gains` / :meth:`set_beta`.
    """

    n_axes = 2

    def __init__(self, n_axes: int = 2, divergence_bound: float = 1e6):
        if n_axes not in (1, 2):
            raise ValueError("the controller has one or two axes")
        if not divergence_bound > 0.0:
            raise ValueError("divergence_bound must be > 0")
        self.n_axes = n_axes
        self.divergence_bound = float(divergence_bound)
        self.status = OK
        self._out = [[0.0] * 5 for _ in range(n_axes)]
        #: the rows of the sample that diverged, as computed (None while running): what a message names
        self.tripped = None

    # -- outputs: one list per name of OUTPUTS, one value per axis ------------------------
    u, uf, d_hat, y_hat, s = (_output(k, name) for k, name in enumerate(OUTPUTS))

    # -- stepping --------------------------------------------------------------
    def step(self, yr: float, yr_next: float, y_meas, enc) -> int:
        if self.status != OK:
            return self.status
        out = self._step(float(yr), float(yr_next), [float(v) for v in y_meas], [float(v) for v in enc])
        bound = self.divergence_bound
        for row in out:
            for k in CHECKED:
                if not (-bound <= row[k] <= bound):  # also catches NaN
                    self.status = DIVERGED
        if self.status == OK:
            self._out = out
        else:  # keep the outputs within the bound, 0 for the others
            self.tripped = out
            self._out = [[v if -bound <= v <= bound else 0.0 for v in row] for row in out]
        return self.status

    def _step(self, yr: float, yr_next: float, y_meas: list[float], enc: list[float]) -> list[list[float]]:
        raise NotImplementedError

    # -- tunables --------------------------------------------------------------
    def set_gains(self, axis: int | None = None, names: dict | None = None, **changes) -> None:
        """Change gains from the next sample on: those of axis ``axis`` (0 = scan mirror), or with
        ``axis`` None those both axes share."""
        raise ValueError(f"{type(self).__name__} has no gains to change while running")

    def set_beta(self, beta: float, names: dict | None = None) -> None:
        """Change the bilateral coupling gain from the next sample on."""
        raise ValueError(f"{type(self).__name__} has no coupling gain to change while running")

    # -- state -------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"status": self.status, "out": [list(o) for o in self._out], "own": self._get_state(),
                "tripped": None if self.tripped is None else [list(o) for o in self.tripped]}

    def set_state(self, state: dict) -> None:
        self._set_state(state["own"])
        self._out = [[float(v) for v in o] for o in state["out"]]
        self.status = int(state["status"])
        tripped = state.get("tripped")
        self.tripped = None if tripped is None else [[float(v) for v in o] for o in tripped]

    def _get_state(self):
        raise NotImplementedError

    def _set_state(self, state) -> None:
        raise NotImplementedError


def parts_state(**parts) -> dict:
    """``{key: [part.get_state(), ...]}`` for lists of parts with ``get_state``/``set_state`` (predictors,
    reference models, observers), as a controller's :meth:`AxisController._get_state` stores them."""
    return {key: [p.get_state() for p in ps] for key, ps in parts.items()}


def set_parts_state(state: dict, **parts) -> None:
    """Restore what :func:`parts_state` stored, part by part."""
    for key, ps in parts.items():
        for p, st in zip(ps, state[key]):
            p.set_state(st)


def matvec(m: list[list[float]], x: list[float]) -> list[float]:
    """``m @ x`` for a list-of-rows matrix (plain floats)."""
    return [sum(a * b for a, b in zip(row, x)) for row in m]
