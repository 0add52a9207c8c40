"""The adaptive mode (docs/adaptive.md) and the lqg-oracle: building blocks, the issue-16 targets, the FMU.

The targets are asserted on the benches of bilateral.sim.bench (``benchmarks/bench_adaptive.py targets``
prints the full table, both plants, every corner); here a subset that runs in about a minute.
"""

from __future__ import annotations

import cmath
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from bilateral.control import adaptive as A
from bilateral.control import lqg
from bilateral.fmi.controller.from_fmu import adaptive_from_fmu
from bilateral.fmi.controller.to_fmu import adaptive_fmu_parameters
from bilateral.sim import bench as B
from bilateral.sim.metrics import closed_loop_record

import adaptive_bench as AB  # tests/adaptive_bench.py

warnings.simplefilter("ignore")


@pytest.fixture(scope="module")
def design():
    return A.design_adaptive()


def _bench(name, **changes):
    return replace(B.BENCHES[name], **changes)


# -- building blocks -------------------------------------------------------------------------------
def test_frequency_tracker_finds_a_line_in_noise_from_a_far_start():
    rng = np.random.default_rng(0)
    dt = 0.002
    for f in (1.5, 7.0, 18.0):
        tr = A.FrequencyTracker(10.0, 0.5, 40.0, 0.95, 0.98, 1e4, 0.2, dt)
        for k in range(1500):
            tr.update(0.1 * math.sin(2 * math.pi * f * k * dt) + 0.02 * rng.standard_normal())
        assert abs(tr.theta / (2 * math.pi * dt) - f) < 0.02 * f
        assert tr.ratio < 0.2  # the line dominates
    tr = A.FrequencyTracker(10.0, 0.5, 40.0, 0.95, 0.98, 1e4, 0.2, dt)
    for k in range(1500):
        tr.update(0.1 * rng.standard_normal())
    assert tr.ratio > 0.5  # white: no line


def test_line_observer_error_poles_are_placed():
    """A (I - L h) has the poles r e^{+-j theta} and r0 (A8), for any complex gain q and DC gain q0 of the
    measuring filter."""
    r, r0 = 0.95, 0.9
    for theta, q, q0 in ((0.03, 0.8 - 0.3j, 1.0), (0.2, 1.1 + 0.4j, 0.9), (1.0, 0.2 - 0.9j, 1.0)):
        cols = []
        for e in np.eye(3):  # the error map, column by column (m = 0: pure error dynamics)
            ob = A.LineObserver(r, r0)
            ob.set_state(e)
            ob.update(0.0, theta, q, q0)
            cols.append(ob.get_state())
        ev = np.linalg.eigvals(np.array(cols).T)
        assert sorted(np.angle(ev)) == pytest.approx([-theta, 0.0, theta], abs=1e-9)
        assert sorted(np.abs(ev)) == pytest.approx([r0, r, r], abs=1e-9)


def test_line_observer_separates_a_line_from_a_constant_load():
    """A line on a constant, seen through a filter: the phasor is the line's alone (no DC bias: issue 23's
    standing offset) and the constant is the load's."""
    theta, q, q0 = 2 * math.pi * 6.0 * 0.002, cmath.rect(0.4, -1.1), 0.97
    ob = A.LineObserver(math.exp(-0.002 / 0.02), math.exp(-0.002 / 0.3))
    for k in range(4000):
        x1, _, x0 = ob.update((q * cmath.exp(1j * theta * k)).real * 0.1 + q0 * 0.05, theta, q, q0)
    assert x1 == pytest.approx(0.1 * math.cos(theta * 3999), abs=1e-9)
    assert x0 == pytest.approx(0.05, abs=1e-9)


# -- the targets (bench conventions, both plants where it is cheap) ------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("plant", AB.PLANTS)
def test_bench_b_targets(plant):
    r = B.record("adaptive", _bench("bench-B", plant=plant))
    assert not r["diverged"]
    assert r["sync_rms"] <= 0.008 and r["track_s_rms"] <= 0.006 and r["track_i_rms"] <= 0.009
    robust = B.record("robust", _bench("bench-B", plant=plant))
    assert r["sync_rms"] < 0.6 * robust["sync_rms"]
    assert r["u_s_rms"] <= 1.01 * robust["u_s_rms"] and r["u_i_rms"] <= 1.01 * robust["u_i_rms"]


@pytest.mark.slow
@pytest.mark.parametrize("plant", AB.PLANTS)
@pytest.mark.parametrize("name", ("bench-B-swapped", "bench-B-15Hz"))
def test_other_frequencies(name, plant):
    r = B.record("adaptive", _bench(name, plant=plant))
    assert not r["diverged"] and r["sync_rms"] <= 0.03
    assert B.record("robust", _bench(name, plant=plant))["sync_rms"] > 0.1  # what the robust mode does here


@pytest.mark.slow
def test_frequency_campaign_draws_in_plain_python():
    """The draws of ssp/campaigns/disturbance-frequency.toml (printed plant): worst sync <= 0.03, none diverged."""
    draws = AB.campaign_draws()
    assert len(draws) == 10 and all(1.0 <= f <= 20.0 for fs, fi, _ in draws for f in (fs, fi))
    recs = [B.record("adaptive", AB.campaign_bench(fs, fi, seed)) for fs, fi, seed in draws]
    assert not any(r["diverged"] for r in recs)
    assert max(r["sync_rms"] for r in recs) <= 0.03


def test_chirp_is_tracked():
    r = B.record("adaptive", B.BENCHES["bench-chirp"])  # metrics over [1, 10] s
    assert not r["diverged"] and r["sync_rms"] <= 0.03


def test_band_limited_random_no_worse_than_robust():
    b = B.BENCHES["bench-random"]
    a, r = B.record("adaptive", b), B.record("robust", b)
    # the bench metric (rms) no worse; the gate stays almost shut on a line-free disturbance, so the
    # peak is the robust mode's to within a few ppm (measured: +1.1e-6 relative with the shared noise)
    assert a["sync_rms"] <= r["sync_rms"]
    assert a["sync_max"] <= r["sync_max"] * (1 + 1e-5)


def test_adaptation_settles_within_2_s_of_a_frequency_change():
    st = AB.step_response()
    assert st["settle_s"] <= 2.0 and st["settle_i"] <= 2.0
    assert st["sync_rms_after_2s"] <= 0.03


def test_no_line_falls_back_to_the_robust_mode():
    """bench-A (noise only): the gate stays shut after the start, and the result is the robust mode's."""
    rec = AB.Recorder(A.adaptive_controller())
    tr = B.run("adaptive", B.BENCHES["bench-A"], controller=rec)
    g = np.array(rec.g)
    assert g[tr.t >= 1.0].max() < 0.05
    a = B.record("adaptive", B.BENCHES["bench-A"])
    r = B.record("robust", B.BENCHES["bench-A"])
    assert a["sync_rms"] == pytest.approx(r["sync_rms"], rel=0.03)


@pytest.mark.parametrize("ks, ts", (((1.2, 1.2), (0.8, 0.8)), ((0.8, 1.2), (1.2, 0.8))))
def test_plant_uncertainty(ks, ts):
    r = B.record("adaptive", _bench("bench-B", plant="continuous", K_scale=ks, tau_scale=ts))
    assert not r["diverged"] and r["sync_rms"] <= 0.03


@pytest.mark.slow
def test_60_s():
    r = B.record("adaptive", B.BENCHES["bench-B-60s"])
    assert not r["diverged"] and r["sync_rms"] <= 0.01


def _assert_state_round_trip(name: str, duration: float, ran=lambda c: None) -> None:
    """A controller run on bench ``name`` for ``duration`` s (``ran(controller)`` checks it there) and a
    fresh one given its state take one more step to the same output and state."""
    c1 = A.adaptive_controller()
    B.run("adaptive", _bench(name, duration=duration), controller=c1)
    ran(c1)
    c2 = A.adaptive_controller()
    c2.set_state(c1.get_state())
    for c in (c1, c2):
        c.step(0.1, 0.11, [0.01, 0.02], [0.03, 0.04])
    assert c1.u == c2.u and c1.get_state() == c2.get_state()


def test_state_save_restore_is_exact():
    _assert_state_round_trip("bench-B", 0.6)


# -- the lqg-oracle ----------------------------------------------------------------------------------
def test_lqg_without_oscillator_is_unchanged():
    """The oscillator fields default to 0: the plain lqg's design and run are bit-identical."""
    b = _bench("bench-B", duration=1.0, t_ss=0.5)
    t1 = B.run("lqg", b)
    t2 = B.run("lqg", b, controller=lqg.lqg_controller(lqg.LQGParameters(osc_hz_s=0.0, osc_hz_I=0.0)))
    assert np.array_equal(t1.u, t2.u)


def test_lqg_oracle_uses_the_true_frequencies_and_beats_lqg():
    assert B.oracle_frequencies(B.BENCHES["bench-B"]) == (2.5, 7.5)
    assert B.oracle_frequencies(B.BENCHES["bench-chirp"]) == (0.0, 0.0)
    o, q = B.record("lqg-oracle", B.BENCHES["bench-B"]), B.record("lqg", B.BENCHES["bench-B"])
    assert o["sync_rms"] < 0.6 * q["sync_rms"]


# -- the FMU preset and the SSP ---------------------------------------------------------------------------
def test_fmu_parameters_round_trip_and_refuse_foreign_filters(design):
    values = adaptive_fmu_parameters(design)
    back = adaptive_from_fmu(values)
    assert back.params == design.params
    assert [list(x) + [0.0] * (len(y) - len(x)) for x, y in zip(back.n_num, design.n_num)] == [list(y) for y in design.n_num]
    bad = dict(values, robust_K_s=700.7, **{
        k: v for k, v in adaptive_fmu_parameters(A.design_adaptive(replace(
            A.AdaptiveParameters(), robust=replace(A.AdaptiveParameters().robust, K_s=700.7)))).items()
        if k.startswith("robust_rdob_")})
    with pytest.raises(ValueError, match=r"adaptive preset: robust_K_s = 700.7 but adaptive_rdob_\*_s were designed "
                                         r"for robust_K_s = 700.0 \(adaptive_rdob_design_K_s\)"):
        adaptive_from_fmu(bad)
    with pytest.raises(ValueError, match="adaptive_rho"):
        adaptive_from_fmu(dict(values, adaptive_rho=1.5))


def test_ssp_adaptive_preset_equals_plain_python(built_fmus):
    """dist/bilateral.ssp with adaptive-bilateral (preset 3), 2 s, Gauss-Seidel = bench-B adaptive in plain Python."""
    from bilateral.cosim import load_system, simulate_system
    from bilateral.project.records import trajectory

    b = _bench("bench-B", duration=2.0, t_ss=1.0)
    with load_system(str(built_fmus / "bilateral.ssp"), parameter_set="adaptive-bilateral") as system:
        res = simulate_system(system, stop=b.duration, coupling="gauss-seidel")
    fmu = trajectory(res, 2, int(round(b.duration / b.dt)))
    core = B.run("adaptive", b)
    assert not fmu.diverged
    for key in ("theta", "u", "d_hat", "y_hat"):
        assert np.max(np.abs(getattr(fmu, key) - getattr(core, key))) <= 1e-9, key


def test_committed_parameter_set_is_generated():
    from bilateral import project

    files = project.parameter_set_files()
    assert (project.SSP_DIR / "parameters/adaptive-bilateral.ssv").read_text() == files["parameters/adaptive-bilateral.ssv"]


# -- issue 23: the loads a real motor carries (bench.LOAD_CLASSES; `bench_adaptive.py classes` prints all) ---------
def test_dc_load_under_lines_no_standing_offset_and_near_the_multi_line_oracle():
    """0.01 under 6 / 13 Hz lines (the issue: 0.226 sync, a standing offset of -0.65 rad): within 1.5x of the
    lqg-oracle told both lines and the load, and the tracking error's mean over [5, 10] s is noise-sized."""
    b = B.BENCHES["load-dc-lines"]
    tr = B.run("adaptive", b)
    a = closed_loop_record(tr, t_ss=b.t_ss)
    o = B.record("lqg-oracle", b)
    assert not a["diverged"] and a["sync_rms"] <= 1.5 * o["sync_rms"]
    window = tr.t >= b.t_ss
    offset = np.abs(np.mean(tr.theta[window] - tr.yr[window][:, None], axis=0))
    assert offset.max() < 1e-3


def test_dc_load_alone_is_the_robust_mode():
    b = B.BENCHES["load-dc"]
    assert B.record("adaptive", b)["sync_rms"] <= 1.05 * B.record("robust", b)["sync_rms"]


def test_frequency_jump_peak_no_larger_than_robust_and_back_within_1_s():
    """4 -> 9 Hz and 11 -> 6 Hz at 5 s: the peak |sync| no larger than robust's (measured 0.378 vs 0.406; before
    issue 23: 1.145) and the 0.1 s rms of the sync error back under 0.02 within 1 s (robust's never is)."""
    b = B.BENCHES["load-jump"]
    a, r = AB.event_response("adaptive", b), AB.event_response("robust", b)
    assert a["peak"] <= r["peak"]
    assert a["back_under"] <= 1.0 < r["back_under"]


def test_amplitude_step_peak_no_larger_than_robust_and_back_within_1_s():
    """0.05 -> 0.15 at 6 Hz and 0.15 -> 0.05 at 10 Hz at 5 s: the event detector (A18)-(A19) shuts both gates
    within 6 samples of the step, so the peak |sync| is no larger than robust's (measured 0.2134 vs 0.2207;
    0.3678 without the detector) and the sync error is back under 0.02 within 1 s."""
    b = B.BENCHES["load-amplitude-step"]
    a, r = AB.event_response("adaptive", b), AB.event_response("robust", b)
    assert a["peak"] <= r["peak"]
    assert a["back_under"] <= 1.0 < r["back_under"]
    assert AB.event_response("adaptive", b, event_threshold=1e150)["peak"] > r["peak"]  # the detector's doing


def _alarms(name: str, **overrides) -> list:
    """The samples at which each axis' event detector (A19) raised an alarm on bench ``name``."""
    c = A.adaptive_controller(A.AdaptiveParameters(**overrides))
    out = [[], []]

    class Rec(AB.Recorder):
        k = 0  # the sample

        def step(self, *args):
            status = super().step(*args)
            for i, r in enumerate(self.controller.rejection):
                if r.event.alarm:
                    out[i].append(self.k)
            self.k += 1
            return status

    B.run("adaptive", B.BENCHES[name], controller=Rec(c))
    return out


def test_event_detector_fires_within_6_samples_of_an_amplitude_step_and_not_on_bench_b():
    """(A19): on load-amplitude-step each axis' first alarm after the step (sample 2500) is within 6 samples
    (measured 5 on the detector, 6 on the scan mirror); on bench-B none after the first second, so bench-B is
    bit for bit the adaptive mode without the detector."""
    step = int(round(B.EVENT_TIME / B.BENCHES["load-amplitude-step"].dt))
    for axis in _alarms("load-amplitude-step"):
        assert 0 < min(k for k in axis if k >= step) - step <= 6
    assert all(k < 500 for axis in _alarms("bench-B") for k in axis)
    b = B.BENCHES["bench-B"]
    on, off = B.run("adaptive", b), B.run("adaptive", b, event_threshold=1e150)
    assert np.array_equal(on.theta, off.theta) and np.array_equal(on.u, off.u)


def test_event_detector_observer_poles_are_placed():
    """(A18): A - L C of the nominal-plant observer has the double pole exp(-dt / event_tc)."""
    p = A.AdaptiveParameters()
    det = A.EventDetector(700.0, 0.004, p)
    m = det.model
    closed = np.array([[1.0 - det.l1, m.a12], [-det.l2, m.p]])
    r = np.exp(-p.robust.dt / p.event_tc)
    assert np.allclose(np.sort(np.linalg.eigvals(closed).real), [r, r], atol=1e-6)
    assert np.allclose(np.linalg.eigvals(closed).imag, 0.0, atol=1e-6)


def test_friction_under_lines_no_worse_than_robust():
    """Coulomb friction under bench-B's lines (continuous plant; the issue: 1.4-1.9x robust): the residual
    gate (A13) hands Q_w part of the residual, so the sync rms is within 1.05x robust (measured 0.65x / 0.30x;
    0.99x on load-friction before the line finder, which takes the friction's harmonics as lines, A16)."""
    for name in ("load-friction-small", "load-friction"):
        b = B.BENCHES[name]
        a, r = B.record("adaptive", b), B.record("robust", b)
        assert not a["diverged"] and a["sync_rms"] <= 1.05 * r["sync_rms"], name


def test_residual_gate_opens_on_friction_and_stays_shut_on_bench_b():
    """(A13)/(A13b): the shared residual weight is resid_max under friction and ~0 on bench-B over [5, 10] s
    (its printed scan-mirror model's mismatch stays below resid_on)."""
    p = A.AdaptiveParameters()
    weights = {}
    for name in ("bench-B", "load-friction-small"):
        c = A.adaptive_controller(p)
        bs = []

        class Rec(AB.Recorder):
            def step(self, *args):
                status = super().step(*args)
                bs.append(max(r.b for r in self.controller.rejection))
                return status

        tr = B.run("adaptive", B.BENCHES[name], controller=Rec(c))
        weights[name] = np.array(bs)[tr.t >= 5.0]
    assert weights["bench-B"].max() < 0.01 * p.resid_max
    assert weights["load-friction-small"].min() > 0.99 * p.resid_max


# -- several lines (A14)-(A17) -----------------------------------------------------------------------------
def test_joint_observer_error_poles_are_placed():
    """A (I - L h) of the joint observer of N lines and the constant has the poles r_k e^{+-j theta_k} and r0
    (A17), for any complex gains; for one line its gains are (A8)'s."""
    r0 = 0.99
    cases = (((0.05,), (0.9,), (0.8 - 0.3j,)), ((0.07, 0.16), (0.9, 0.95), (1.0 + 0.05j, 0.7 - 0.4j)),
             ((0.04, 0.1, 0.21), (0.9, 0.9, 0.85), (0.9 - 0.1j, 1.0 + 0.05j, 0.8 - 0.3j)))
    for thetas, rs, qs in cases:
        n, q0 = len(thetas), 0.98
        gains, w = A.joint_gains([math.cos(t) for t in thetas], [math.sin(t) for t in thetas], list(rs), r0,
                                 [(q.real, -q.imag) for q in qs], q0)
        Am, h, L = np.zeros((2 * n + 1, 2 * n + 1)), np.zeros(2 * n + 1), np.zeros(2 * n + 1)
        for k, (t, q) in enumerate(zip(thetas, qs)):
            Am[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]]
            h[2 * k:2 * k + 2] = q.real, -q.imag
            L[2 * k:2 * k + 2] = gains[k]
        Am[-1, -1], h[-1], L[-1] = 1.0, q0, w
        ev = np.linalg.eigvals(Am @ (np.eye(2 * n + 1) - np.outer(L, h)))
        want = [r * cmath.exp(s * 1j * t) for t, r in zip(thetas, rs) for s in (1, -1)] + [r0]
        assert sorted(ev, key=lambda z: (z.real, z.imag)) == pytest.approx(
            sorted(want, key=lambda z: (z.real, z.imag)), abs=1e-9)
    theta, q, r = 0.2, 1.1 + 0.4j, 0.95
    ob = A.LineObserver(r, r0)
    ob.update(1.0, theta, q, q0)  # from 0 with m = 1: A L
    gains, w = A.joint_gains([math.cos(theta)], [math.sin(theta)], [r], r0, [(q.real, -q.imag)], q0)
    l1, l2 = gains[0]
    c, s = math.cos(theta), math.sin(theta)
    assert ob.get_state() == pytest.approx([c * l1 - s * l2, s * l1 + c * l2, w], abs=1e-12)


def test_line_finder_finds_three_lines_and_no_line_in_white_noise():
    """(A14)-(A15): three sines of unequal power in noise, found to 0.05 Hz, strongest first; white noise of
    the same power gives no peak."""
    p, dt = A.AdaptiveParameters(), 0.002
    rng = np.random.default_rng(3)
    lines = ((0.1, 6.0), (0.05, 13.3), (0.02, 21.7))
    for sig in ("lines", "noise"):
        fd = A.LineFinder(p, dt)
        found = None
        for k in range(1000):
            x = (sum(a * math.sin(2 * math.pi * f * k * dt) for a, f in lines) if sig == "lines" else
                 0.08 * rng.standard_normal()) + 0.002 * rng.standard_normal()
            fd.update(x)
            if fd.due:
                found = fd.peaks()
        if sig == "lines":
            assert found == pytest.approx([f for _, f in lines], abs=0.05)
        else:
            assert found == []


def test_several_lines_and_harmonics_near_the_multi_line_oracle():
    """Issue 23: 2-3 lines of unequal power per axis, a triangle wave, 2 lines on a load: within 1.5x of the
    lqg-oracle told every line (measured 0.68x / 0.65x / 1.24x / 0.73x; with one line 10-15x)."""
    for name in ("load-2lines", "load-3lines", "load-triangle", "load-dc-2lines"):
        b = B.BENCHES[name]
        a, o = B.record("adaptive", b), B.record("lqg-oracle", b)
        assert not a["diverged"] and a["sync_rms"] <= 1.5 * o["sync_rms"], name


def test_one_section_is_the_one_line_mode_bit_for_bit():
    """lines = 1 (no line finder) and the default on bench-B, where the finder sees one line per axis: the
    same trajectory, bit for bit; on load-2lines they differ."""
    for name, same in (("bench-B", True), ("load-2lines", False)):
        b = _bench(name, duration=3.0, t_ss=2.0)
        t1 = B.run("adaptive", b, controller=A.adaptive_controller(A.AdaptiveParameters(lines=1)))
        t3 = B.run("adaptive", b)
        assert (np.array_equal(t1.theta, t3.theta) and np.array_equal(t1.u, t3.u)) == same, name


def test_several_lines_state_save_restore_is_exact():
    def several_sections_active(c):
        assert all(r.multi for r in c.rejection)

    _assert_state_round_trip("load-3lines", 2.6, several_sections_active)
