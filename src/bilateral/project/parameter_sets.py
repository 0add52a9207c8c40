"""The project's SSP folder: ``ssp/SystemStructure.ssd``'s parameter sets, ``ssp/parameters/*.ssv``.

Each parameter set is derived from a :class:`bilateral.sim.scenarios.RunSpec`
-- the same object ``bilateral evaluate`` runs in plain Python -- so the
co-simulation and the pure-Python loop describe one experiment once.
:func:`parameters_for` maps a spec onto the FMUs' parameters and
:func:`write_parameter_sets` writes ``ssp/parameters/*.ssv`` (a test checks
that the committed files equal it); :mod:`.archive` packs them into
``dist/bilateral.ssp``.

Sampling: with the SSD's Gauss-Seidel order (delays, plants, disturbances,
controller) a co-simulation step samples the loop exactly like
:func:`bilateral.sim.closed_loop.simulate` (docs/cosim.md, "the project's
loop"), so :func:`parameters_for` gives ``controller.delay`` = the pure-Python
``delay`` (10).  Jacobi coupling, the one scheme every SSP tool steps (libcosim,
fmpy's ``simulate_ssp``), adds one sample to each loop, so the shipped files
(:func:`shipped`: the .ssv sets and the archive's SSDs) carry the Jacobi
values (``delay`` 11, ``encoder_delay`` 1) and the SSD's Gauss-Seidel
``CouplingOffset`` takes the sample off again in the master.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

from bilateral.control.plant import identify
from bilateral.fmi.controller.names import ADAPTIVE, ROBUST, enum_value
from bilateral.fmi.controller.to_fmu import adaptive_fmu_parameters, paper_axis_fmu_parameters, robust_fmu_parameters
from bilateral.parameters import paper
from bilateral.parameters.axes import AXES, NAMES
from bilateral.parameters.motor import MOTOR, noise_seeds
from bilateral.parameters.signal import SIGNAL
from bilateral.plants.signals import Signal
from bilateral.sim import scenarios as sc

ROOT = Path(__file__).resolve().parents[3]
SSP_DIR = ROOT / "ssp"
SSD_NAME = "SystemStructure.ssd"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"

# the SSP's components per axis (bilateral.parameters.axes): the motor is named as the axis, its
# disturbance source and its measurement delay carry the axis' suffix
SUFFIX = {a.name: a.suffix for a in AXES}
DISTURBANCE = {a.name: f"disturbance_{a.suffix}" for a in AXES}
DELAY = {a.name: f"delay_{a.suffix}" for a in AXES}
MOTOR_MODEL = {"continuous": enum_value(MOTOR["model"], "continuous"),
               "printed": enum_value(MOTOR["model"], "printed-discrete")}


def _signal(prefix: str, sig: Signal) -> dict:
    return {f"{prefix}.kind": enum_value(SIGNAL["kind"], sig.kind), f"{prefix}.amplitude": sig.amplitude,
            f"{prefix}.frequency": sig.frequency, f"{prefix}.phase": sig.phase,
            f"{prefix}.offset": sig.offset, f"{prefix}.start_time": sig.start_time}


def parameters_for(spec: sc.RunSpec) -> dict:
    """``{"component.variable": value}`` that makes the SSP run ``spec``.

    A single-axis spec (the scan-mirror experiments of Figs 4-8) runs both
    axes in the SSP; the structure is then unilateral, so the scan mirror's
    loop is exactly the single-axis one, and the detector's disturbance is 0.
    """
    p: dict = {}
    p.update(_signal("reference", spec.reference))
    dist = spec.disturbances
    if dist is None:
        dist = tuple(sc.PAPER_DISTURBANCES[NAMES.index(a)] for a in spec.axes)
    given = dict(zip(spec.axes, dist))
    single = len(spec.axes) == 1
    cfg = sc.controller_config(spec)
    gains = {ax.name: ax.gains for ax in cfg.axes}
    for index, (axis, sfx) in enumerate(SUFFIX.items()):
        model = sc.MODELS[axis]
        servo = identify(model)
        p.update(_signal(DISTURBANCE[axis], given.get(axis, sc.ZERO)))
        m = axis
        p[f"{m}.model"] = MOTOR_MODEL[spec.plant]
        p[f"{m}.K"], p[f"{m}.tau"] = servo.K, servo.tau
        p[f"{m}.a1"], p[f"{m}.a2"] = model.a[1], model.a[2]
        p[f"{m}.b0"], p[f"{m}.b1"] = model.b
        p[f"{m}.dt"] = spec.dt
        i = spec.axes.index(axis) if axis in spec.axes else 1
        p[f"{m}.meas_noise_std"] = p[f"{m}.enc_noise_std"] = spec.noise
        p[f"{m}.meas_noise_seed"], p[f"{m}.enc_noise_seed"] = noise_seeds(spec.seed, i)  # as scenarios.build
        p[f"{DELAY[axis]}.D"] = spec.delay * spec.dt
        rdob = sc.rdob_design(model, spec.gamma) if spec.observer == "rdob" else None
        axis_params = paper_axis_fmu_parameters(index, gains.get(axis, sc.NSMP_GAINS[axis]), model, rdob)
        p.update((f"controller.{k}", v) for k, v in axis_params.items())
    p["controller.structure"] = enum_value(paper.STRUCTURE, "unilateral" if single else spec.structure)
    p["controller.beta"] = spec.beta
    for key in ("solve", "predictor", "switching", "observer"):
        p[f"controller.{key}"] = enum_value(paper.OPTIONS[key], getattr(spec, key))
    p["controller.delay"] = spec.delay
    p["controller.encoder_delay"] = 0
    p["controller.preview"] = spec.preview
    p["controller.dt"] = spec.dt
    return p


def _scenario(name: str, variant: str, **changes) -> sc.RunSpec:
    return replace(sc.SCENARIOS[name][variant][1], **changes)


def _bench(name: str) -> sc.RunSpec:
    """The plant side of a benchmark of the robust mode (:data:`bilateral.sim.bench.BENCHES`) as a RunSpec."""
    from bilateral.sim.bench import BENCHES

    b = BENCHES[name]
    if b.K_scale != (1.0, 1.0) or b.tau_scale != (1.0, 1.0):
        raise ValueError(f"{name}: K/tau scaling has no RunSpec equivalent")
    return bench_spec(b)


def bench_spec(b) -> sc.RunSpec:
    """The plant side and the signals of a :class:`bilateral.sim.bench.Bench` as a RunSpec (its K/tau scaling
    aside: the caller sets the motors)."""
    return sc.RunSpec(reference=b.reference, disturbances=tuple(b.disturbances), noise=b.noise, plant=b.plant,
                      seed=b.seed, dt=b.dt, delay=b.delay, duration=b.duration)


def robust_controller(spec: sc.RunSpec, params=None) -> dict:
    """``controller.*`` of the robust preset (``preset = 2``) for ``spec``'s plant side: every parameter the
    preset reads -- the run-time fields of ``params`` (default: the robust mode's defaults) and the RDOB
    filters :func:`bilateral.control.robust.design_robust` synthesises for them (DESIGN TIME, python-control)."""
    from bilateral.control import robust

    params = params or robust.RobustParameters()
    if (params.delay, params.dt) != (spec.delay, spec.dt):
        raise ValueError(f"robust parameters delay/dt {params.delay}/{params.dt} != the spec's {spec.delay}/{spec.dt}")
    values = robust_fmu_parameters(robust.design_robust(params))
    return {"controller.preset": ROBUST, **{f"controller.{k}": v for k, v in values.items()}}


def adaptive_controller(spec: sc.RunSpec, params=None) -> dict:
    """``controller.*`` of the adaptive preset (``preset = 3``): every parameter it reads (the robust preset's
    and adaptive_*, :func:`bilateral.fmi.controller.to_fmu.adaptive_fmu_parameters`; DESIGN TIME, python-control)."""
    from bilateral.control import adaptive

    params = params or adaptive.AdaptiveParameters()
    if (params.robust.delay, params.robust.dt) != (spec.delay, spec.dt):
        raise ValueError("adaptive parameters delay/dt differ from the spec's")
    values = adaptive_fmu_parameters(adaptive.design_adaptive(params))
    return {"controller.preset": ADAPTIVE, **{f"controller.{k}": v for k, v in values.items()}}


PARAMETER_SETS: dict = {
    "paper-bilateral": (_scenario("bilateral-sine", "bilateral"),
                        "the paper's bilateral NSMP + RDOB (Fig. 10): sine reference, paper disturbances, noise 0.01"),
    "paper-unilateral": (_scenario("bilateral-sine", "unilateral"),
                         "the same controller with the unilateral structure (beta 0, Fig. 9)"),
    "noise-free": (_scenario("bilateral-sine", "bilateral", noise=0.0),
                   "paper-bilateral without measurement and encoder noise"),
    "nsmp-delay": (_scenario("nsmp-delay", "nsmp"),
                   "scan mirror, 1 rad step, 20 ms delay, NSMP with GPC prediction (Fig. 8)"),
    "nmrl-delay": (_scenario("nsmp-delay", "nmrl"),
                   "scan mirror, 1 rad step, 20 ms delay, NMRL without prediction (eq. 61, Fig. 6)"),
    "dob-low": (_scenario("dob-low", "rdob"),
                "disturbance estimation, 0.1 sin(5 pi t) on the scan mirror, RDOB (Fig. 4a); "
                "controller.observer = 2 gives the traditional DOB"),
    "dob-high": (_scenario("dob-high", "rdob"),
                 "disturbance estimation, 0.1 sin(15 pi t) on the scan mirror, RDOB (Fig. 4b)"),
    "gamma-1.065": (_scenario("gamma", "gamma-1.065"),
                    "dob-low with the RDOB synthesised at gamma = 1.065 instead of 0.98 (Fig. 5)"),
    "robust-bilateral": (_bench("bench-B"),
                         "the robust mode (controller.preset = 2, docs/robust-mode.md) on bench-B: sine reference, "
                         "paper disturbances, noise 0.01, printed-discrete plants",
                         robust_controller),
    "adaptive-bilateral": (_bench("bench-B"),
                           "the adaptive mode (controller.preset = 3, docs/adaptive.md) on bench-B: sine reference, "
                           "paper disturbances, noise 0.01, printed-discrete plants",
                           adaptive_controller),
}
"""Parameter-set name -> (RunSpec, description[, controller]).  The SSD binds ``paper-bilateral`` by default.

A third element ``controller(spec) -> {"controller.name": value}`` replaces the ``controller.*`` entries
that :func:`parameters_for` derives from the spec (a controller that is not a RunSpec controller, e.g.
the robust preset)."""


def committed_ssd():
    """The committed ``ssp/SystemStructure.ssd`` (an lxml element)."""
    from lxml import etree

    return etree.parse(str(SSP_DIR / SSD_NAME), etree.XMLParser(remove_blank_text=True)).getroot()


def default_set() -> str:
    """The set the committed SSD binds at system level (its default experiment): ``paper-bilateral``."""
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    (binding,) = committed_ssd().findall("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding", ns)
    return Path(binding.get("source")).stem


def shipped(params: dict) -> dict:
    """``params`` (:func:`parameters_for`'s convention: the pure-Python loop, which the master's
    Gauss-Seidel order reproduces) as the shipped files count them: for Jacobi coupling, i.e. minus
    the SSD's Gauss-Seidel ``CouplingOffset`` (one source: the SSD's annotation)."""
    from bilateral.cosim.ssp import read_annotations  # the engine reads the SSD's annotation

    out = dict(params)
    for coupling, name, add in read_annotations(committed_ssd()).offsets:
        if coupling == "gauss-seidel" and name in out:
            value = out[name] - add
            out[name] = int(value) if isinstance(out[name], int) else value
    return out


def typed_value(value) -> tuple:
    """(ssv element name, value text) of a parameter value."""
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    return "Real", repr(float(value))


def _value_xml(value) -> str:
    tag, text = typed_value(value)
    return f'<ssv:{tag} value="{text}"/>'


def ssv_text(name: str, params: dict, description: str = "",
             origin: str = "generated by bilateral.project from the evaluate scenario") -> str:
    """An SSP 1.0 parameter set (.ssv) with hierarchical names ``component.variable``."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if description:
        # XML comments must not contain "--"
        text = f"{description} ({origin})".replace("--", "- -")
        lines.append(f"<!-- {text} -->")
    lines.append(f'<ssv:ParameterSet xmlns:ssv="{SSV_NS}" version="1.0" name={quoteattr(name)}>')
    lines.append("  <ssv:Parameters>")
    for key in sorted(params):
        lines.append(f"    <ssv:Parameter name={quoteattr(key)}>{_value_xml(params[key])}</ssv:Parameter>")
    lines.append("  </ssv:Parameters>")
    lines.append("</ssv:ParameterSet>")
    return "\n".join(lines) + "\n"


def parameter_set_parameters(name: str) -> dict:
    """``{"component.variable": value}`` of one entry of :data:`PARAMETER_SETS`, as shipped (:func:`shipped`)."""
    spec, _, *controller = PARAMETER_SETS[name]
    params = parameters_for(spec)
    if controller:
        params = {k: v for k, v in params.items() if not k.startswith("controller.")}
        params.update(controller[0](spec))
    return shipped(params)


JACOBI_NOTE = "; controller.delay and controller.encoder_delay count the samples of Jacobi coupling"


def parameter_set_files() -> dict:
    """``{relative path: text}`` of every parameter set."""
    return {f"parameters/{name}.ssv": ssv_text(name, parameter_set_parameters(name), entry[1] + JACOBI_NOTE)
            for name, entry in PARAMETER_SETS.items()}


def write_parameter_sets(ssp_dir: Path = SSP_DIR) -> list:
    """Write :func:`parameter_set_files` under ``ssp_dir``; the paths written."""
    out = []
    for rel, text in parameter_set_files().items():
        path = Path(ssp_dir) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        out.append(path)
    return out
