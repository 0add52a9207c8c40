"""H-infinity S/KS design of the RDOB filter (eq. 5-16, 58-60)."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest


from bilateral.control import hinf as H  # noqa: E402
from bilateral.control.polynomials import roots_in_z, to_tf  # noqa: E402

T = H.DT
PLANTS = {"scan": (H.A_SCAN, H.B_SCAN), "img": (H.A_IMG, H.B_IMG)}


def zeval(p, z):
    p = np.asarray(p, float)
    return np.polyval(p[::-1], 1.0 / np.asarray(z, complex))


def tfeval(num, den, z):
    return zeval(num, z) / zeval(den, z)


def unit_circle(n=20000, w_min=1e-4):
    """Dense log grid of e^{jwT}, w from w_min rad/s to Nyquist (plus Nyquist itself)."""
    w = np.concatenate([np.geomspace(w_min, np.pi / T, n), [np.pi / T]])
    return np.exp(1j * w * T)


@pytest.fixture(scope="module")
def designs():
    out = {}
    for name, (a, b) in PLANTS.items():
        for g in (H.GAMMA_PAPER, H.GAMMA_PAPER_ALT):
            out[name, g] = H.design_rdob(a, b, gamma=g)
    return out


# ----------------------------------------------------------------------------- weights, plant

def test_regularize_weight_moves_only_unit_circle_poles():
    eps = 1e-3
    num, den = H.regularize_weight(*H.WS_PAPER, eps=eps)
    np.testing.assert_allclose(num, H.WS_PAPER[0])
    np.testing.assert_allclose(den, [1.0, -(1.0 - eps)], atol=1e-15)
    # second-order weight: one pole on the circle, one inside -> only the first moves
    den2 = np.convolve([1.0, -1.0], [1.0, -0.5])
    _, d2 = H.regularize_weight([1.0, 0.2, 0.0], den2, eps=eps)
    np.testing.assert_allclose(np.sort(roots_in_z(d2).real), [0.5, 1.0 - eps], atol=1e-12)
    with pytest.raises(ValueError):
        H.regularize_weight([1.0], [1.0, -1.2])  # unstable weight


def test_zoh_motor_reproduces_eq57():
    a, b = H.zoh_motor(700.0, 0.004, T)
    assert abs(a[1] - H.A_SCAN[1]) < 5e-4  # printed -1.607 is -1.60653 rounded
    assert abs(a[2] - H.A_SCAN[2]) < 5e-5
    np.testing.assert_allclose(b, H.B_SCAN, atol=5e-5)
    # the printed rounding moves the integrator just outside the unit circle
    assert np.max(np.abs(roots_in_z(H.A_SCAN))) > 1.0
    np.testing.assert_allclose(np.max(np.abs(roots_in_z(a))), 1.0, atol=1e-12)


def test_generalized_plant_matches_augw_and_definition():
    a, b = PLANTS["scan"]
    ws = H.regularize_weight(*H.WS_PAPER)
    P = H.generalized_plant(a, b, ws, 1.0, T, delta=0.0)
    G = H.plant_tf(a, b, T)
    W = to_tf(*ws, T)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        Pa = control.augw(G, W, control.tf(1.0, 1.0, T))
    for z in np.exp(1j * np.array([0.01, 0.3, 1.7, 3.1])):
        Pz = P(z)
        np.testing.assert_allclose(Pz, Pa(z), rtol=1e-9, atol=1e-12)
        g, w = G(z), W(z)
        np.testing.assert_allclose(Pz, [[w, -w * g], [0.0, 1.0], [1.0, -g]], rtol=1e-9, atol=1e-12)
    # with the regularising input d: e = w - G (u + delta d)
    delta = 0.01
    Pd = H.generalized_plant(a, b, ws, 1.0, T, delta=delta)
    z = np.exp(0.2j)
    np.testing.assert_allclose(Pd(z)[:, 1], [-delta * W(z) * G(z), 0.0, -delta * G(z)], rtol=1e-9)


# ----------------------------------------------------------------------------- synthesis

@pytest.mark.slow
@pytest.mark.parametrize("name", PLANTS)
def test_bisection_brackets_feasibility(name):
    a, b = PLANTS[name]
    P = H.generalized_plant(a, b, H.regularize_weight(*H.WS_PAPER), 1.0, T, H.DELTA_DEFAULT)
    lo, hi = H.gamma_bisection(P, rtol=1e-4)
    assert 0 < lo < hi and hi - lo <= 1e-4 * hi
    assert H.is_feasible(P, hi)
    assert not H.is_feasible(P, lo)
    assert not H.is_feasible(P, 0.9 * lo)
    # bisection presumes monotone feasibility: check it above the optimum
    assert all(H.is_feasible(P, g) for g in np.geomspace(hi, 1e3, 25))
    # both of the paper's gammas are above the optimum
    assert hi < H.GAMMA_PAPER < H.GAMMA_PAPER_ALT
    with pytest.raises(H.HinfInfeasible, match="gamma_opt"):
        H.design_rdob(a, b, gamma=lo)


@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize("gamma", [H.GAMMA_PAPER, H.GAMMA_PAPER_ALT])
def test_closed_loop_stable_and_norm_below_gamma(designs, name, gamma):
    d = designs[name, gamma]
    a, b = PLANTS[name]
    # internal stability: every root of A M + z^-1 B N (K = N/M), cancelled ones included
    p1, p2 = np.convolve(a, d.k_den), np.convolve([0.0, *b], d.k_num)
    c = np.zeros(max(p1.size, p2.size))
    c[: p1.size] += p1
    c[: p2.size] += p2
    assert np.max(np.abs(roots_in_z(c))) < 1.0
    assert np.max(np.abs(roots_in_z(d.q_den))) < 1.0
    assert np.max(np.abs(roots_in_z(d.ks_den))) < 1.0
    # eq. 16 on a dense grid, from G and K directly (independent of Q/KS arithmetic)
    z = unit_circle()
    G = tfeval([0.0, *b], a, z)
    K = tfeval(d.k_num, d.k_den, z)
    S = 1.0 / (1.0 + G * K)
    Ws = tfeval(*d.ws, z)
    cost = np.sqrt(np.abs(Ws * S) ** 2 + np.abs(K * S) ** 2)
    assert np.max(cost) <= gamma
    assert d.norm <= gamma * (1 + 1e-9)
    assert np.max(cost) <= d.norm * (1 + 1e-6)  # linfnorm is the sup of the grid
    # the H-inf solution is (nearly) equiripple: the grid reaches most of gamma_opt
    assert np.max(cost) >= d.gamma_opt * 0.99


@pytest.mark.parametrize("name", PLANTS)
def test_filters_are_q_and_ks_of_eq12_15(designs, name):
    d = designs[name, H.GAMMA_PAPER]
    a, b = PLANTS[name]
    z = unit_circle(200)
    G = tfeval([0.0, *b], a, z)
    K = tfeval(d.k_num, d.k_den, z)
    Q = tfeval(d.q_num, d.q_den, z)
    KS = tfeval(d.ks_num, d.ks_den, z)
    np.testing.assert_allclose(Q, G * K / (1 + G * K), rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(KS, K / (1 + G * K), rtol=1e-4, atol=1e-9)
    # exact by construction: KS * G == Q as polynomials (one common denominator)
    np.testing.assert_array_equal(d.q_den, d.ks_den)
    np.testing.assert_allclose(np.convolve(d.ks_num, [0.0, *b]), np.convolve(d.q_num, a),
                               rtol=0, atol=1e-13)
    assert d.q_num[0] == 0.0  # strictly proper
    assert d.q_den[0] == 1.0 and d.k_den[0] == 1.0
    # minimal: python-control finds nothing more to cancel
    for num, den in ((d.q_num, d.q_den), (d.ks_num, d.ks_den), (d.k_num, d.k_den)):
        n0 = len(np.trim_zeros(np.asarray(den), "b")) - 1
        red = control.minreal(to_tf(num, den, T), tol=1e-6, verbose=False)
        assert len(np.atleast_1d(np.squeeze(red.den[0][0]))) - 1 == n0


@pytest.mark.parametrize("name", PLANTS)
def test_sensitivity_at_disturbance_frequencies(designs, name):
    d98, d1065 = designs[name, 0.98], designs[name, 1.065]
    for f in (2.5, 7.5):
        z = np.exp(2j * np.pi * f * T)
        ws = abs(tfeval(*d98.ws, z))
        s = abs(d98.s_at(f))
        # eq. 16 bounds |S| pointwise by gamma/|W_S|
        assert s <= d98.gamma / ws
        assert abs(s - abs(1.0 / (1.0 + tfeval([0, *PLANTS[name][1]], PLANTS[name][0], z)
                                       * d98.k_at(f)))) < 1e-6
        # the larger gamma relaxes the bound and S gets worse (Fig. 5's ranking)
        assert abs(d1065.s_at(f)) > s
    assert abs(d98.s_at(2.5)) < abs(d98.s_at(7.5)) < 1.0


def test_insensitive_to_eps():
    a, b = PLANTS["scan"]
    ref = H.design_rdob(a, b, eps=1e-4)
    for eps in (3e-4, 3e-5):
        d = H.design_rdob(a, b, eps=eps)
        # eps moves W_S's corner (eps/T rad/s) far below 2.5 Hz: S there barely moves
        for f in (2.5, 7.5):
            assert abs(abs(d.s_at(f)) / abs(ref.s_at(f)) - 1) < 0.01
        assert abs(d.gamma_opt / ref.gamma_opt - 1) < 0.01
        assert d.cl_radius < 1 and d.norm <= d.gamma


@pytest.mark.slow
def test_regularisation_delta():
    a, b = PLANTS["scan"]
    pure = H.design_rdob(a, b, delta=0.0)
    reg = H.design_rdob(a, b, delta=H.DELTA_DEFAULT)
    # the S/KS cost is the first column of the regularised cost: gamma_opt can only grow
    assert reg.gamma_opt >= pure.gamma_opt * (1 - 2e-4)
    assert reg.gamma_opt <= pure.gamma_opt * 1.01
    assert pure.cl_radius < 1 and pure.norm <= pure.gamma
    # a plant pole on the unit circle (eq. 62, exact ZOH) needs delta > 0
    for a1, b1 in (PLANTS["img"], H.zoh_motor()):
        with pytest.raises(ValueError, match="unit circle"):
            H.design_rdob(a1, b1, delta=0.0)
        d = H.design_rdob(a1, b1)
        assert d.cl_radius < 1 and d.norm <= d.gamma


def test_higher_order_weight():
    """(Its synthesis time is measured in benchmarks/bench_controllers.py design-timing.)"""
    a, b = PLANTS["img"]
    ws2 = (np.convolve(H.WS_PAPER[0], [1.0, -0.5]), np.convolve(H.WS_PAPER[1], [1.0, -0.8]))
    d = H.design_rdob(a, b, gamma=None, ws=ws2, wks=([0.5, 0.0], [1.0, 0.0]))
    assert d.gamma > d.gamma_opt
    assert d.cl_radius < 1 and d.norm <= d.gamma * (1 + 1e-9)


# ----------------------------------------------------------------------------- the printed K_s

def test_printed_ks_eq60_does_not_meet_eq16():
    a, b = PLANTS["scan"]
    # as printed (leading z^-1): the loop 1/(1+GK) is unstable
    c = H.check_loop(a, b, *H.KS_PAPER)
    assert not c.stable and c.radius > 1.1
    # read as MATLAB's z-form (no leading z^-1): stable, but ||K S|| >> 0.98
    c2 = H.check_loop(a, b, *H.KS_PAPER_NO_DELAY)
    assert c2.stable
    z = unit_circle()
    K = tfeval(*H.KS_PAPER_NO_DELAY, z)
    KS = K / (1 + tfeval([0.0, *b], a, z) * K)
    # at the Nyquist frequency S ~ 1, so |K S| ~ |K| = 1.443 > 0.98 already
    assert abs(KS[-1]) > 1.4
    assert c2.ks_norm >= np.max(np.abs(KS)) * (1 - 1e-6)
    assert c2.norm >= c2.ks_norm > H.GAMMA_PAPER
    # our own design at the same gamma does meet it
    d = H.design_rdob(a, b, gamma=H.GAMMA_PAPER)
    assert H.check_loop(a, b, d.k_num, d.k_den).norm <= H.GAMMA_PAPER
