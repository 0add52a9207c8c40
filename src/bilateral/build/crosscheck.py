"""FMI cross-check material for the exported FMUs.

The FMI cross-check rules ask an exporter to ship, next to each FMU,
``<Model>_ref.csv`` (a reference result, at most 10 variables),
``<Model>_in.csv`` (the input signals, where the model has inputs) and
``<Model>_ref.opt`` (StartTime, StopTime, StepSize, RelTol).  They are made
here by simulating each FMU as shipped -- its own start values, nothing else
set -- with fmpy from its ``_in.csv``, so anyone re-running it gets the
reference (``fmpy simulate X.fmu --stop-time 1 --output-interval 0.002
[--input-file X_in.csv]``); :func:`check` does that and compares with
``_ref.csv`` using fmpy's cross-check comparison
(:func:`fmpy.util.validate_result`).  ``BilateralLoop`` (the closed loop as
one FMU, its robust-bilateral defaults) is covered when it is built.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

START, STOP, STEP, RELTOL = 0.0, 1.0, 0.002, 1e-6


def _grid() -> np.ndarray:
    return np.arange(int(round((STOP - START) / STEP)) + 1) * STEP + START


@lru_cache(maxsize=1)  # one closed-loop run, however often cases() is asked
def _controller_inputs() -> dict:
    """The inputs the controller sees in a noise-free paper bilateral run (pure-Python loop):
    a 1 rad step at 0.1 s, the paper's disturbances from 0.2 s on.

    Everything is 0 for the first samples on purpose: fmpy applies the row
    at t0 both at initialization and before the first doStep, so the
    controller's samples 0 and 1 see the same inputs (see
    :func:`_sampled_inputs`), which matches the loop only while they are
    equal."""
    from bilateral.plants.signals import Signal
    from bilateral.sim.scenarios import STEP as STEP_REF, RunSpec, run

    n = len(_grid()) + 1
    dist = (Signal("sine", 0.1, 2.5, start_time=0.2), Signal("sine", 0.1, 7.5, start_time=0.2))
    tr = run(RunSpec(reference=STEP_REF, noise=0.0, disturbances=dist, duration=(n + 1) * STEP))
    return {"yr": tr.yr[:n], "yr_next": tr.yr[1:n + 1], "y_s": tr.y_meas[:n, 0], "y_I": tr.y_meas[:n, 1],
            "enc_s": tr.enc[:n, 0], "enc_I": tr.enc[:n, 1]}


SAMPLED = {"BilateralController"}
"""FMUs that take a sample from their inputs at the end of initialization (see :func:`_sampled_inputs`)."""


def cases() -> dict:
    """Model name -> (input columns or None, output names).  No start value is set: the FMU as shipped."""
    t = _grid()
    return {
        "MotorPlant": ({"u": 0.01 * np.sin(2 * math.pi * t), "d": 0.005 * np.cos(5 * math.pi * t)},
                       ["theta", "omega", "theta_enc", "theta_meas"]),
        "TransportDelay": ({"u": np.sin(2 * math.pi * t)}, ["y"]),
        "SignalSource": (None, ["y", "y_next"]),
        "BilateralController": (_controller_inputs(), ["u_s", "u_I", "y_hat_s", "y_hat_I", "s_s", "s_I", "status"]),
        "BilateralLoop": (None, ["reference.y", "scan_mirror.theta", "detector.theta", "controller.u_s",
                                 "controller.u_I", "controller.d_hat_s", "controller.d_hat_I", "controller.status"]),
    }


def _sampled_inputs(columns: dict) -> np.ndarray:
    """Inputs for a sampled FMU that takes its sample k+1 in ``doStep(t_k)`` (the controller).

    fmpy applies the inputs of row t_k before ``doStep(t_k)``, so row t_k
    holds the loop's sample k + 1; the sample taken at the end of
    initialization sees the same row as the first step (fmpy applies the
    inputs at t0 in initialization mode too).
    """
    t = _grid()
    return _structured(t, {k: v[1:len(t) + 1] for k, v in columns.items()})


def _structured(t, columns: dict) -> np.ndarray:
    dtype = [("time", np.float64)] + [(k, np.float64) for k in columns]
    out = np.zeros(len(t), dtype=dtype)
    out["time"] = t
    for k, v in columns.items():
        out[k] = v
    return out


def simulate(fmu: Path, model: str, inputs=None) -> np.ndarray:
    import fmpy

    ins, outs = cases()[model]
    if inputs is None and ins is not None:
        inputs = _sampled_inputs(ins) if model in SAMPLED else _structured(_grid(), ins)
    return fmpy.simulate_fmu(str(fmu), start_time=START, stop_time=STOP, output_interval=STEP,
                             input=inputs, output=outs, validate=False)


def write(dist: Path, models=None) -> list[Path]:
    """Write ``<Model>_in.csv``, ``<Model>_ref.csv`` and ``<Model>_ref.opt`` next to each FMU in ``dist``
    (``models``: only these)."""
    from fmpy.util import write_csv

    written = []
    for model, (ins, outs) in cases().items():
        fmu = Path(dist) / f"{model}.fmu"
        if not fmu.is_file() or (models is not None and model not in models):
            continue
        inputs = None
        if ins is not None:
            inputs = _sampled_inputs(ins) if model in SAMPLED else _structured(_grid(), ins)
            write_csv(Path(dist) / f"{model}_in.csv", inputs)
            written.append(Path(dist) / f"{model}_in.csv")
        ref = simulate(fmu, model, inputs)
        write_csv(Path(dist) / f"{model}_ref.csv", ref)
        opt = Path(dist) / f"{model}_ref.opt"
        opt.write_text(f"StartTime,{START!r}\nStopTime,{STOP!r}\nStepSize,{STEP!r}\nRelTol,{RELTOL!r}\n")
        written += [Path(dist) / f"{model}_ref.csv", opt]
    return written


def check(dist: Path, model: str) -> float:
    """Re-run ``model`` from its ``_in.csv`` and compare with ``_ref.csv``: fmpy's fraction of samples
    outside the reference band (0 = passes)."""
    from fmpy.util import read_csv, read_ref_opt_file

    dist = Path(dist)
    opts = read_ref_opt_file(dist / f"{model}_ref.opt")
    assert (opts["StartTime"], opts["StopTime"], opts["StepSize"]) == (START, STOP, STEP)
    in_csv = dist / f"{model}_in.csv"
    inputs = read_csv(in_csv) if in_csv.is_file() else None
    result = simulate(dist / f"{model}.fmu", model, inputs)
    reference = read_csv(dist / f"{model}_ref.csv")
    from fmpy.util import validate_result

    return float(validate_result(result, reference, stop_time=STOP))
