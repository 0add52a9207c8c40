"""Polynomials in the backward shift z^-1.

Convention: ascending powers of z^-1, ``[p0, p1, ...] = p0 + p1 z^-1 + ...``.
"""

from __future__ import annotations

import numpy as np

DELTA = np.array([1.0, -1.0])
"""The backward difference operator Delta = 1 - z^-1 (eq. 17)."""


def polymul(a, b) -> np.ndarray:
    """Product of two z^-1 polynomials (an empty polynomial is zero)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size == 0 or b.size == 0:
        return np.zeros(0)
    return np.convolve(a, b)


def polyadd(a, b) -> np.ndarray:
    """Sum of two z^-1 polynomials of any lengths."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n = max(a.size, b.size)
    out = np.zeros(n)
    out[: a.size] += a
    out[: b.size] += b
    return out


def roots_in_z(a) -> np.ndarray:
    """Roots in z of ``a(z^-1)``: ``a0 z^n + a1 z^(n-1) + ... + an`` (trailing zeros dropped)."""
    a = np.trim_zeros(np.asarray(a, float), "b")
    if a.size <= 1:
        return np.array([])
    return np.roots(a)


def to_tf(num, den, dt):
    """A python-control discrete ``TransferFunction`` from z^-1 coefficient arrays.

    ``B(z^-1)/A(z^-1)`` is multiplied by z^n (n = the longer length - 1) to get
    descending powers of z, which is what python-control expects.
    """
    import control  # design-time only

    num = np.asarray(num, float)
    den = np.asarray(den, float)
    n = max(num.size, den.size)
    num = np.concatenate([num, np.zeros(n - num.size)])
    den = np.concatenate([den, np.zeros(n - den.size)])
    return control.tf(num, den, dt)


def from_tf(sys) -> tuple[np.ndarray, np.ndarray]:
    """z^-1 coefficient arrays ``(num, den)`` of a SISO discrete transfer function.

    Inverse of :func:`to_tf`: pads the numerator to the denominator's length
    (a proper system has deg num <= deg den), normalises ``den[0] = 1``.
    """
    num = np.atleast_1d(np.squeeze(np.asarray(sys.num[0][0], float)))
    den = np.atleast_1d(np.squeeze(np.asarray(sys.den[0][0], float)))
    if num.size > den.size:
        raise ValueError("improper transfer function")
    num = np.concatenate([np.zeros(den.size - num.size), num])
    return num / den[0], den / den[0]
