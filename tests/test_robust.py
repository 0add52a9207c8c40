"""Robust mode (bilateral.control.robust): the design choices, the benchmark targets, robustness."""

from __future__ import annotations

import json
import math
import random
import warnings
from dataclasses import replace

import numpy as np
import pytest


from bilateral.control import robust as R  # noqa: E402
from bilateral.control.gpc import prediction_polynomials  # noqa: E402
from bilateral.control.interface import DIVERGED, OK  # noqa: E402
from bilateral.control.plant import SCAN_MIRROR  # noqa: E402
from bilateral.control.smith import NominalModel, SmithPredictor  # noqa: E402
from bilateral.sim import bench as B  # noqa: E402
from bilateral.sim import scenarios  # noqa: E402

warnings.simplefilter("ignore", FutureWarning)


def rec(variant, name="bench-B", **kw):
    bench_kw = {k: kw.pop(k) for k in list(kw) if k in B.Bench.__dataclass_fields__}
    return B.record(variant, replace(B.BENCHES[name], **bench_kw), **kw)


@pytest.fixture(scope="module")
def bench_b():
    """bench-B, printed and continuous plant, for the variants the targets compare."""
    out = {}
    for plant in ("printed", "continuous"):
        for v in ("paper-sat", "robust", "pid-smith", "lqg"):
            out[plant, v] = rec(v, plant=plant)
    return out


# -- the design choices ------------------------------------------------------------

def test_band_designed_rdob_suppresses_the_disturbance_band():
    d = R.design_robust()
    (s_scan, _), (_, s_det) = d.s_at_band
    assert s_scan < 2e-3  # |1 - Q| at 2.5 Hz on the scan mirror (paper's RDOB: 0.10)
    assert s_det < 1e-2  # |1 - Q| at 7.5 Hz on the detector (paper's RDOB: 0.30)
    paper = scenarios.rdob_design(SCAN_MIRROR, 0.98)
    assert abs(paper.s_at(2.5)) > 50 * s_scan
    assert abs(paper.s_at(7.5)) > 30 * s_det
    for ax in d.rdob:
        assert ax.radius < 1.0
        assert ax.fit_error < 1e-2
        assert ax.q_num[0] == 0.0  # Q strictly proper


def test_smith_predictor_is_exact_and_has_noise_gain_one():
    K, tau, d = 700.0, 0.004, 10
    plant = NominalModel(K, tau)
    sp = SmithPredictor(K, tau, d)
    rng = random.Random(3)
    delayed = [0.0] * d
    errs, noise_errs = [], []
    for k in range(400):
        n = 0.01 * rng.gauss(0.0, 1.0)
        y_m = delayed.pop(0)  # theta(k - d)
        delayed.append(plant.theta)
        y_hat = sp.predict(y_m + n)
        errs.append(y_hat - n - plant.theta)  # the prediction without the noise is exact
        noise_errs.append((y_hat - plant.theta) - n)
        u = math.sin(0.05 * k) + 0.3 * rng.gauss(0.0, 1.0)
        sp.advance(u)
        plant.advance(u)
    assert max(abs(e) for e in errs) < 1e-9
    assert max(abs(e) for e in noise_errs) < 1e-9  # the measurement enters once: noise gain 1
    # ... while the GPC predictor of eq. (22) multiplies it by ||F_10|| ~ 45
    f, _ = prediction_polynomials(SCAN_MIRROR.a, SCAN_MIRROR.b, 10)
    np.testing.assert_allclose(f, [24.15, -36.26, 13.10], atol=0.01)
    assert np.linalg.norm(f) > 40


def test_increment_law_does_not_invert_the_b_zero():
    one_step = R.correction_loop_poles(R.RobustParameters(horizon=1, beta=0.0))
    two_step = R.correction_loop_poles(R.RobustParameters(horizon=2, beta=0.0))
    assert min(one_step.real) == pytest.approx(SCAN_MIRROR.zero, abs=2e-3)  # -0.847: B inverted
    assert min(two_step.real) > -0.2
    assert max(abs(two_step)) < 1.0


def test_per_axis_solve_needs_the_two_step_horizon():
    assert R.correction_loop_radius(R.RobustParameters(horizon=1, beta=1.0)) > 1.5
    for beta in (0.0, 1.0, 4.0, 8.0):
        assert R.correction_loop_radius(R.RobustParameters(horizon=2, beta=beta)) < 1.0
    with pytest.raises(ValueError, match="horizon = 1"):
        R.RobustParameters(horizon=1, beta=1.0).validate()


# -- the benchmark -----------------------------------------------------------------

def test_robust_beats_paper_sat_by_3x_on_sync(bench_b):
    for plant in ("printed", "continuous"):
        paper, robust = bench_b[plant, "paper-sat"], bench_b[plant, "robust"]
        assert not paper["diverged"] and not robust["diverged"]
        assert robust["sync_rms"] * 3.0 <= paper["sync_rms"]


def test_robust_meets_the_targets_on_bench_b(bench_b):
    for plant in ("printed", "continuous"):
        r, pid, lqg = (bench_b[plant, v] for v in ("robust", "pid-smith", "lqg"))
        assert r["track_s_rms"] <= 0.010
        assert r["track_i_rms"] <= 0.016
        assert r["sync_rms"] <= 0.019
        assert r["sync_rms"] <= 1.5 * lqg["sync_rms"]
        assert r["u_s_rms"] <= pid["u_s_rms"] * (1 + 1e-3)
        assert r["u_i_rms"] <= pid["u_i_rms"] * (1 + 1e-3)


@pytest.mark.slow
def test_robust_meets_the_targets_on_bench_a():
    for plant in ("printed", "continuous"):
        r = rec("robust", "bench-A", plant=plant)
        assert r["track_s_rms"] <= 0.010 and r["track_i_rms"] <= 0.016 and r["sync_rms"] <= 0.019


@pytest.mark.parametrize("K_scale,tau_scale", [
    ((0.8, 0.8), (0.8, 0.8)), ((0.8, 0.8), (1.2, 1.2)), ((1.2, 1.2), (0.8, 0.8)),
    ((1.2, 1.2), (1.2, 1.2)), ((0.8, 1.2), (1.2, 0.8)), ((1.2, 0.8), (0.8, 1.2)),
])
@pytest.mark.slow
def test_no_divergence_over_plus_minus_20_percent(K_scale, tau_scale):
    r = rec("robust", plant="continuous", K_scale=K_scale, tau_scale=tau_scale)
    assert not r["diverged"]
    assert r["sync_rms"] < 0.02 and r["sync_max_all"] < 0.1


@pytest.mark.slow
def test_sync_error_decreases_with_beta():
    # where the coupling has work to do: observer off, K +-20 % on the two motors (opposite),
    # sine reference without disturbances, noisy sensors
    syncs = [rec("robust", plant="continuous", K_scale=(1.2, 0.8), disturbances=B.NO_DISTURBANCE,
                 seed=1, observer=0, beta=beta)["sync_rms"] for beta in (0.0, 1.0, 3.0)]
    assert syncs[0] > syncs[1] > syncs[2]
    assert syncs[2] < 0.6 * syncs[0]


@pytest.mark.slow
def test_stable_over_60_s_on_the_printed_plant():
    r = B.record("robust", B.BENCHES["bench-B-60s"])
    assert not r["diverged"]
    assert r["sync_rms"] < 0.019 and r["track_s_rms"] < 0.010


# -- the controller interface --------------------------------------------------------

def test_state_save_restore_reproduces_the_run():
    ctrl = B.make_controller("robust")
    rng = random.Random(7)
    inputs = [(math.sin(0.01 * k), math.sin(0.01 * (k + 1)), [rng.gauss(0, 0.01), rng.gauss(0, 0.01)],
               [rng.gauss(0, 0.01), rng.gauss(0, 0.01)]) for k in range(300)]
    for args in inputs[:200]:
        ctrl.step(*args)
    saved = json.loads(json.dumps(ctrl.get_state()))  # JSON-able
    first = []
    for args in inputs[200:]:
        ctrl.step(*args)
        first.append(ctrl.u + ctrl.uf + ctrl.d_hat + ctrl.y_hat + ctrl.s)
    ctrl.set_state(saved)
    again = []
    for args in inputs[200:]:
        ctrl.step(*args)
        again.append(ctrl.u + ctrl.uf + ctrl.d_hat + ctrl.y_hat + ctrl.s)
    assert first == again


def test_divergence_latches_and_holds_finite_outputs():
    ctrl = B.make_controller("robust")
    assert ctrl.step(0.0, 0.0, [0.0, 0.0], [0.0, 0.0]) == OK
    assert ctrl.step(0.0, 0.0, [float("nan"), 0.0], [0.0, 0.0]) == DIVERGED
    assert ctrl.step(0.0, 0.0, [0.0, 0.0], [0.0, 0.0]) == DIVERGED
    assert all(math.isfinite(v) for v in ctrl.u + ctrl.uf)


def test_parameter_list_is_flat():
    params = R.parameter_list()
    assert all(isinstance(v, (int, float)) for v in params.values())
    assert params["beta"] == 1.0 and params["horizon"] == 2


@pytest.mark.slow
def test_bench_scenarios_are_registered():
    res = scenarios.evaluate("bench-C")
    assert set(res) == set(B.VARIANTS)
    rec_ = res["robust"]["noise-0"]
    assert not rec_["diverged"] and rec_["sync_rms"] < 0.01
    assert res["paper"]["noise-0"]["sync_rms"] > 10 * rec_["sync_rms"]
