"""Disturbance observers, stepped once per sample (RUN TIME: pure Python floats).

Imports nothing but :mod:`bilateral.control.filters` (no numpy, control, slycot
or scipy), so it runs inside an FMU.  Coefficients are z^-1 arrays in
ascending powers (see :mod:`bilateral.control`), e.g. from
:func:`bilateral.control.hinf.design_rdob`.

Plant (eq. 4): ``A(z^-1) y(k) = B(z^-1) v(k-1)`` with ``v = u + d`` the total
input, ``u`` the plant input the controller applies and ``d`` the equivalent
input disturbance.

Protocol, once per sample k (the NSMP controller calls exactly this)::

    d_hat = obs.update(y_enc)   # y(k), the motor encoder, no delay -> d_hat(k)
    obs.apply(u_total)          # the TOTAL plant input u(k) = u_f(k) - d_hat(k)

``update`` uses ``y`` up to k and plant inputs up to k-1 only.  Because
``y(k)`` depends on ``v`` only up to ``k-1`` (G contains z^-1), ``y(k)``
reveals the disturbance up to ``d(k-1)``: the estimation error to judge an
observer by is ``d_hat(k) - d(k-1)``.

State save/restore: ``get_state()`` returns a flat list of floats,
``set_state(list)`` restores it exactly, ``reset()`` returns to the initial
(zero) state.
"""

from __future__ import annotations

import math
from typing import Sequence

from bilateral.parameters.paper import PRINTED_QS_DEN, PRINTED_QS_NUM

from .filters import Filter, SharedDenominatorFilter

__all__ = ["Observer", "NoObserver", "RDOB", "DOB", "PAPER_QS_NUM", "PAPER_QS_DEN"]

PAPER_QS_NUM, PAPER_QS_DEN = PRINTED_QS_NUM, PRINTED_QS_DEN
"""The traditional DOB's printed filter Q_S (text after eq. 60), declared in
:mod:`bilateral.parameters.paper`.

Its poles (measured: |z| = 0.976, 0.984, 0.984) are inside the unit circle,
so it is stable but lightly damped; its DC gain is 1.00024.
"""

_IDLE, _UPDATED = 0.0, 1.0


def _floats(xs: Sequence[float], what: str) -> list[float]:
    out = [float(x) for x in xs]
    if not out:
        raise ValueError(f"{what} is empty")
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"{what} must be finite")
    return out


class Observer:
    """Common interface: ``update(y) -> d_hat``, ``apply(u)``, state save/restore.

    ``update`` and ``apply`` must alternate, starting with ``update``;
    anything else raises ``RuntimeError`` (a mis-ordered call would silently
    shift the input history by one sample).
    """

    def __init__(self) -> None:
        self._phase = _IDLE
        self._d_hat = 0.0

    @property
    def d_hat(self) -> float:
        """The last estimate returned by :meth:`update`."""
        return self._d_hat

    # -- subclass hooks
    def _update(self, y: float) -> float:
        raise NotImplementedError

    def _apply(self, u: float) -> None:
        raise NotImplementedError

    def _filters(self) -> list[Filter]:
        return []

    # -- the protocol
    def update(self, y_enc: float) -> float:
        """Take the encoder sample y(k); return d_hat(k) (uses plant inputs up to k-1)."""
        if self._phase != _IDLE:
            raise RuntimeError("update() called twice without apply()")
        self._d_hat = d = self._update(y_enc)
        self._phase = _UPDATED
        return d

    def apply(self, u_total: float) -> None:
        """Record the total plant input u(k) actually applied (after ``update`` at k)."""
        if self._phase != _UPDATED:
            raise RuntimeError("apply() called without a preceding update()")
        self._apply(u_total)
        self._phase = _IDLE

    def reset(self) -> None:
        for f in self._filters():
            f.reset()
        self._extra_reset()
        self._phase = _IDLE
        self._d_hat = 0.0

    def _extra_reset(self) -> None:
        pass

    def _extra_state(self) -> list[float]:
        return []

    def _set_extra_state(self, xs: list[float]) -> None:
        pass

    _n_extra = 0

    @property
    def state_size(self) -> int:
        """Length of the list :meth:`get_state` returns."""
        return 2 + self._n_extra + sum(len(f.get_state()) for f in self._filters())

    def get_state(self) -> list[float]:
        """Flat list of floats: ``[phase, d_hat, extra..., filter states...]``."""
        out = [self._phase, self._d_hat] + self._extra_state()
        for f in self._filters():
            out += f.get_state()
        return out

    def set_state(self, state: Sequence[float]) -> None:
        state = [float(x) for x in state]
        if len(state) != self.state_size:
            raise ValueError(f"observer state has {self.state_size} entries, got {len(state)}")
        if state[0] not in (_IDLE, _UPDATED):
            raise ValueError("invalid observer phase in state")
        self._phase, self._d_hat = state[0], state[1]
        i = 2
        self._set_extra_state(state[i:i + self._n_extra])
        i += self._n_extra
        for f in self._filters():
            n = len(f.get_state())
            f.set_state(state[i:i + n])
            i += n


class NoObserver(Observer):
    """No disturbance compensation: ``d_hat = 0`` always."""

    def _update(self, y: float) -> float:
        return 0.0

    def _apply(self, u: float) -> None:
        pass


class RDOB(Observer):
    """Robust DOB of eq. 12-16, realised without a plant inverse.

    ``d_hat(k) = (K S)(z^-1) y(k) - Q(z^-1) u(k)`` with ``Q = GK/(1+GK)``
    and ``K S = K/(1+GK)``.  Since ``(K S) G = Q``, a nominal plant
    ``y = G (u + d)`` gives ``d_hat = Q d`` exactly, whatever u.  Q is strictly
    proper (G contains z^-1), so ``Q u`` at k needs u only up to k-1; K S may be
    biproper (it uses y(k)).  Both filters must be stable (the design checks
    that the loop 1/(1+GK) is).

    The error ``d_hat(k) - d(k-1)`` is ``(Q - z^-1) d``; for a sinusoid of
    frequency w it tends to amplitude ``|Q(e^{jwT}) - e^{-jwT}|``, close to
    ``|S(e^{jwT})| = |1 - Q|`` at low frequency.
    """

    def __init__(self, ks_num: Sequence[float], ks_den: Sequence[float],
                 q_num: Sequence[float], q_den: Sequence[float]):
        super().__init__()
        ks_num = _floats(ks_num, "ks_num")
        q_num = _floats(q_num, "q_num")
        ks_den = _floats(ks_den, "ks_den")
        q_den = _floats(q_den, "q_den")
        self._ks = Filter(ks_num, ks_den)
        self._q = Filter(q_num, q_den)
        if not self._q.strictly_proper:
            raise ValueError("Q must be strictly proper (q_num[0] == 0): G contains z^-1")
        # Q and K S share the loop's characteristic polynomial: then one state does both
        self._fused = None
        if self._ks.a == self._q.a:
            self._fused = SharedDenominatorFilter(self._ks.b, [-x for x in self._q.b], self._ks.a)

    @classmethod
    def from_design(cls, design) -> "RDOB":
        """From an :class:`bilateral.control.hinf.RDOBDesign` (or anything with
        ``ks_num, ks_den, q_num, q_den``)."""
        return cls(list(design.ks_num), list(design.ks_den),
                   list(design.q_num), list(design.q_den))

    def _filters(self) -> list:
        return [self._fused] if self._fused is not None else [self._ks, self._q]

    def _update(self, y: float) -> float:
        if self._fused is not None:
            return self._fused.output(y)
        return self._ks.step(y) - self._q.peek()

    def _apply(self, u: float) -> None:
        if self._fused is not None:
            self._fused.advance(u)
        else:
            self._q.step(u)


class DOB(Observer):
    """Traditional DOB (baseline): ``d_hat(k) = Q_S(z^-1) [ (A/B)(z^-1) y(k) - u(k-1) ]``.

    For the nominal plant ``(A/B) y(k) = (u + d)(k-1)``, so the bracket is
    ``d(k-1)`` and ``d_hat(k) = Q_S d(k-1)`` exactly; the explicit ``z^-1``
    makes the model inverse causal.  ``1/B`` must be stable (B's root
    ``-b1/b0`` inside the unit circle; -0.847 for eq. 57).  ``Q_S`` defaults
    to the printed filter :data:`PAPER_QS_NUM` / :data:`PAPER_QS_DEN`, which
    may be biproper (it is: 0.04207).
    """

    _n_extra = 1  # u(k-1)

    def __init__(self, a: Sequence[float], b: Sequence[float],
                 q_num: Sequence[float] = PAPER_QS_NUM,
                 q_den: Sequence[float] = PAPER_QS_DEN):
        super().__init__()
        a = _floats(a, "a")
        b = _floats(b, "b")
        if b[0] == 0.0:
            raise ValueError("b[0] must be non-zero: (A/B) is realised as a causal filter")
        self._inv = Filter(a, b)  # A/B
        self._q = Filter(_floats(q_num, "q_num"), _floats(q_den, "q_den"))
        self._u_prev = 0.0

    def _filters(self) -> list[Filter]:
        return [self._inv, self._q]

    def _extra_reset(self) -> None:
        self._u_prev = 0.0

    def _extra_state(self) -> list[float]:
        return [self._u_prev]

    def _set_extra_state(self, xs: list[float]) -> None:
        self._u_prev = xs[0]

    def _update(self, y: float) -> float:
        return self._q.step(self._inv.step(y) - self._u_prev)

    def _apply(self, u: float) -> None:
        self._u_prev = u


class InputDelayed:
    """An observer whose encoder reaches it ``m`` samples later than its model assumes.

    A co-simulation master can add samples of delay on the encoder path
    (e.g. Jacobi coupling: one per connection).  Then y = z^-m G (u + d), and
    the observer must compare it with its input history delayed by the same
    m: ``apply(u(k))`` feeds the wrapped observer ``u(k - m)``.  For the RDOB
    this keeps ``d_hat = z^-m Q d`` exact.  Same interface as :class:`Observer`.
    """

    def __init__(self, observer, m: int):
        if int(m) != m or m < 0:
            raise ValueError(f"encoder delay must be a whole number of samples >= 0, got {m}")
        self.inner = observer
        self.m = int(m)
        self._fifo = [0.0] * self.m

    @property
    def d_hat(self) -> float:
        return self.inner.d_hat

    def update(self, y_enc: float) -> float:
        return self.inner.update(y_enc)

    def apply(self, u_total: float) -> None:
        if self.m:
            self._fifo.append(u_total)
            u_total = self._fifo.pop(0)
        self.inner.apply(u_total)

    def reset(self) -> None:
        self.inner.reset()
        self._fifo = [0.0] * self.m

    def get_state(self) -> list[float]:
        return self.inner.get_state() + self._fifo

    def set_state(self, state) -> None:
        n = len(state) - self.m
        self.inner.set_state(state[:n])
        self._fifo = [float(x) for x in state[n:]]
