"""The FMI cross-check material build_fmu.py writes next to each FMU, re-run with fmpy."""

import numpy as np
import pytest

from bilateral.build.crosscheck import STEP, STOP, cases, check

MODELS = ("MotorPlant", "TransportDelay", "SignalSource", "BilateralController")


@pytest.mark.parametrize("model", MODELS)
def test_cross_check_files_follow_the_rules(built_fmus, model):
    from fmpy import read_model_description
    from fmpy.util import read_csv, read_ref_opt_file

    opts = read_ref_opt_file(built_fmus / f"{model}_ref.opt")
    assert opts["StopTime"] == STOP and opts["StepSize"] == STEP
    names = [v.name for v in read_model_description(str(built_fmus / f"{model}.fmu")).modelVariables]
    ref = read_csv(built_fmus / f"{model}_ref.csv")
    assert 1 <= len(ref.dtype.names) - 1 <= 10  # at most 10 variables
    assert set(ref.dtype.names[1:]) <= set(names)
    assert ref["time"][-1] == pytest.approx(STOP)  # the run reached the stop time
    has_inputs = cases()[model][0] is not None
    assert (built_fmus / f"{model}_in.csv").is_file() == has_inputs


@pytest.mark.parametrize("model", MODELS)
def test_rerun_from_in_csv_matches_ref_csv(built_fmus, model):
    assert check(built_fmus, model) == 0.0


def test_controller_reference_is_the_core_loop(built_fmus):
    """The controller's _ref.csv is bilateral.control's output for the same inputs, sample for sample."""
    from fmpy.util import read_csv

    from bilateral.plants.signals import Signal
    from bilateral.sim.scenarios import STEP as STEP_REF
    from bilateral.sim.scenarios import RunSpec, run

    ref = read_csv(built_fmus / "BilateralController_ref.csv")
    dist = (Signal("sine", 0.1, 2.5, start_time=0.2), Signal("sine", 0.1, 7.5, start_time=0.2))
    tr = run(RunSpec(reference=STEP_REF, noise=0.0, disturbances=dist, duration=1.1))
    n = len(ref)
    np.testing.assert_allclose(ref["u_s"], tr.u[:n, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref["y_hat_I"], tr.y_hat[:n, 1], rtol=0, atol=1e-12)
