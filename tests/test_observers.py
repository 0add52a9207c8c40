"""Run-time disturbance observers: RDOB, traditional DOB, NoObserver."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from bilateral.control.filters import Filter
from bilateral.control.observers import (DOB, PAPER_QS_DEN, PAPER_QS_NUM, RDOB, NoObserver,
                                         Observer)
from bilateral.control.plant import difference_response
from bilateral.control.polynomials import roots_in_z
from bilateral.parameters.motor import PRINTED_MODELS

T = 0.002
A_SCAN, B_SCAN = PRINTED_MODELS["scan_mirror"]
A_IMG, B_IMG = PRINTED_MODELS["detector"]
PLANTS = {"scan": (A_SCAN, B_SCAN), "img": (A_IMG, B_IMG)}


@pytest.fixture(scope="module")
def designs():
    from bilateral.control import hinf

    return {name: hinf.design_rdob(a, b, gamma=0.98) for name, (a, b) in PLANTS.items()}




def run(obs, y, u):
    out = []
    for yk, uk in zip(y, u):
        out.append(obs.update(yk))
        obs.apply(uk)
    return np.array(out)


def zeval(p, z):
    return np.polyval(np.asarray(p, float)[::-1], 1.0 / z)


def signals(n, seed):
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    u = 0.3 * np.sin(0.05 * k) + 0.05 * rng.standard_normal(n)
    d = 0.1 * np.sin(2 * np.pi * 3.0 * k * T) + 0.02 * rng.standard_normal(n)
    return u, d


# ----------------------------------------------------------------------------- algebra

@pytest.mark.parametrize("name", PLANTS)
def test_rdob_estimate_is_q_times_d(designs, name):
    a, b = PLANTS[name]
    des = designs[name]
    u, d = signals(1000, 1)
    y = difference_response(a, b, list(u + d))
    d_hat = run(RDOB.from_design(des), y, u)
    qd = np.array([f for f in map(Filter(des.q_num, des.q_den).step, d)])
    # exact algebra up to round-off, which scales with the size of y (KS y - Q u cancels)
    assert np.max(np.abs(d_hat - qd)) <= 1e-12 * max(1.0, np.max(np.abs(y)))


@pytest.mark.parametrize("name", PLANTS)
def test_dob_estimate_is_qs_times_delayed_d(name):
    a, b = PLANTS[name]
    u, d = signals(1000, 2)
    y = difference_response(a, b, list(u + d))
    d_hat = run(DOB(a, b), y, u)
    d_prev = np.concatenate([[0.0], d[:-1]])  # d(k-1)
    f = Filter(PAPER_QS_NUM, PAPER_QS_DEN)
    ref = np.array([f.step(x) for x in d_prev])
    assert np.max(np.abs(d_hat - ref)) <= 1e-12 * max(1.0, np.max(np.abs(y)))


def test_rdob_uses_only_past_inputs(designs):
    """d_hat(k) must not depend on u(k): change u(k) after update -> same d_hat(k)."""
    des = designs["scan"]
    o1, o2 = RDOB.from_design(des), RDOB.from_design(des)
    for k in range(50):
        y = math.sin(0.1 * k)
        assert o1.update(y) == o2.update(y)
        o1.apply(0.3 * k)
        o2.apply(0.3 * k if k < 49 else -5.0)
    assert o1.update(0.2) != o2.update(0.2)  # ... but d_hat(k+1) does


# ----------------------------------------------------------------------------- paper's sinusoids

@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize("f_hz", [2.5, 7.5])
def test_estimation_error_bounded_by_sensitivity(designs, name, f_hz):
    a, b = PLANTS[name]
    des = designs[name]
    n = int(round(3.0 / T))
    k = np.arange(n)
    d = 0.1 * np.sin(2 * np.pi * f_hz * k * T)
    u = np.zeros(n)
    y = difference_response(a, b, list(u + d))
    z = np.exp(2j * np.pi * f_hz * T)
    after = k[1:] * T >= 1.0

    err = (run(RDOB.from_design(des), y, u)[1:] - d[:-1])[after]  # vs d(k-1)
    q = zeval(des.q_num, z) / zeval(des.q_den, z)
    s = abs(1.0 - q)
    # steady state: d_hat - d(k-1) = (Q - z^-1) d, amplitude 0.1 |Q - e^{-jwT}|
    amp = 0.1 * abs(q - 1.0 / z)
    margin = 1e-4  # decaying transient of the stable filter
    assert np.max(np.abs(err)) <= 0.1 * s + margin
    assert np.max(np.abs(err)) <= amp + margin
    assert abs(np.sqrt(np.mean(err ** 2)) - amp / math.sqrt(2)) <= margin
    assert np.max(np.abs(err)) >= 0.9 * amp  # the bound is reached: not vacuous

    err_dob = (run(DOB(a, b), y, u)[1:] - d[:-1])[after]
    qs = zeval(PAPER_QS_NUM, z) / zeval(PAPER_QS_DEN, z)
    amp_dob = 0.1 * abs(qs - 1.0)  # d_hat = Q_S d(k-1) exactly
    assert np.max(np.abs(err_dob)) <= amp_dob + margin
    assert np.max(np.abs(err_dob)) >= 0.9 * amp_dob


def test_printed_qs_is_stable():
    r = roots_in_z(PAPER_QS_DEN)
    assert r.size == 3 and np.max(np.abs(r)) < 1.0
    assert np.max(np.abs(r)) > 0.97  # lightly damped
    assert abs(sum(PAPER_QS_NUM) / sum(PAPER_QS_DEN) - 1.0) < 1e-3  # unit DC gain


# ----------------------------------------------------------------------------- interface

def observers_under_test(designs):
    return [RDOB.from_design(designs["scan"]), DOB(A_SCAN, B_SCAN), NoObserver()]


def test_state_save_restore_and_reset(designs):
    u, d = signals(600, 3)
    y = difference_response(*PLANTS["scan"], list(u + d))
    for obs in observers_under_test(designs):
        fresh = run(obs, y[:100], u[:100])
        run(obs, y[:300], u[:300])
        st = obs.get_state()
        assert isinstance(st, list) and all(isinstance(x, float) for x in st)
        assert len(st) == obs.state_size
        tail = run(obs, y[300:], u[300:])
        obs.set_state(st)
        np.testing.assert_array_equal(run(obs, y[300:], u[300:]), tail)
        # mid-step state (after update, before apply) too
        obs.set_state(st)
        obs.update(y[300])
        st2 = obs.get_state()
        obs.apply(u[300])
        a1 = run(obs, y[301:], u[301:])
        obs.set_state(st2)
        obs.apply(u[300])
        np.testing.assert_array_equal(run(obs, y[301:], u[301:]), a1)
        obs.reset()
        np.testing.assert_array_equal(run(obs, y[:100], u[:100]), fresh)
        with pytest.raises(ValueError):
            obs.set_state(st + [0.0])


def test_protocol_order_enforced(designs):
    for obs in observers_under_test(designs):
        assert isinstance(obs, Observer)
        with pytest.raises(RuntimeError):
            obs.apply(1.0)
        obs.update(0.0)
        with pytest.raises(RuntimeError):
            obs.update(0.0)
        obs.apply(0.0)


def test_no_observer_is_zero():
    obs = NoObserver()
    for y in (1.0, -3.0, 1e6):
        assert obs.update(y) == 0.0
        obs.apply(2.0 * y)
    assert obs.get_state() == [0.0, 0.0]


def test_constructor_validation(designs):
    des = designs["scan"]
    with pytest.raises(ValueError, match="strictly proper"):
        RDOB(des.ks_num, des.ks_den, [0.1, *des.q_num[1:]], des.q_den)
    with pytest.raises(ValueError):
        RDOB(des.ks_num, des.ks_den, des.q_num, [0.0, 1.0])
    with pytest.raises(ValueError):
        RDOB([float("nan")], [1.0], des.q_num, des.q_den)
    with pytest.raises(ValueError):
        DOB(A_SCAN, [0.0, 0.3])
    # coefficient lists (FMU parameters) work as well as numpy arrays
    o = RDOB(list(des.ks_num), list(des.ks_den), list(des.q_num), list(des.q_den))
    assert o.update(1.0) == RDOB.from_design(des).update(1.0)


def test_runtime_module_imports_no_design_libraries():
    code = ("import sys, bilateral.control.observers; "
            "print(','.join(m for m in ('control', 'slycot', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
