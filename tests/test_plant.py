import numpy as np
import pytest
from scipy.signal import cont2discrete

from bilateral.control.plant import DETECTOR, SCAN_MIRROR, identify, zoh_model
from bilateral.plants.motor import MotorPlant


@pytest.mark.parametrize("model, K, tau", [(SCAN_MIRROR, 700.0, 0.004), (DETECTOR, 600.0, 0.003428)])
def test_identification_within_half_a_percent(model, K, tau):
    servo = identify(model)
    assert servo.K == pytest.approx(K, rel=5e-3)
    assert servo.tau == pytest.approx(tau, rel=5e-3)


def test_printed_scan_mirror_pole_is_slightly_unstable():
    poles = np.sort(np.abs(SCAN_MIRROR.poles))
    assert poles[-1] > 1.0 and poles[-1] == pytest.approx(1.00127, abs=1e-5)
    # the exact model has its integrator pole on the unit circle
    exact = zoh_model(700.0, 0.004)
    assert np.max(np.abs(exact.poles)) == pytest.approx(1.0, abs=1e-12)
    assert exact.a[1] == pytest.approx(-1.60653, abs=1e-5)


@pytest.mark.parametrize("K, tau, h", [(700.0, 0.004, 0.002), (600.0, 0.003428, 0.001), (650.0, 0.0035, 0.005)])
def test_zoh_model_matches_scipy(K, tau, h):
    num, den, _ = cont2discrete(([K], [tau, 1.0, 0.0]), h, method="zoh")
    num = np.squeeze(num)
    m = zoh_model(K, tau, h)
    # scipy: descending powers of z with den monic; ours: z^-1 (b0 + b1 z^-1)/(1 + a1 z^-1 + a2 z^-2)
    np.testing.assert_allclose(den, m.a, rtol=1e-12)
    np.testing.assert_allclose(num[1:], m.b, rtol=1e-10)
    assert abs(num[0]) < 1e-12


def test_continuous_motor_is_exact_zoh():
    K, tau, h = 700.0, 0.004, 0.002
    m = zoh_model(K, tau, h)
    plant = MotorPlant(K, tau, model="continuous")
    rng = np.random.default_rng(1)
    v = rng.standard_normal(200)
    y = [0.0, 0.0]
    vs = [0.0, 0.0]
    for k in range(200):
        plant.step(v[k], 0.0, h)
        vs = [v[k], vs[0]]
        y = [-m.a[1] * y[0] - m.a[2] * y[1] + m.b[0] * vs[0] + m.b[1] * vs[1], y[0]]
        assert plant.theta == pytest.approx(y[0], rel=1e-9, abs=1e-12)


def test_printed_motor_runs_the_difference_equation():
    plant = MotorPlant(model="printed-discrete", a=SCAN_MIRROR.a, b=SCAN_MIRROR.b)
    a, b = SCAN_MIRROR.a, SCAN_MIRROR.b
    y1 = y2 = v1 = v2 = 0.0
    for k in range(50):
        u, d = np.sin(0.3 * k), 0.1
        plant.step(u, d, 0.002)
        y = -a[1] * y1 - a[2] * y2 + b[0] * (u + d) + b[1] * v1
        y2, y1, v2, v1 = y1, y, v1, u + d
        assert plant.theta == y
    with pytest.raises(ValueError, match="dt"):
        plant.step(0.0, 0.0, 0.001)


def test_motor_refuses_bad_parameters():
    for kw in ({"K": 0.0}, {"tau": -1.0}, {"model": "nope"}, {"coulomb": -1.0}):
        with pytest.raises(ValueError):
            MotorPlant(**kw)


@pytest.mark.slow
def test_nonlinear_integrator_converges_to_reference_solution():
    # ETD-RK2 is second order in the sub-step: halving it cuts the error ~4x
    def run(sub):
        p = MotorPlant(700.0, 0.004, coulomb=0.0, imbalance=0.3, max_substep=sub)
        for k in range(100):
            p.step(0.05 * np.sin(0.05 * k), 0.0, 0.002)
        return p.theta

    ref = run(2e-6)
    e1 = abs(run(2e-4) - ref)
    e2 = abs(run(1e-4) - ref)
    assert e2 < e1 / 3.0
    assert e1 < 1e-6


def test_motor_state_roundtrip():
    p = MotorPlant(model="printed-discrete")
    for k in range(5):
        p.step(1.0, 0.0, 0.002)
    st = p.get_state()
    a = [p.step(0.5, 0.1, 0.002) or p.theta for _ in range(5)]
    p.set_state(st)
    b = [p.step(0.5, 0.1, 0.002) or p.theta for _ in range(5)]
    assert a == b
