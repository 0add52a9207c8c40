"""Baselines of the robust-mode benchmark: LQG (bilateral.control.lqg) and PID + Smith (pid_smith)."""

from __future__ import annotations

import json
import math
import random
import warnings
from dataclasses import replace

import numpy as np
import pytest


from bilateral.control import lqg as L  # noqa: E402
from bilateral.control import pid_smith as P  # noqa: E402
from bilateral.control.interface import DIVERGED  # noqa: E402
from bilateral.sim import bench as B  # noqa: E402

warnings.simplefilter("ignore", FutureWarning)


def test_lqg_design_is_stable_and_uses_both_sensors():
    d = L.design_lqg()
    for ax in d.axes:
        assert max(ax.poles_est) < 1.0
        M = np.asarray(ax.M)
        assert M.shape == (2 + d.params.dist_order + d.params.delay, 2)
        assert np.all(np.abs(M[:3]) > 0)  # both the encoder and the delayed measurement are used
    assert max(d.poles_cl) < 1.0


@pytest.mark.slow
def test_lqg_is_the_linear_optimal_reference_on_bench_b():
    lqg = B.record("lqg", B.BENCHES["bench-B"])
    robust = B.record("robust", B.BENCHES["bench-B"])
    assert not lqg["diverged"]
    assert lqg["track_s_rms"] < 0.0075 and lqg["track_i_rms"] < 0.0135 and lqg["sync_rms"] < 0.0155
    assert lqg["u_i_rms"] < 1.05 * robust["u_i_rms"]  # at comparable control effort
    assert lqg["sync_rms"] <= robust["sync_rms"]


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["pid-smith", "lqg"])
def test_baselines_survive_plus_minus_20_percent(variant):
    for K_scale, tau_scale in (((0.8, 1.2), (1.2, 0.8)), ((1.2, 0.8), (0.8, 1.2))):
        r = B.record(variant, replace(B.BENCHES["bench-B"], plant="continuous", K_scale=K_scale,
                                      tau_scale=tau_scale))
        assert not r["diverged"] and r["sync_rms"] < 0.025


@pytest.mark.parametrize("variant", ["pid-smith", "lqg"])
def test_baseline_state_roundtrip_and_divergence_latch(variant):
    ctrl = B.make_controller(variant)
    rng = random.Random(5)
    inputs = [(0.1 * k, 0.1 * (k + 1), [rng.gauss(0, 0.01)] * 2, [rng.gauss(0, 0.01)] * 2) for k in range(150)]
    for a in inputs[:100]:
        ctrl.step(*a)
    saved = json.loads(json.dumps(ctrl.get_state()))
    first = [(ctrl.step(*a), ctrl.u + ctrl.d_hat)[1] for a in inputs[100:]]
    ctrl.set_state(saved)
    assert first == [(ctrl.step(*a), ctrl.u + ctrl.d_hat)[1] for a in inputs[100:]]
    assert ctrl.step(0.0, 0.0, [float("inf"), 0.0], [0.0, 0.0]) == DIVERGED
    assert all(math.isfinite(v) for v in ctrl.u)


def test_pid_smith_cross_coupling_is_the_sync_mode_gain():
    # e~_i = e_i + kc (y^_p - y^_i): the sync mode sees kp (1 + 2 kc), the common mode kp
    p = P.PIDSmithParameters(kp=0.01, kd=0.0, kc=1.0)
    ctrl = P.pid_smith_controller(p)
    ctrl.step(0.0, 0.0, [0.01, -0.01], [0.0, 0.0])  # a pure sync-mode measurement
    u_sync = ctrl.uf
    ctrl2 = P.pid_smith_controller(p)
    ctrl2.step(0.0, 0.0, [0.01, 0.01], [0.0, 0.0])  # a pure common-mode measurement
    u_common = ctrl2.uf
    assert u_sync[0] == pytest.approx(3.0 * u_common[0], rel=1e-9)
    assert u_sync[1] == pytest.approx(-3.0 * u_common[1], rel=1e-9)
