import json
import math

import numpy as np
import pytest

from bilateral.cli import main
from bilateral.sim.metrics import closed_loop_record
from bilateral.sim.scenarios import SINE, ZERO, RunSpec, run

CLOSED_KEYS = {"diverged", "t_diverged", "track_s_rms", "track_s_max", "track_i_rms", "track_i_max",
               "sync_rms", "sync_max", "sync_max_all", "u_s_rms", "u_i_rms"}


PAPER = ("dob-low", "dob-high", "gamma", "nsmp-delay", "bilateral-step", "bilateral-sine")


def test_evaluate_all_expands_to_every_registered_scenario(monkeypatch, capsys):
    from bilateral.sim import evaluate, scenarios

    evaluate._load_extensions()
    monkeypatch.setattr(scenarios, "REGISTRY", {n: (lambda levels, plant, _n=n: {"v": {"noise-0": {"n": _n}}})
                                                 for n in scenarios.REGISTRY})
    assert main(["evaluate", "all", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(scenarios.REGISTRY) and set(PAPER) <= set(out)


@pytest.mark.slow
def test_evaluate_paper_scenarios_json_schema(capsys):
    assert main(["evaluate", *PAPER, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == set(PAPER)
    assert set(out["dob-low"]) == {"rdob", "dob"}
    assert set(out["gamma"]) == {"gamma-0.98", "gamma-1.065"}
    assert {"nmrl", "nsmp"} <= set(out["nsmp-delay"])
    assert {"unilateral", "bilateral"} <= set(out["bilateral-step"])
    assert set(out["dob-high"]["rdob"]) == {"noise-0", "noise-0.01"}
    assert set(out["dob-low"]["rdob"]["noise-0"]) == {"diverged", "t_diverged", "err_rms", "err_max"}
    assert set(out["bilateral-sine"]["bilateral"]["noise-0"]) == CLOSED_KEYS
    assert set(out["nsmp-delay"]["nsmp"]["noise-0"]) == {"diverged", "t_diverged", "track_s_rms", "track_s_max", "u_s_rms"}
    # divergence is a result: flagged with a time, figures null, never NaN
    rec = out["nsmp-delay"]["nmrl"]["noise-0"]
    assert rec["diverged"] is True and rec["t_diverged"] > 0 and rec["track_s_rms"] is None
    for scen in out.values():
        for var in scen.values():
            for r in var.values():
                for v in r.values():
                    assert not (isinstance(v, float) and math.isnan(v))


def test_evaluate_single_noise_level_and_table(capsys):
    assert main(["evaluate", "gamma", "--noise", "0"]) == 0
    text = capsys.readouterr().out
    assert "gamma-0.98" in text and "err_rms" in text


def test_evaluate_unknown_scenario_is_one_plain_line(capsys):
    assert main(["evaluate", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown scenario 'nope'" in err[0]


@pytest.mark.parametrize("observer", ["rdob", "dob"])
def test_exact_prediction_holds_with_the_observer_active(observer):
    """No disturbance, no noise: d^ = 0 up to rounding, so the predictor fed u_f stays exact."""
    traj = run(RunSpec(reference=SINE, observer=observer, noise=0.0, disturbances=(ZERO, ZERO),
                       switching="saturation"))
    assert not traj.diverged
    assert np.max(np.abs(traj.y_hat - traj.theta)) < 1e-9
    assert np.max(np.abs(traj.d_hat)) < 1e-9


def test_rdob_compensation_improves_tracking_over_no_observer():
    base = RunSpec(reference=SINE, noise=0.0)
    with_obs = closed_loop_record(run(base))
    without = closed_loop_record(run(RunSpec(reference=SINE, noise=0.0, observer="none")))
    assert with_obs["track_s_rms"] < without["track_s_rms"]
    assert with_obs["sync_rms"] < without["sync_rms"]
