from dataclasses import replace

import numpy as np
import pytest

from bilateral.control import presets
from bilateral.control.interface import DIVERGED, OK
from bilateral.sim.metrics import closed_loop_record
from bilateral.sim.scenarios import SCAN_ONLY, SINE, STEP, ZERO, RunSpec, build, run

QUIET = dict(noise=0.0, observer="none", disturbances=(ZERO, ZERO))


@pytest.mark.parametrize("ref", [STEP, SINE], ids=["step", "sine"])
@pytest.mark.parametrize("structure", ["unilateral", "bilateral"])
def test_noise_free_tracking_converges(ref, structure):
    rec = closed_loop_record(run(RunSpec(reference=ref, structure=structure, **QUIET)))
    assert not rec["diverged"]
    assert rec["track_s_max"] < 1e-9 and rec["track_i_max"] < 1e-9
    assert rec["sync_max"] < 1e-9


@pytest.mark.parametrize("ref", [STEP, SINE], ids=["step", "sine"])
def test_without_preview_the_slow_reaching_law_shows(ref):
    """Literal reading (both samples use yr(now)): the surface leaves zero whenever yr moves,
    and the reaching law (T k1 = 0.002 per sample) takes it back only slowly."""
    rec = closed_loop_record(run(RunSpec(reference=ref, preview=False, **QUIET)))
    assert not rec["diverged"]
    if ref is STEP:
        assert 1e-9 < rec["track_s_max"] < 1e-4  # still converging at t = 5 s
    else:
        assert 0.01 < rec["track_s_max"] < 0.5  # a persistent lag, bounded


@pytest.mark.parametrize("plant", ["printed", "continuous"])
def test_exact_prediction_in_closed_loop(plant):
    """Model == plant (printed), no noise, no disturbance: y^(now) == theta(now) to 1e-9."""
    spec = RunSpec(reference=SINE, plant=plant, switching="saturation", **QUIET)
    traj = run(spec)
    err = np.max(np.abs(traj.y_hat - traj.theta))
    if plant == "printed":
        assert err < 1e-9
    else:
        # the continuous plant differs from the printed coefficients by their rounding
        assert 1e-9 < err < 1e-2


@pytest.mark.slow
def test_bilateral_synchronises_better_than_unilateral():
    base = RunSpec(reference=SINE, noise=0.0, observer="none")
    uni = closed_loop_record(run(replace(base, structure="unilateral")))
    bil = closed_loop_record(run(base))
    assert not uni["diverged"] and not bil["diverged"]
    assert bil["sync_rms"] < uni["sync_rms"]


@pytest.mark.slow
def test_sync_error_falls_with_beta():
    base = RunSpec(reference=SINE, noise=0.0, observer="none")
    sync = [closed_loop_record(run(replace(base, beta=b)))["sync_rms"] for b in (0.0, 0.5, 1.0, 2.0)]
    assert all(a > b for a, b in zip(sync, sync[1:])), sync


def test_decentralised_solve_is_worse_than_joint():
    base = RunSpec(reference=SINE, noise=0.0, observer="none")
    joint = closed_loop_record(run(base))
    dec = closed_loop_record(run(replace(base, solve="decentralised")))
    assert not joint["diverged"]
    # ignoring the partner's increment over-corrects each axis by the coupling: it does not survive
    assert dec["diverged"] or dec["sync_rms"] > joint["sync_rms"]


def test_literal_fal_under_noise_diverges_and_is_reported():
    traj = run(RunSpec(reference=STEP, noise=0.01, observer="none"))
    rec = closed_loop_record(traj)
    assert rec["diverged"] is True and 0.0 < rec["t_diverged"] < 10.0
    assert rec["sync_rms"] is None  # no NaN-filled figures
    assert np.all(np.isfinite(traj.theta))


def test_nmrl_without_prediction_under_delay_diverges_but_not_without_delay():
    nmrl = RunSpec(axes=SCAN_ONLY, reference=STEP, predictor="none", gains=(presets.NMRL,), noise=0.0,
                   observer="none", disturbances=(ZERO,))
    assert closed_loop_record(run(nmrl))["diverged"]
    assert closed_loop_record(run(replace(nmrl, delay=0)))["track_s_max"] < 1e-6


def test_divergence_latches_status():
    ctl, _ = build(RunSpec(**QUIET))
    assert ctl.step(0.0, 0.0, [0.0, 0.0], [0.0, 0.0]) == OK
    assert ctl.step(0.0, 0.0, [float("nan"), 0.0], [0.0, 0.0]) == DIVERGED
    assert ctl.step(0.0, 0.0, [0.0, 0.0], [0.0, 0.0]) == DIVERGED


def test_gain_change_takes_effect_at_next_step():
    # unilateral, so that a change on one axis cannot reach the other through the joint solve
    a, _ = build(RunSpec(structure="unilateral", **QUIET))
    b, _ = build(RunSpec(structure="unilateral", **QUIET))
    for ctl in (a, b):
        ctl.step(0.0, 0.5, [0.0, 0.0], [0.0, 0.0])
    b.set_gains(0, c=2.0, k1=5.0)
    a.step(0.5, 0.5, [0.1, 0.1], [0.1, 0.1])
    b.step(0.5, 0.5, [0.1, 0.1], [0.1, 0.1])
    assert a.u[0] != b.u[0] and a.u[1] == b.u[1]
    with pytest.raises(ValueError, match="rho"):
        b.set_gains(1, rho=1.5)


def test_bad_gains_are_refused_with_the_parameter_name():
    g = presets.NSMP_SCAN_MIRROR
    for field, value in (("rho", 0.0), ("alpha", 1.0), ("alpha1", 1.2), ("c", -1.0), ("k1", float("nan"))):
        with pytest.raises(ValueError, match=field):
            replace(g, **{field: value}).validate()


def test_state_roundtrip_is_bitwise():
    spec = RunSpec(reference=SINE, noise=0.0, observer="none")
    ctl, _ = build(spec)
    rng = np.random.default_rng(0)
    inputs = rng.standard_normal((40, 4)) * 0.1
    for row in inputs[:20]:
        ctl.step(0.1, 0.1, row[:2], row[2:])
    st = ctl.get_state()
    first = []
    for row in inputs[20:]:
        ctl.step(0.1, 0.1, row[:2], row[2:])
        first.append(ctl.u)
    ctl.set_state(st)
    second = []
    for row in inputs[20:]:
        ctl.step(0.1, 0.1, row[:2], row[2:])
        second.append(ctl.u)
    assert first == second


def test_encoder_delay_keeps_the_observer_and_prediction_exact():
    """An encoder that arrives one sample late (as under Jacobi coupling) with encoder_delay = 1:
    d^ stays 0 and the prediction exact; without it the observer sees a model mismatch."""
    from bilateral.control.nsmp import CompoundController
    from bilateral.plants.delay import TransportDelay
    from bilateral.sim.scenarios import MODELS, controller_config, make_observer

    spec = RunSpec(reference=SINE, noise=0.0, disturbances=(ZERO, ZERO), switching="saturation")

    def worst(enc_delay):
        cfg = replace(controller_config(spec), encoder_delay=enc_delay)
        ctl = CompoundController(cfg, [make_observer("rdob", MODELS[a]) for a in spec.axes])
        _, setups = build(spec)
        delays = [TransportDelay(0.02, 0.002) for _ in setups]
        late = [0.0, 0.0]
        err = 0.0
        for k in range(1500):
            th = [a.plant.theta for a in setups]
            ym = [d.step(x) for d, x in zip(delays, th)]
            if ctl.step(spec.reference.value(k * 0.002), spec.reference.value((k + 1) * 0.002), ym, late):
                return float("inf")
            err = max(err, max(abs(a - b) for a, b in zip(ctl.y_hat, th)))
            late = th
            for i, a in enumerate(setups):
                a.plant.step(ctl.u[i], 0.0, 0.002)
        return err

    assert worst(1) < 1e-9
    assert worst(0) > 1e-6
