import numpy as np
import pytest

from bilateral.control.gpc import (
    DelayPredictor,
    diophantine,
    prediction_matrix,
    prediction_polynomials,
    step_response_coefficients,
)
from bilateral.control.plant import DETECTOR, SCAN_MIRROR
from bilateral.control.polynomials import DELTA, polyadd, polymul


@pytest.mark.parametrize("model", [SCAN_MIRROR, DETECTOR])
@pytest.mark.parametrize("j", range(1, 16))
def test_diophantine_identity(model, j):
    e, f = diophantine(model.a, j)
    assert e.size == j and f.size == 3
    lhs = polyadd(polymul(e, polymul(model.a, DELTA)), np.concatenate([np.zeros(j), f]))
    expected = np.zeros(lhs.size)
    expected[0] = 1.0
    np.testing.assert_allclose(lhs, expected, atol=1e-10)


def test_ten_step_predictor_coefficients_amplify_noise():
    # F_10 of the scan mirror: the predictor's gain on the (noisy) measurement
    _, f = diophantine(SCAN_MIRROR.a, 10)
    assert f.sum() == pytest.approx(1.0, abs=1e-9)  # a constant output is predicted as itself
    assert np.linalg.norm(f) > 40.0


def test_step_response_and_prediction_matrix():
    a, b = SCAN_MIRROR.a, SCAN_MIRROR.b
    g = step_response_coefficients(a, b, 6)
    # step response of z^-1 B/A from the difference equation, shifted by one sample
    y = [0.0, 0.0]
    resp = []
    for k in range(7):
        u1 = 1.0 if k >= 1 else 0.0
        u2 = 1.0 if k >= 2 else 0.0
        yk = -a[1] * y[0] - a[2] * y[1] + b[0] * u1 + b[1] * u2
        y = [yk, y[0]]
        resp.append(yk)
    np.testing.assert_allclose(g, resp[1:], rtol=1e-12)
    m = prediction_matrix(a, b, 6)
    assert np.allclose(np.triu(m, 1), 0.0) and np.allclose(np.diag(m), b[0])
    _, gj = prediction_polynomials(a, b, 6)
    np.testing.assert_allclose(gj[:6], g)


@pytest.mark.parametrize("delay", [1, 4, 10, 13])
def test_exact_prediction_open_loop(delay):
    """Model == plant, no noise: y^(now) equals the true output to 1e-9."""
    a, b = SCAN_MIRROR.a, SCAN_MIRROR.b
    pred = DelayPredictor(a, b, delay)
    rng = np.random.default_rng(delay)
    y_hist = [0.0] * (delay + 3)  # y(now), y(now-1), ...
    u_prev = [0.0, 0.0]
    y_now = 0.0
    y_prev = 0.0
    for k in range(400):
        pred.push_measurement(y_hist[delay])  # y(now - delay)
        now, free = pred.predict()
        assert now == pytest.approx(y_now, abs=1e-9)
        du = rng.standard_normal() * 0.1
        u = u_prev[0] + du
        y_next = -a[1] * y_now - a[2] * y_prev + b[0] * u + b[1] * u_prev[0]
        assert free + pred.g0 * du == pytest.approx(y_next, abs=1e-9)
        pred.push_increment(du)
        u_prev = [u, u_prev[0]]
        y_prev, y_now = y_now, y_next
        y_hist = [y_now] + y_hist[:-1]
