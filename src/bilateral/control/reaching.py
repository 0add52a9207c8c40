"""Switching functions and the new mixed reaching law (NMRL), eq. (37), (56).

NMRL (eq. 37 with the sign of the k3 term corrected):

    s(k+1) - s(k) = -T k1 s(k) - (T k2 |s(k)|^a1 + T k3 |s(k)|^a2) sw(s(k))

Eq. (37) prints "- T k3 |s|^a2" inside the bracket, i.e. the double-power
term would *push away* from the surface for |s| > 1; eq. (39) and (41) both
carry "+", which is the reaching law the paper's Remark 3 describes (the a2
term dominates for |s| > 1 to speed up reaching).  "+" is used.
"""

from __future__ import annotations

from dataclasses import dataclass

from bilateral.parameters.paper import SWITCHING as _SWITCHING
from bilateral.plants import fpmath
from bilateral.plants.fpmath import pow_pair as _pow_pair

SWITCHING = _SWITCHING.items


def fal(s: float, rho: float) -> float:
    """Eq. (56) literally: arctan(s) inside the boundary layer |s| <= rho, s/rho outside.

    As printed this is discontinuous at |s| = rho (arctan(rho) != 1) and
    unbounded, so the double-power term |s|^a2 fal(s) grows like |s|^(1+a2)
    away from the surface.  Kept literal; see :func:`saturation` for the
    usual boundary layer.
    """
    return fpmath.atan(s) if abs(s) <= rho else s / rho


def saturation(s: float, rho: float) -> float:
    """The saturating boundary layer sat(s/rho): s/rho inside, sgn(s) outside (continuous, bounded)."""
    x = s / rho
    return 1.0 if x > 1.0 else -1.0 if x < -1.0 else x


def sgn(s: float, rho: float = 0.0) -> float:
    """The discontinuous switching function of eq. (37); ``rho`` is ignored."""
    return 1.0 if s > 0.0 else -1.0 if s < 0.0 else 0.0


SWITCHING_FUNCTIONS = {"fal": fal, "saturation": saturation, "sgn": sgn}


@dataclass(frozen=True)
class ReachingLaw:
    """NMRL of eq. (37) with sample period ``dt`` and a switching function by name."""

    k1: float
    k2: float
    k3: float
    alpha1: float
    alpha2: float
    rho: float
    dt: float = 0.002
    switching: str = "fal"

    def __post_init__(self):
        if self.switching not in SWITCHING_FUNCTIONS:
            raise ValueError(f"switching must be one of {SWITCHING}, got {self.switching!r}")
        # cached products for the per-sample call (frozen dataclass: bypass __setattr__)
        for name, value in (("_tk1", self.dt * self.k1), ("_tk2", self.dt * self.k2),
                            ("_tk3", self.dt * self.k3), ("_sw", SWITCHING_FUNCTIONS[self.switching])):
            object.__setattr__(self, name, value)

    def decrement(self, s: float) -> float:
        """``s(k) - s(k+1)`` demanded by the law: T k1 s + T (k2|s|^a1 + k3|s|^a2) sw(s)."""
        p1, p2 = _pow_pair(abs(s), self.alpha1, self.alpha2)  # |s|^a1, |s|^a2 (bl_pow's bits, log2 |s| once)
        return self._tk1 * s + (self._tk2 * p1 + self._tk3 * p2) * self._sw(s, self.rho)

    def next_surface(self, s: float) -> float:
        """The target ``s(k+1)`` of eq. (37)."""
        return s - self.decrement(s)


def theorem1_check(k1: float, g0: float, dt: float = 0.002) -> dict:
    """Theorem 1's condition ``0 < 1 - T k1 / g0 < 1`` (eq. 40), as printed, and the scaled one.

    The paper's condition carries g0 = G_{j+1,j+1} because its eq. (39)
    applies the reaching-law terms with an extra (c g0)^-1.  With the scaling
    applied once (see :mod:`bilateral.control.nsmp`) the linear part of the
    closed surface dynamics is s(k+1) = (1 - T k1) s(k) - ..., so the
    condition that matters for monotone reaching is ``0 < 1 - T k1 < 1``.
    Both are reported.
    """
    paper = 1.0 - dt * k1 / g0
    scaled = 1.0 - dt * k1
    return {
        "paper_factor": paper,
        "paper_ok": 0.0 < paper < 1.0,
        "scaled_factor": scaled,
        "scaled_ok": 0.0 < scaled < 1.0,
    }
