"""The paper's simulation experiments as named, deterministic scenarios.

A :class:`RunSpec` says everything about one closed-loop run; :func:`run`
builds the controller, observers, plants, noise and signals from it and
simulates.  :data:`SCENARIOS` maps each scenario name of ``bilateral
evaluate`` to its compared variants.
"""

from __future__ import annotations

from dataclasses import field, replace

from bilateral.control import presets
from bilateral.control.nsmp import AxisConfig, AxisGains, CompoundController, ControllerConfig
from bilateral.control.observers import NoObserver
from bilateral.control.plant import DETECTOR, SCAN_MIRROR, DiscreteModel, identify
from bilateral.parameters import declared_dataclass
from bilateral.parameters.axes import NAMES
from bilateral.parameters.motor import noise_seeds
from bilateral.parameters.paper import CONTROLLER, OBSERVER
from bilateral.plants.motor import MotorPlant
from bilateral.plants.noise import GaussianNoise
from bilateral.plants.signals import Signal
from bilateral.sim.closed_loop import AxisSetup, Trajectory, simulate
from bilateral.sim.metrics import closed_loop_record, observer_record

DEFAULT_NOISE = 0.01
"""Standard deviation (rad) of the paper's measurement noise."""

PAPER_DISTURBANCES = (Signal("sine", 0.1, 2.5), Signal("sine", 0.1, 7.5))
"""0.1 sin(5 pi t) on the scan mirror, 0.1 sin(15 pi t) on the detector."""

MODELS = dict(zip(NAMES, (SCAN_MIRROR, DETECTOR)))
NSMP_GAINS = dict(zip(NAMES, (presets.NSMP_SCAN_MIRROR, presets.NSMP_DETECTOR)))


RunSpec = declared_dataclass(
    "RunSpec", CONTROLLER, __name__,
    "One closed-loop run: axes, plant, noise, observer, signals, and the controller options, one field per "
    ":data:`bilateral.parameters.paper.CONTROLLER` (the :class:`~bilateral.control.nsmp.ControllerConfig` fields "
    "of the same names, defaults from the declaration); :func:`controller_config` passes them on by name.",
    fields=[
        ("axes", tuple[str, ...], field(default=NAMES)),
        ("gains", tuple[AxisGains, ...] | None, field(default=None)),  # None: the NSMP presets of each axis
        ("plant", str, field(default="printed")),  # printed | continuous
        ("noise", float, field(default=DEFAULT_NOISE)),  # std of the position measurement and of the encoder
        ("seed", int, field(default=0)),
        ("observer", str, field(default=OBSERVER.default)),  # rdob | dob | none (bilateral.parameters.paper.OBSERVER)
        ("gamma", float, field(default=0.98)),
        ("reference", Signal, field(default_factory=lambda: Signal("step", 1.0, start_time=0.1))),
        ("disturbances", tuple[Signal, ...] | None, field(default=None)),  # None: the paper's, per axis
        ("duration", float, field(default=10.0)),
    ])


def rdob_design(model: DiscreteModel, gamma: float):
    """The H-infinity S/KS design of the RDOB filter for one axis model: committed data for the shipped
    models and gammas (:func:`bilateral.control.hinf.rdob_design`, docs/designs.md)."""
    from bilateral.control.hinf import rdob_design

    return rdob_design(model.a, model.b, dt=model.dt, gamma=gamma)


def make_observer(kind: str, model: DiscreteModel, gamma: float = 0.98):
    """``rdob`` (synthesised for ``model`` at ``gamma``), ``dob`` (printed Q_S), or ``none``."""
    if kind == "none":
        return NoObserver()
    from bilateral.control import observers

    if kind == "rdob":
        return observers.RDOB.from_design(rdob_design(model, gamma))
    if kind == "dob":
        return observers.DOB(model.a, model.b, observers.PAPER_QS_NUM, observers.PAPER_QS_DEN)
    raise ValueError(f"observer must be rdob, dob or none, got {kind!r}")


def controller_config(spec: RunSpec) -> ControllerConfig:
    gains = spec.gains or tuple(NSMP_GAINS[a] for a in spec.axes)
    return ControllerConfig(
        axes=tuple(AxisConfig(a, MODELS[a], g) for a, g in zip(spec.axes, gains)),
        **{n: getattr(spec, n) for n in CONTROLLER.names},
    )


def make_plant(axis: str, kind: str, dt: float) -> MotorPlant:
    model = MODELS[axis]
    servo = identify(model)
    if kind == "printed":
        return MotorPlant(K=servo.K, tau=servo.tau, model="printed-discrete", a=model.a, b=model.b, dt=dt)
    if kind == "continuous":
        return MotorPlant(K=servo.K, tau=servo.tau, model="continuous", dt=dt)
    raise ValueError(f"plant must be printed or continuous, got {kind!r}")


def build(spec: RunSpec):
    """``(controller, axis setups)`` for a spec."""
    cfg = controller_config(spec)
    observers = [make_observer(spec.observer, MODELS[a], spec.gamma) for a in spec.axes]
    controller = CompoundController(cfg, observers)
    dist = spec.disturbances
    if dist is None:
        dist = tuple(PAPER_DISTURBANCES[NAMES.index(a)] for a in spec.axes)
    setups = []
    for i, a in enumerate(spec.axes):
        meas_seed, enc_seed = noise_seeds(spec.seed, i)
        setups.append(
            AxisSetup(
                plant=make_plant(a, spec.plant, spec.dt),
                disturbance=dist[i],
                meas_noise=GaussianNoise(spec.noise, meas_seed),
                enc_noise=GaussianNoise(spec.noise, enc_seed),
            )
        )
    return controller, setups


def run(spec: RunSpec) -> Trajectory:
    controller, setups = build(spec)
    return simulate(controller, setups, spec.reference, spec.duration, spec.dt, spec.delay)


# -- named scenarios ---------------------------------------------------------
STEP = Signal("step", 1.0, start_time=0.1)
SINE = Signal("sine", 0.5, 1.0)
SCAN_ONLY = NAMES[:1]
ZERO = Signal("constant")
TRADITIONAL = (presets.TRADITIONAL_SCAN_MIRROR, presets.TRADITIONAL_DETECTOR)


def _observer_variants(dist: Signal) -> dict:
    base = RunSpec(axes=SCAN_ONLY, reference=ZERO, disturbances=(dist,))
    return {"rdob": ("observer", replace(base, observer="rdob")), "dob": ("observer", replace(base, observer="dob"))}


SCENARIOS: dict[str, dict[str, tuple[str, RunSpec]]] = {
    # Fig. 4: disturbance estimation on the scan mirror, regulation at 0 under the 20 ms delay
    "dob-low": _observer_variants(PAPER_DISTURBANCES[0]),
    "dob-high": _observer_variants(PAPER_DISTURBANCES[1]),
    # Fig. 5: the RDOB synthesised at two values of gamma
    "gamma": {
        f"gamma-{g}": ("observer", RunSpec(axes=SCAN_ONLY, reference=ZERO, disturbances=(PAPER_DISTURBANCES[0],), gamma=g))
        for g in (0.98, 1.065)
    },
    # Figs 6 and 8: no prediction (NMRL, eq. 61) vs NSMP under the 10-sample delay
    "nsmp-delay": {
        "nmrl": ("closed", RunSpec(axes=SCAN_ONLY, reference=STEP, predictor="none", gains=(presets.NMRL,))),
        "nsmp": ("closed", RunSpec(axes=SCAN_ONLY, reference=STEP)),
    },
    # Figs 9 and 10: unilateral vs bilateral structure, both axes with the paper's disturbances
    # (plus the paper's "traditional tracking mode" with its own printed gains)
    "bilateral-step": {
        "unilateral": ("closed", RunSpec(reference=STEP, structure="unilateral")),
        "bilateral": ("closed", RunSpec(reference=STEP)),
        "traditional": ("closed", RunSpec(reference=STEP, structure="unilateral", gains=TRADITIONAL)),
    },
    "bilateral-sine": {
        "unilateral": ("closed", RunSpec(reference=SINE, structure="unilateral")),
        "bilateral": ("closed", RunSpec(reference=SINE)),
        "traditional": ("closed", RunSpec(reference=SINE, structure="unilateral", gains=TRADITIONAL)),
    },
}


def record(kind: str, traj: Trajectory) -> dict:
    return observer_record(traj) if kind == "observer" else closed_loop_record(traj)


def _evaluate_variants(name: str, noise_levels, plant: str) -> dict:
    out: dict = {}
    for variant, (kind, spec) in SCENARIOS[name].items():
        out[variant] = {}
        for noise in noise_levels:
            traj = run(replace(spec, noise=noise, plant=plant))
            out[variant][f"noise-{noise:g}"] = record(kind, traj)
    return out


REGISTRY: dict = {}
"""Scenario name -> ``fn(noise_levels, plant) -> {VARIANT: {"noise-STD": RECORD}}``.

Other modules add their scenarios with :func:`register` (e.g. the
benchmark scenarios of the robust mode)."""


def register(name: str, fn) -> None:
    if name in REGISTRY:
        raise ValueError(f"scenario {name!r} is already registered")
    REGISTRY[name] = fn


for _name in SCENARIOS:
    register(_name, lambda levels, plant, _n=_name: _evaluate_variants(_n, levels, plant))


def evaluate(name: str, noise_levels=(0.0, DEFAULT_NOISE), plant: str = "printed") -> dict:
    """``{VARIANT: {"noise-STD": RECORD}}`` for one registered scenario."""
    if name not in REGISTRY:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(REGISTRY)}")
    return REGISTRY[name](tuple(noise_levels), plant)
