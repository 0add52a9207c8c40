"""bilateral.cosim: a fixed-step co-simulation master for SSP systems of FMI 2.0 and 3.0 CS FMUs.

fmpy-style flat API::

    from bilateral.cosim import load_system, simulate_system, write_csv

    with load_system("ssp/", parameter_set="nominal", overrides={"controller.Kp": 2.0}) as system:
        result = simulate_system(system, stop=10.0, step=0.002, coupling="gauss-seidel",
                                 record=["controller.*"])
        write_csv("out.csv", result, system)          # + out.csv.json (units)
        d = loop_delay_samples(system, "jacobi", ["controller", "plant", "controller"])

The engine is generic: it imports nothing of the application (tests/test_cosim_master.py checks
it); the project's SSP, scenarios and records are :mod:`bilateral.project`.  See docs/cosim.md for
the sample semantics of the two coupling schemes, the
step-size annotation and how parameter sets are resolved.

The names below are imported on first use (PEP 562): ``import bilateral.cosim.cli`` (the CLI's
parser) loads neither fmpy nor numpy.
"""

from .lazy import exports

_EXPORTS = {
    "errors": ("AlgebraicLoopError", "CosimError", "Diverged", "FMUError", "Interrupted", "SimulationStopped"),
    "instances": ("before_load",),
    "master": ("run_plan", "simulate_system"),
    "loops": ("LOOPS",),
    "plan": ("RunPlan", "plan_run", "steps_between"),
    "progress": ("ProgressBar",),
    "rows": ("result_units",),
    "signals": ("StopSignals",),
    "results": ("plot_result", "read_csv", "register_layout", "write_csv"),
    "ssp": ("ANNOTATION_NS", "ANNOTATION_TYPE"),
    "load": ("load_system",),
    "system": ("Component", "Connection", "System", "loop_delay_samples"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "load_system", "simulate_system", "write_csv", "read_csv", "plot_result", "register_layout",
    "loop_delay_samples", "result_units", "steps_between", "System", "Component", "Connection",
    "ProgressBar", "StopSignals", "plan_run", "run_plan", "RunPlan", "LOOPS", "before_load", "CosimError",
    "AlgebraicLoopError", "SimulationStopped", "FMUError", "Diverged", "Interrupted", "ANNOTATION_TYPE",
    "ANNOTATION_NS",
]


__getattr__, __dir__ = exports(__name__, globals(), _WHERE)
