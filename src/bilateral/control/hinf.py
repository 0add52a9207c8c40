"""H-infinity S/KS mixed-sensitivity design of the RDOB filter (eq. 5-16, 58-60).

DESIGN TIME ONLY: imports python-control and slycot.  The run-time observer
(:mod:`bilateral.control.observers`) takes the coefficient arrays this module
produces and needs neither.

Polynomials are z^-1 coefficient arrays in ascending powers (see
:mod:`bilateral.control`).  The plant is eq. 4, ``G = z^-1 B(z^-1)/A(z^-1)``.

The design, in the order of the paper:

1. weights ``W_S`` (eq. 9/58) and ``W_KS`` (eq. 10/59); a W_S pole on the unit
   circle (the integrator of eq. 58) is moved radially to ``1 - eps``
   (:func:`regularize_weight`), because the discrete Riccati solution needs
   assumption (A4) of SB10DD;
2. the generalized plant of eq. 5 restricted to the S/KS problem of eq. 16
   (:func:`generalized_plant`): exogenous ``w``, control ``u``, error
   ``e = w - G u``, performance ``z = [W_S e; W_KS u]``, measurement ``e``,
   optionally with a small exogenous input ``delta * d`` at the plant input
   (regularisation, see below);
3. discrete H-infinity synthesis at a given gamma with ``slycot.sb10dd``
   (:func:`hinf_synthesis`) and the optimal gamma by bisection
   (:func:`gamma_bisection`);
4. the RDOB filters ``Q = G K/(1 + G K)`` (eq. 12) and ``K S = K/(1 + G K)``
   (eq. 15) (:func:`rdob_filters`, :func:`design_rdob`).

Regularisation ``delta`` (an interpretation, documented in docs/hinf-design.md):
in the pure S/KS problem the exogenous signal ``w`` never excites the plant's
own states, so a plant pole *on* the unit circle (the motor integrator of the
exact ZOH model, and of the printed imaging-detector model eq. 62, whose
``A_I`` has the root z = 1 exactly) violates assumption (A4), and the central
controller then cancels that pole: the loop 1/(1+GK) keeps a pole at z = 1.
Adding the input disturbance ``d`` -- the very signal the DOB estimates -- as
an exogenous input of weight ``delta`` gives the 2x2-block problem
``|| [W_S S, -delta W_S G S; W_KS K S, -delta W_KS K G S] ||_inf < gamma``,
which satisfies (A4) and yields an internally stable loop.  Its first column
is the S/KS cost of eq. 16, so every controller returned here also satisfies
eq. 16 with the true plant and the same gamma.  ``delta = 0`` gives the pure
S/KS problem of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence, Union

import numpy as np

from bilateral.parameters.motor import PRINTED_MODELS
from bilateral.parameters.paper import PRINTED_QS_DEN, PRINTED_QS_NUM

from .polynomials import polyadd, polymul, roots_in_z, to_tf, from_tf

DT = 0.002
"""Sampling period of the paper's simulations (s)."""

WS_PAPER = ((0.6667, -0.3667), (1.0, -1.0))
"""W_S(z^-1) = (0.6667 - 0.3667 z^-1)/(1 - z^-1), eq. 58 (pole at z = 1)."""

WKS_PAPER = 1.0
"""W_KS = 1, eq. 59."""

KS_PAPER = (
    (0.0, 1.443, -1.365e-4, 3.405e-20),
    (1.0, -7.5e-5, -3.957e-19, -1.742e-32),
)
"""The robust controller K_s as printed in eq. 60 (z^-1 arrays)."""

KS_PAPER_NO_DELAY = (
    (1.443, -1.365e-4, 3.405e-20, 0.0),
    (1.0, -7.5e-5, -3.957e-19, -1.742e-32),
)
"""eq. 60 read as a MATLAB transfer function in z, i.e. without the leading
z^-1: ``(1.443 z^3 - 1.365e-4 z^2 + 3.405e-20 z)/(z^3 - 7.5e-5 z^2 - ...)``."""

GAMMA_PAPER = 0.98
"""The paper's suboptimal gamma (after eq. 59)."""

GAMMA_PAPER_ALT = 1.065
"""The second gamma of the paper's Fig. 5."""

EPS_DEFAULT = 1e-4
"""Default radial shift of a W_S pole on the unit circle: 1 - z^-1 -> 1 - (1-eps) z^-1.

The weight's corner moves from 0 to ~ eps/T = 0.05 rad/s (0.008 Hz at T = 2 ms),
2.5 decades below the paper's lowest disturbance (2.5 Hz), so |S| at the
frequencies of interest does not depend on it (eps = 3e-5 ... 3e-4 change
|S| at 2.5 and 7.5 Hz by < 0.1 %).  Feasibility in gamma is monotone for
eps >= 1e-5 (scanned up to gamma = 1000); at eps = 1e-6 SB10DD's Z-Riccati
solution fails at some gammas *above* feasible ones (0.964-0.966 fail, 0.963
succeeds, eq. 57), which breaks the bisection.
"""

DELTA_DEFAULT = 1e-3
"""Default weight of the regularising input disturbance (see module docstring).

Large enough to move the closed-loop pole of a plant integrator off z = 1
(to ~0.9988 for the paper's plants), small enough to raise gamma_opt by < 1 %
over the pure S/KS optimum (measured on eq. 57: 0.9617 -> 0.9625).
"""

@dataclass(frozen=True)
class Cascade:
    """A weight ``W(z^-1) = (num/den)^n``: one section in series ``n`` times (a high-order W_S).

    Kept in this form all the way into the state-space model of the generalized plant
    (:func:`_weight_ss`): multiplied out, an n-fold pole near z = 1 has polynomial coefficients that
    lose about half their digits for n = 6, and its companion-form realisation is so ill-conditioned
    that SB10DD's Riccati solutions fail at gammas far above the optimum -- with a result that depends
    on the BLAS kernel (docs/designs.md, "why the band design moved with the kernel")."""

    num: tuple
    den: tuple
    n: int

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """The multiplied-out ``(num, den)`` (for evaluation and plots, not for the synthesis)."""
        num, den = np.array([1.0]), np.array([1.0])
        for _ in range(self.n):
            num, den = polymul(num, self.num), polymul(den, self.den)
        return num, den


Weight = Union[float, Sequence[Sequence[float]], Cascade]


class HinfInfeasible(ValueError):
    """SB10DD found no admissible controller at this gamma (or its result failed verification)."""


# --------------------------------------------------------------------------- helpers

def _zinv_eval(p, z):
    """p(z^-1) evaluated at the complex points z."""
    p = np.asarray(p, float)
    zi = 1.0 / np.asarray(z, complex)
    return np.polyval(p[::-1], zi)


def _weight_pair(w) -> tuple[np.ndarray, np.ndarray]:
    """A weight given as a scalar, as ``(num, den)`` z^-1 arrays or as a :class:`Cascade` -> ``(num, den)``."""
    if np.isscalar(w):
        return np.array([float(w)]), np.array([1.0])
    if isinstance(w, Cascade):
        return w.polynomials()
    num, den = w
    return np.asarray(num, float), np.asarray(den, float)


def _weight_ss(w, dt):
    """``(A, B, C, D)`` of a weight; a :class:`Cascade` as its sections in series (each section's own
    realisation, block lower-bidiagonal A: as well-conditioned as one section)."""
    if not isinstance(w, Cascade):
        return _ss(*_weight_pair(w), dt)
    a1, b1, c1, d1 = _ss(w.num, w.den, dt)
    A, B, C, D = a1, b1, c1, d1
    for _ in range(w.n - 1):  # feed the chain's output into one more section
        n, m = A.shape[0], a1.shape[0]
        A = np.block([[A, np.zeros((n, m))], [b1 @ C, a1]])
        B = np.vstack([B, b1 @ D])
        C = np.hstack([d1 @ C, c1])
        D = d1 @ D
    return A, B, C, D


def _ss(num, den, dt):
    """A SISO ``StateSpace`` from z^-1 arrays (static gains give 0 states)."""
    import control

    num = np.asarray(num, float)
    den = np.asarray(den, float)
    if np.trim_zeros(den, "b").size <= 1 and np.trim_zeros(num, "b").size <= 1:
        g = float(num[0]) / float(den[0])
        return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[g]]))
    s = control.ss(to_tf(num, den, dt))
    return s.A, s.B, s.C, s.D


def _trim(p, tol=0.0) -> np.ndarray:
    """Drop trailing (highest-power) coefficients with |c| <= tol * max|p|."""
    p = np.asarray(p, float)
    if p.size == 0:
        return p
    m = np.max(np.abs(p))
    n = p.size
    while n > 1 and abs(p[n - 1]) <= tol * m:
        n -= 1
    return p[:n].copy()


def _deflate(p, r) -> np.ndarray:
    """p(z^-1) / (1 - r z^-1) for a root r of p (in z); remainder discarded."""
    p = np.asarray(p, float)
    # p(z^-1) = p0 + p1 z^-1 + ... ; synthetic division in z^-1: q_i = p_i + r q_{i-1}
    q = np.zeros(p.size - 1)
    acc = 0.0
    for i in range(p.size - 1):
        acc = p[i] + r * acc
        q[i] = acc
    return q


# --------------------------------------------------------------------------- 1. weights

def regularize_weight(num, den, eps: float = EPS_DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """Move poles of a weight that lie on the unit circle radially to radius ``1 - eps``.

    eq. 58's ``W_S = (0.6667 - 0.3667 z^-1)/(1 - z^-1)`` becomes
    ``(0.6667 - 0.3667 z^-1)/(1 - (1-eps) z^-1)``.  Any W_S may be given (a
    higher-order one for a robust mode); every pole with ``|p| > 1 - eps`` is
    moved to ``(1 - eps) p/|p|``.  A weight with a pole outside the unit circle
    (by more than 1e-9) is rejected: the weights must be stable.
    Returns z^-1 arrays ``(num, den)``.
    """
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    if not 0.0 < eps < 1.0:
        raise ValueError("eps must be in (0, 1)")
    poles = roots_in_z(den)
    if poles.size and np.max(np.abs(poles)) > 1.0 + 1e-9:
        raise ValueError(f"weight has a pole outside the unit circle: {poles}")
    moved = np.array(
        [(1.0 - eps) * p / abs(p) if abs(p) > 1.0 - eps else p for p in poles], complex
    )
    new_den = den[0] * np.real(np.poly(moved)) if moved.size else den[:1].copy()
    new_den = np.concatenate([new_den, np.zeros(max(0, den.size - new_den.size))])
    return num.copy(), new_den


def weights(ws=WS_PAPER, wks: Weight = WKS_PAPER, eps: float = EPS_DEFAULT):
    """The design weights ``(ws_num, ws_den), (wks_num, wks_den)`` (eq. 9-10, 58-59).

    W_S is regularised with :func:`regularize_weight` (a :class:`Cascade` section by section, and kept a
    cascade); W_KS (scalar or ``(num, den)``) is returned as is.
    """
    if isinstance(ws, Cascade):
        num, den = regularize_weight(ws.num, ws.den, eps=eps)
        return Cascade(tuple(num), tuple(den), ws.n), _weight_pair(wks)
    return regularize_weight(*_weight_pair(ws), eps=eps), _weight_pair(wks)


def plant_tf(a, b, dt: float = DT):
    """G(z^-1) = z^-1 B(z^-1)/A(z^-1) (eq. 4) as a python-control TransferFunction."""
    return to_tf(np.concatenate([[0.0], np.asarray(b, float)]), a, dt)


# --------------------------------------------------------------------------- 2. generalized plant

def generalized_plant(a, b, ws, wks: Weight = WKS_PAPER, dt: float = DT, delta: float = 0.0):
    """The generalized plant P of eq. 5 for the S/KS problem of eq. 16.

    Signals (all scalar)::

        e  = w - G (u + delta d)      measurement (the controller's input)
        z1 = W_S e                    performance on S   (eq. 16, first row)
        z2 = W_KS u                   performance on K S (eq. 16, second row)

    Inputs are ordered ``[w, d, u]`` (``d`` only if ``delta > 0``), outputs
    ``[z1, z2, e]``; the last input is the control, the last output the
    measurement (the ordering SB10DD expects).  ``ws`` and ``wks`` are
    ``(num, den)`` z^-1 arrays or scalars and must already be proper and
    stable (use :func:`regularize_weight` first).  With ``delta = 0`` this is
    what ``control.augw(G, W_S, W_KS)`` builds (checked in the tests); built
    here by hand so that the regularising input can be added.

    Returns a discrete ``control.StateSpace`` with ``dt``.
    """
    import control

    if delta < 0:
        raise ValueError("delta must be >= 0")
    bb = np.concatenate([[0.0], np.asarray(b, float)])
    Ag, Bg, Cg, Dg = _ss(bb, a, dt)
    Aw, Bw, Cw, Dw = _weight_ss(ws, dt)
    Ak, Bk, Ck, Dk = _ss(*_weight_pair(wks), dt)
    if abs(Dk[0, 0]) == 0.0:
        raise ValueError("W_KS must have a non-zero feedthrough (D12 full column rank)")
    ng, nw, nk = Ag.shape[0], Aw.shape[0], Ak.shape[0]
    n = ng + nw + nk
    dg = float(Dg[0, 0])
    # e = -Cg x_g + E v, v = [w, d, u]
    E = np.array([[1.0, -delta * dg, -dg]])
    A = np.zeros((n, n))
    B = np.zeros((n, 3))
    C = np.zeros((3, n))
    D = np.zeros((3, 3))
    g, w_, k_ = slice(0, ng), slice(ng, ng + nw), slice(ng + nw, n)
    A[g, g] = Ag
    A[w_, g] = -Bw @ Cg
    A[w_, w_] = Aw
    A[k_, k_] = Ak
    B[g, 1:2] = delta * Bg
    B[g, 2:3] = Bg
    B[w_, :] = Bw @ E
    B[k_, 2:3] = Bk
    C[0:1, g] = -Dw @ Cg
    C[0:1, w_] = Cw
    C[1:2, k_] = Ck
    C[2:3, g] = -Cg
    D[0:1, :] = Dw @ E
    D[1, 2] = Dk[0, 0]
    D[2:3, :] = E
    if delta == 0.0:
        B = B[:, [0, 2]]
        D = D[:, [0, 2]]
    return control.ss(A, B, C, D, dt)


# --------------------------------------------------------------------------- 3. synthesis

def _lft_radius(P, Ak, Bk, Ck, Dk) -> float:
    """Spectral radius of the lower LFT of P with K (one control, one measurement, D22 = 0)."""
    A, B, C, D = P.A, P.B, P.C, P.D
    if abs(D[-1, -1]) > 0:
        raise ValueError("D22 must be 0 (G strictly proper)")
    B2 = B[:, -1:]
    C2 = C[-1:, :]
    Acl = np.block([[A + B2 @ Dk @ C2, B2 @ Ck], [Bk @ C2, Ak]])
    return float(np.max(np.abs(np.linalg.eigvals(Acl)))) if Acl.size else 0.0


def hinf_synthesis(P, gamma: float, ncon: int = 1, nmeas: int = 1):
    """Discrete H-infinity (sub)optimal controller for P at ``gamma`` (SLICOT SB10DD).

    Convention (eq. 5): ``u = K e`` closes the loop, so with ``e = w - G u``
    this is ordinary negative feedback and ``S = 1/(1 + G K)`` (eq. 7, 14).
    SB10DD returns a controller with ``||T_zw||_inf < gamma`` or an error;
    on error, or if the closed loop it returns is not stable (spectral radius
    >= 1 - 1e-12, which happens in ill-conditioned cases near the optimum),
    :class:`HinfInfeasible` is raised.

    Returns a ``control.StateSpace`` K with ``P.dt``.
    """
    import control
    import slycot
    from slycot.exceptions import SlycotError

    n = P.A.shape[0]
    m = P.B.shape[1]
    np_ = P.C.shape[0]
    try:
        out = slycot.sb10dd(n, m, np_, ncon, nmeas, float(gamma), P.A, P.B, P.C, P.D)
    except (SlycotError, ValueError) as exc:  # SlycotArithmeticError carries .info
        raise HinfInfeasible(f"sb10dd at gamma={gamma}: {str(exc).strip()}") from exc
    Ak, Bk, Ck, Dk = (np.asarray(x, float) for x in out[1:5])
    if not all(np.all(np.isfinite(x)) for x in (Ak, Bk, Ck, Dk)):
        raise HinfInfeasible(f"sb10dd at gamma={gamma}: non-finite controller")
    rho = _lft_radius(P, Ak, Bk, Ck, Dk)
    if not rho < 1.0 - 1e-12:
        raise HinfInfeasible(f"sb10dd at gamma={gamma}: closed loop not stable (radius {rho})")
    return control.ss(Ak, Bk, Ck, Dk, P.dt)


def is_feasible(P, gamma: float, window: float = 0.0) -> bool:
    """True when :func:`hinf_synthesis` succeeds at ``gamma`` or, with ``window > 0``, at one of
    ``gamma (1 + j window / 4)``, j = 1 .. 4.

    Why a window: above the optimum SB10DD also fails at scattered single gammas ("numerical
    difficulties" in a Riccati solve, INFO 5-9), and *which* ones depends on the BLAS kernel.  A
    bisection on bare success then stops on one of them (a band RDOB's gamma_opt came out 0.549 on one
    kernel and 0.539 on another, docs/designs.md).  Such a failure with a success just above it is not the
    optimum; a window of a few 1e-3 bridges them and moves the bracket by at most the window.
    """
    probes = [gamma] + ([gamma * (1.0 + j * window / 4.0) for j in range(1, 5)] if window > 0 else [])
    for g in probes:
        try:
            hinf_synthesis(P, g)
        except HinfInfeasible:
            continue
        return True
    return False


def gamma_bisection(P, rtol: float = 1e-4, gamma_max: float = 1e6, window: float = 0.0) -> tuple[float, float]:
    """Bracket the optimal gamma of P by bisection on SB10DD's success (eq. 16).

    Returns ``(lo, hi)``: synthesis fails at ``lo`` and succeeds at ``hi`` (within ``window``,
    :func:`is_feasible`), ``hi - lo <= rtol * hi``; ``hi`` is reported as gamma_opt.  (``lo = 0`` if
    even gamma -> 0 is feasible, which cannot happen with a W_KS feedthrough.)
    """
    feasible = lambda g: is_feasible(P, g, window)  # noqa: E731
    hi = 1.0
    while not feasible(hi):
        hi *= 2.0
        if hi > gamma_max:
            raise HinfInfeasible(f"no feasible gamma below {gamma_max}")
    lo = hi / 2.0
    while feasible(lo):
        hi, lo = lo, lo / 2.0
        if lo < 1e-12:
            return 0.0, hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


# --------------------------------------------------------------------------- 4. filters

def controller_coeffs(K, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """z^-1 arrays ``(k_num, k_den)`` of a SISO controller, after ``control.minreal``."""
    import control

    Kr = control.minreal(K, tol=tol, verbose=False)
    num, den = from_tf(control.ss2tf(Kr))
    # round-off leaves ~1e-16 trailing coefficients (spurious zeros/poles at z = 0)
    num = _trim(num, 1e-12)
    den = _trim(den, 1e-12)
    n = max(num.size, den.size)
    return (np.concatenate([num, np.zeros(n - num.size)]),
            np.concatenate([den, np.zeros(n - den.size)]))


def loop_polynomial(a, b, k_num, k_den) -> np.ndarray:
    """Characteristic polynomial ``A K_den + z^-1 B K_num`` of the loop 1/(1+GK) (eq. 7).

    Its roots are all closed-loop poles (including cancelled ones) when
    ``(b, a)`` and ``(k_num, k_den)`` are coprime pairs.
    """
    return polyadd(polymul(a, k_den), polymul(np.concatenate([[0.0], b]), k_num))


def rdob_filters(a, b, k_num, k_den, tol: float = 1e-4):
    """The RDOB filters ``Q = GK/(1+GK)`` (eq. 12) and ``KS = K/(1+GK)`` (eq. 15).

    With ``K = N/M`` and ``c = A M + z^-1 B N`` (:func:`loop_polynomial`)::

        Q  = z^-1 B N / c        KS = A N / c

    The H-infinity S/KS controller cancels (nearly, with ``delta > 0``) the
    stable plant poles with zeros of N, so c and N share those roots with A.
    Each root r of A within ``tol`` of both a root of N and a root of c is
    removed from N and from c by synthetic division; Q and KS are then formed
    from the reduced N and c, so they keep one common denominator and
    ``KS * G == Q`` holds *exactly* (as polynomials), which the observer's
    ``d_hat = KS y - Q u = Q d`` relies on.  The result is minimal (tested
    with ``control.minreal``).

    Returns ``(q_num, q_den, ks_num, ks_den)`` with ``den[0] = 1`` and
    ``q_num[0] == 0`` exactly (Q strictly proper).
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    N = _trim(np.asarray(k_num, float), 1e-14)
    c = _trim(loop_polynomial(a, b, k_num, k_den), 1e-14)
    for r in roots_in_z(a):
        if abs(r.imag) > 0:
            continue  # complex plant poles: not produced by eq. 4 / 57 / 62
        r = r.real
        rn = roots_in_z(N)
        rc = roots_in_z(c)
        if rn.size == 0 or rc.size == 0:
            break
        jn = int(np.argmin(np.abs(rn - r)))
        jc = int(np.argmin(np.abs(rc - r)))
        scale = max(1.0, abs(r))
        if abs(rn[jn] - r) < tol * scale and abs(rc[jc] - r) < tol * scale \
                and abs(rn[jn].imag) == 0 and abs(rc[jc].imag) == 0:
            # strip leading zeros (pure delays) before dividing, keep them after
            N = _deflate_keep_delay(N, rn[jn].real)
            c = _deflate_keep_delay(c, rc[jc].real)
    c0 = c[0]
    q_num = polymul(np.concatenate([[0.0], b]), N) / c0
    ks_num = polymul(a, N) / c0
    den = c / c0
    q_num[0] = 0.0
    n = max(q_num.size, ks_num.size, den.size)
    pad = lambda p: np.concatenate([p, np.zeros(n - p.size)])
    return pad(q_num), pad(den), pad(ks_num), pad(den)


def _deflate_keep_delay(p, r) -> np.ndarray:
    """Divide p(z^-1) by (1 - r z^-1), preserving a leading z^-k factor of p."""
    p = _trim(p, 1e-14)
    k = 0
    while k < p.size - 1 and p[k] == 0.0:
        k += 1
    q = _deflate(p[k:], r)
    return np.concatenate([np.zeros(k), q])


# --------------------------------------------------------------------------- verification

def _mimo_tf(rows, dt):
    import control

    return control.tf([[list(n)] for n, _ in rows], [[list(d)] for _, d in rows], dt)


def _norm_inf(rows, dt) -> float:
    """||[r1; r2; ...]||_inf of stacked SISO z^-1 transfer functions (``control.linfnorm``)."""
    import control

    sys = control.ss(_mimo_tf([_pad_pair(n, d) for n, d in rows], dt))
    sys = control.minreal(sys, tol=1e-10, verbose=False)
    nrm, _ = control.linfnorm(sys, tol=1e-8)
    return float(nrm)


def _pad_pair(num, den):
    """z^-1 pair -> descending-z coefficient lists of equal length (python-control)."""
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    n = max(num.size, den.size)
    return (np.concatenate([num, np.zeros(n - num.size)]),
            np.concatenate([den, np.zeros(n - den.size)]))


def sensitivity_norm(a, b, k_num, k_den, ws, wks: Weight = WKS_PAPER, dt: float = DT) -> float:
    """``|| [W_S S; W_KS K S] ||_inf`` of eq. 16 for the loop of G (eq. 4) and K.

    ``ws`` must be stable (regularised).  For an unstable loop this is the
    L-infinity norm on the unit circle, not an H-infinity norm.
    """
    a = np.asarray(a, float)
    c = loop_polynomial(a, b, k_num, k_den)
    s_num = polymul(a, k_den)
    ks_num = polymul(a, k_num)
    wsn, wsd = _weight_pair(ws)
    wkn, wkd = _weight_pair(wks)
    rows = [(polymul(wsn, s_num), polymul(wsd, c)), (polymul(wkn, ks_num), polymul(wkd, c))]
    return _norm_inf(rows, dt)


@dataclass(frozen=True)
class LoopCheck:
    """Stability and eq. 16 cost of the loop 1/(1+GK) for a given K."""

    poles: np.ndarray
    radius: float
    stable: bool
    norm: float
    """||[W_S S; W_KS K S]||_inf (L-infinity on the circle if the loop is unstable)."""
    ks_norm: float
    """||W_KS K S||_inf alone (a lower bound of ``norm`` that does not involve W_S's eps)."""


def check_loop(a, b, k_num, k_den, ws=WS_PAPER, wks: Weight = WKS_PAPER,
               eps: float = EPS_DEFAULT, dt: float = DT) -> LoopCheck:
    """Closed-loop poles (roots of :func:`loop_polynomial`) and the eq. 16 norm with W_S,eps.

    Used to examine the printed K_s of eq. 60 (:data:`KS_PAPER`).
    """
    (wsn, wsd), wk = weights(ws, wks, eps)
    c = _trim(loop_polynomial(a, b, k_num, k_den), 1e-14)
    poles = roots_in_z(c)
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    nrm = sensitivity_norm(a, b, k_num, k_den, (wsn, wsd), wk, dt)
    wkn, wkd = wk
    ks = _norm_inf([(polymul(wkn, polymul(a, k_num)), polymul(wkd, c))], dt)
    return LoopCheck(poles=poles, radius=radius, stable=radius < 1.0, norm=nrm, ks_norm=ks)


# --------------------------------------------------------------------------- the design

@dataclass(frozen=True)
class RDOBDesign:
    """An RDOB filter design (eq. 12-16).  All polynomials are z^-1 arrays, ``den[0] = 1``.

    ``k``: the H-infinity controller K; ``q``: Q = GK/(1+GK) (strictly proper);
    ``ks``: K S = K/(1+GK); ``q`` and ``ks`` share one denominator.
    """

    a: np.ndarray
    b: np.ndarray
    dt: float
    k_num: np.ndarray
    k_den: np.ndarray
    q_num: np.ndarray
    q_den: np.ndarray
    ks_num: np.ndarray
    ks_den: np.ndarray
    gamma: float
    """gamma the controller was synthesised at."""
    gamma_opt: float
    """smallest feasible gamma found (upper end of the bisection bracket)."""
    gamma_infeasible: float
    """largest infeasible gamma found (lower end of the bracket)."""
    eps: float
    delta: float
    ws: tuple = field(repr=False)
    """the regularised W_S actually used, (num, den)."""
    wks: tuple = field(repr=False)
    norm: float = float("nan")
    """achieved ||[W_S,eps S; W_KS K S]||_inf (eq. 16), <= gamma: the larger of the
    values for the loop of G and K and for S = 1 - Q, K S as realised."""
    cl_radius: float = float("nan")
    """largest |closed-loop pole| of 1/(1+GK), cancelled modes included."""

    def _freq(self, f_hz):
        return np.exp(1j * 2.0 * np.pi * np.asarray(f_hz, float) * self.dt)

    def q_at(self, f_hz):
        """Q(e^{j 2 pi f T})."""
        z = self._freq(f_hz)
        return _zinv_eval(self.q_num, z) / _zinv_eval(self.q_den, z)

    def s_at(self, f_hz):
        """S(e^{j 2 pi f T}) = 1 - Q (eq. 14)."""
        return 1.0 - self.q_at(f_hz)

    def k_at(self, f_hz):
        """K(e^{j 2 pi f T})."""
        z = self._freq(f_hz)
        return _zinv_eval(self.k_num, z) / _zinv_eval(self.k_den, z)


def design_rdob(a, b, dt: float = DT, gamma: float | None = GAMMA_PAPER, ws=WS_PAPER,
                wks: Weight = WKS_PAPER, eps: float = EPS_DEFAULT,
                delta: float = DELTA_DEFAULT, rtol: float = 1e-4) -> RDOBDesign:
    """H-infinity S/KS design of the RDOB filter for ``G = z^-1 B/A`` (eq. 4, 5, 12-16).

    ``ws``/``wks``: the weights of eq. 16 as ``(num, den)`` z^-1 arrays or
    scalars (default eq. 58-59); W_S poles on the unit circle are moved to
    radius ``1 - eps``.  ``delta``: regularising input-disturbance weight
    (module docstring; 0 = the pure S/KS problem).  ``gamma``: the gamma to
    synthesise at; ``None`` means ``1.01 * gamma_opt``.  A gamma below the
    optimum raises :class:`HinfInfeasible` (message names gamma_opt).

    Returns an :class:`RDOBDesign` whose ``norm`` (eq. 16 with S/KS only and
    the true plant) is <= gamma and whose loop is internally stable
    (``cl_radius < 1``); both are checked here.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size < 1 or a[0] == 0.0:
        raise ValueError("a[0] must be non-zero")
    a0 = a[0]
    a, b = a / a0, b / a0
    plant_poles = roots_in_z(a)
    if delta == 0.0 and plant_poles.size and np.min(np.abs(np.abs(plant_poles) - 1.0)) < 1e-6:
        raise ValueError(
            "the plant has a pole on the unit circle: the pure S/KS problem (delta=0) violates "
            "SB10DD assumption (A4) and its controllers cancel that pole; use delta > 0")
    (wsn, wsd), (wkn, wkd) = weights(ws, wks, eps)
    P = generalized_plant(a, b, (wsn, wsd), (wkn, wkd), dt, delta)
    lo, hi = gamma_bisection(P, rtol=rtol)
    g = 1.01 * hi if gamma is None else float(gamma)
    try:
        K = hinf_synthesis(P, g)
    except HinfInfeasible as exc:
        raise HinfInfeasible(
            f"gamma={g} is infeasible: gamma_opt={hi:.6g} (infeasible at {lo:.6g}); {exc}"
        ) from exc
    k_num, k_den = controller_coeffs(K)
    radius_poly = roots_in_z(_trim(loop_polynomial(a, b, k_num, k_den), 1e-14))
    cl_radius = float(np.max(np.abs(radius_poly))) if radius_poly.size else 0.0
    q_num, q_den, ks_num, ks_den = rdob_filters(a, b, k_num, k_den)
    s_num = polyadd(q_den, -q_num)
    # eq. 16 twice: for the loop of G and K, and for S = 1 - Q, KS as realised
    # (they differ by the cancelled near pole-zero pairs, ~1e-6); keep the larger
    nrm = max(
        sensitivity_norm(a, b, k_num, k_den, (wsn, wsd), (wkn, wkd), dt),
        _norm_inf([(polymul(wsn, s_num), polymul(wsd, q_den)),
                   (polymul(wkn, ks_num), polymul(wkd, ks_den))], dt))
    if not cl_radius < 1.0:
        raise HinfInfeasible(f"closed loop not stable: radius {cl_radius}")
    if nrm > g * (1.0 + 1e-6):
        raise HinfInfeasible(f"achieved norm {nrm} exceeds gamma {g}")
    return RDOBDesign(a=a, b=b, dt=dt, k_num=k_num, k_den=k_den, q_num=q_num, q_den=q_den,
                      ks_num=ks_num, ks_den=ks_den, gamma=g, gamma_opt=hi,
                      gamma_infeasible=lo, eps=eps, delta=delta, ws=(wsn, wsd),
                      wks=(wkn, wkd), norm=nrm, cl_radius=cl_radius)


def rdob_design(a, b, dt: float = DT, gamma: float = GAMMA_PAPER) -> RDOBDesign:
    """The committed :func:`design_rdob` of ``G = z^-1 B/A`` at ``gamma`` (eq. 58-59 weights), or a fresh
    synthesis for a plant or gamma the project does not ship (:mod:`bilateral.designs`, kind ``paper-rdob``)."""
    from bilateral import designs

    inputs = {"a": designs.floats(a), "b": designs.floats(b), "dt": float(dt), "gamma": float(gamma)}
    return designs.design("paper-rdob", inputs, lambda: design_rdob(a, b, dt=dt, gamma=gamma),
                          rdob_to_data, rdob_from_data)


_ARRAYS = ("a", "b", "k_num", "k_den", "q_num", "q_den", "ks_num", "ks_den")
_SCALARS = ("dt", "gamma", "gamma_opt", "gamma_infeasible", "eps", "delta", "norm", "cl_radius")


def rdob_to_data(d: RDOBDesign) -> dict:
    """An :class:`RDOBDesign` as JSON-able data (every float exact)."""
    from bilateral.designs import floats

    out = {n: floats(getattr(d, n)) for n in _ARRAYS + _SCALARS}
    out["ws"], out["wks"] = floats(d.ws), floats(d.wks)
    return out


def rdob_from_data(data: dict) -> RDOBDesign:
    """The inverse of :func:`rdob_to_data`."""
    arrays = {n: np.array(data[n], float) for n in _ARRAYS}
    weights = {n: tuple(np.array(p, float) for p in data[n]) for n in ("ws", "wks")}
    return RDOBDesign(**arrays, **{n: float(data[n]) for n in _SCALARS}, **weights)


# --------------------------------------------------------------------------- plants of the paper

A_SCAN, B_SCAN = PRINTED_MODELS["scan_mirror"]
"""Printed scan-mirror model, eq. 57 (a1 = -1.607 is a rounding of -1.60653; pole at z ~ 1.00127)."""

A_IMG, B_IMG = PRINTED_MODELS["detector"]
"""Printed imaging-detector model, eq. 62 (poles 1 and 0.558 exactly)."""


def zoh_motor(K: float = 700.0, tau: float = 0.004, dt: float = DT):
    """:func:`bilateral.control.plant.zoh_model` as (a, b) z^-1 arrays (eq. 3-4).  K=700, tau=4 ms
    reproduces eq. 57."""
    from bilateral.control.plant import zoh_model

    m = zoh_model(K, tau, dt)
    return np.array(m.a), np.array(m.b)


def paper_qs():
    """The traditional DOB's printed filter Q_S (text after eq. 60) as (num, den)."""
    return np.array(PRINTED_QS_NUM), np.array(PRINTED_QS_DEN)


# --------------------------------------------------------------------------- report

def _simulate_errors(a, b, design, f_hz, t_end=4.0, t_from=1.0, amp=0.1):
    """rms and max of d_hat(k) - d(k-1) for t >= t_from, d = amp sin(2 pi f t), u = 0.

    The plant is simulated with eq. 4's difference equation; RDOB and the
    traditional DOB (printed Q_S) see the same y.
    """
    from .observers import DOB, RDOB
    from .plant import difference_response

    dt = design.dt
    n = int(round(t_end / dt))
    d = [amp * np.sin(2 * np.pi * f_hz * k * dt) for k in range(n)]
    y = difference_response(a, b, d)
    out = {}
    for name, obs in (("RDOB", RDOB.from_design(design)), ("DOB", DOB(a, b))):
        err = []
        for k in range(n):
            dh = obs.update(y[k])
            obs.apply(0.0)
            if k >= 1 and k * dt >= t_from:
                err.append(dh - d[k - 1])
        err = np.asarray(err)
        out[name] = (float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))))
    return out


def report() -> str:
    """The numbers quoted in docs/hinf-design.md (``python -m bilateral.control.hinf``)."""
    lines = []
    plants = (("scan mirror eq. 57", A_SCAN, B_SCAN), ("imaging detector eq. 62", A_IMG, B_IMG),
              ("exact ZOH K=700 tau=4ms", *zoh_motor()))
    lines.append(f"eps = {EPS_DEFAULT:g}, delta = {DELTA_DEFAULT:g}, W_S eq. 58, W_KS = 1")
    for name, a, b in plants:
        for delta in (0.0, DELTA_DEFAULT):
            try:
                d0 = design_rdob(a, b, gamma=None, delta=delta)
            except ValueError as exc:
                lines.append(f"{name}: delta={delta:g}: {str(exc).splitlines()[0]}")
                continue
            lines.append(f"{name}: delta={delta:g}: gamma_opt = {d0.gamma_opt:.5f} "
                         f"(infeasible at {d0.gamma_infeasible:.5f})")
        for g in (GAMMA_PAPER, GAMMA_PAPER_ALT):
            try:
                d = design_rdob(a, b, gamma=g)
            except HinfInfeasible as exc:
                lines.append(f"  gamma={g}: INFEASIBLE ({exc})")
                continue
            lines.append(
                f"  gamma={g}: feasible; achieved norm {d.norm:.5f}, cl radius {d.cl_radius:.6f}, "
                f"|S| 2.5 Hz {abs(d.s_at(2.5)):.5f}, 7.5 Hz {abs(d.s_at(7.5)):.5f}; "
                f"order K {d.k_den.size - 1}, Q {d.q_den.size - 1}")
            lines.append(f"    k_num={np.array2string(d.k_num, precision=6)} "
                         f"k_den={np.array2string(d.k_den, precision=6)}")
            if name.startswith("exact"):
                continue
            for f in (2.5, 7.5):
                e = _simulate_errors(a, b, d, f)
                lines.append(f"    d=0.1 sin(2 pi {f} t): error d_hat(k)-d(k-1), t>=1 s: "
                             f"RDOB rms {e['RDOB'][0]:.3e} max {e['RDOB'][1]:.3e}; "
                             f"DOB(Q_S) rms {e['DOB'][0]:.3e} max {e['DOB'][1]:.3e}")
    for label, K in (("eq. 60 as printed", KS_PAPER), ("eq. 60 without leading z^-1", KS_PAPER_NO_DELAY)):
        c = check_loop(A_SCAN, B_SCAN, *K)
        lines.append(f"{label}: loop radius {c.radius:.5f} ({'stable' if c.stable else 'UNSTABLE'}), "
                     f"||[W_S,eps S; K S]|| = {c.norm:.4g}, ||K S|| = {c.ks_norm:.4g} (vs 0.98)")
    qn, qd = paper_qs()
    r = roots_in_z(qd)
    lines.append(f"printed Q_S: |poles| = {np.array2string(np.sort(np.abs(r)), precision=5)}, "
                 f"DC gain {np.sum(qn) / np.sum(qd):.5f}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import warnings

    warnings.simplefilter("ignore", FutureWarning)
    print(report())
