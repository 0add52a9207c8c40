"""The project's own SSP: ``ssp/SystemStructure.ssd`` and its parameter sets.

Each parameter set is derived from a :class:`bilateral.sim.scenarios.RunSpec`
-- the same object ``bilateral evaluate`` runs in plain Python -- so the
co-simulation and the pure-Python loop describe one experiment once.
:func:`parameters_for` maps a spec onto the FMUs' parameters,
:func:`write_parameter_sets` writes ``ssp/parameters/*.ssv`` (a test checks
that the committed files equal it), and :func:`write_archive` packs
``dist/bilateral.ssp`` reproducibly.

Sampling: with the SSD's Gauss-Seidel order (delays, plants, disturbances,
controller) a co-simulation step samples the loop exactly like
:func:`bilateral.sim.closed_loop.simulate` (docs/cosim.md, "the project's
loop"), so ``controller.delay`` is the pure-Python ``delay`` (10); under
Jacobi the SSD's ``CouplingOffset`` adds one sample to ``controller.delay``
and to ``controller.encoder_delay``.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

from bilateral.control.plant import identify
from bilateral.plants.signals import KINDS, Signal
from bilateral.sim import scenarios as sc

ROOT = Path(__file__).resolve().parents[3]
SSP_DIR = ROOT / "ssp"
SSD_NAME = "SystemStructure.ssd"
FMUS = ("SignalSource", "MotorPlant", "TransportDelay", "BilateralController")

SUFFIX = {"scan_mirror": "s", "detector": "I"}
DISTURBANCE = {"scan_mirror": "disturbance_s", "detector": "disturbance_I"}
DELAY = {"scan_mirror": "delay_s", "detector": "delay_I"}
ENUM = {
    "structure": ("bilateral", "unilateral"),
    "solve": ("joint", "decentralised"),
    "predictor": ("gpc", "none"),
    "switching": ("fal", "saturation", "sgn"),
    "observer": ("rdob", "dob", "none"),
    "preset": ("paper", "robust", "adaptive"),
}
MOTOR_MODEL = {"continuous": 1, "printed": 2}


def _signal(prefix: str, sig: Signal) -> dict:
    return {f"{prefix}.kind": KINDS.index(sig.kind) + 1, f"{prefix}.amplitude": sig.amplitude,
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
        dist = tuple(sc.PAPER_DISTURBANCES[0 if a == "scan_mirror" else 1] for a in spec.axes)
    given = dict(zip(spec.axes, dist))
    single = len(spec.axes) == 1
    cfg = sc.controller_config(spec)
    gains = {ax.name: ax.gains for ax in cfg.axes}
    for axis, sfx in SUFFIX.items():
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
        base = 1000 * spec.seed + 10 * i  # the seeds of scenarios.build
        p[f"{m}.meas_noise_std"] = p[f"{m}.enc_noise_std"] = spec.noise
        p[f"{m}.meas_noise_seed"], p[f"{m}.enc_noise_seed"] = base + 1, base + 2
        p[f"{DELAY[axis]}.D"] = spec.delay * spec.dt
        g = gains.get(axis, sc.NSMP_GAINS[axis])
        for name in ("alpha", "c", "k1", "k2", "k3", "alpha1", "alpha2", "rho"):
            p[f"controller.{name}_{sfx}"] = getattr(g, name)
        p[f"controller.a1_{sfx}"], p[f"controller.a2_{sfx}"] = model.a[1], model.a[2]
        p[f"controller.b0_{sfx}"], p[f"controller.b1_{sfx}"] = model.b
        if spec.observer == "rdob":
            design = sc.rdob_design(model, spec.gamma)
            for poly in ("q_num", "q_den", "ks_num", "ks_den"):
                coeffs = list(getattr(design, poly))
                for k in range(8):
                    p[f"controller.rdob_{poly}_{sfx}_{k}"] = float(coeffs[k]) if k < len(coeffs) else 0.0
    p["controller.structure"] = ENUM["structure"].index("unilateral" if single else spec.structure) + 1
    p["controller.beta"] = spec.beta
    for key in ("solve", "predictor", "switching", "observer"):
        p[f"controller.{key}"] = ENUM[key].index(getattr(spec, key)) + 1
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
    values = robust.fmu_parameters(robust.design_robust(params))
    return {"controller.preset": ENUM["preset"].index("robust") + 1, **{f"controller.{k}": v for k, v in values.items()}}


def adaptive_controller(spec: sc.RunSpec, params=None) -> dict:
    """``controller.*`` of the adaptive preset (``preset = 3``): every parameter it reads (the robust preset's
    and adaptive_*, :func:`bilateral.control.adaptive.fmu_parameters`; DESIGN TIME, python-control)."""
    from bilateral.control import adaptive

    params = params or adaptive.AdaptiveParameters()
    if (params.robust.delay, params.robust.dt) != (spec.delay, spec.dt):
        raise ValueError("adaptive parameters delay/dt differ from the spec's")
    values = adaptive.fmu_parameters(adaptive.design_adaptive(params))
    return {"controller.preset": ENUM["preset"].index("adaptive") + 1, **{f"controller.{k}": v for k, v in values.items()}}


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


def _value_xml(value) -> str:
    if isinstance(value, bool):
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    if isinstance(value, int):
        return f'<ssv:Integer value="{value}"/>'
    return f'<ssv:Real value="{float(value)!r}"/>'


def ssv_text(name: str, params: dict, description: str = "") -> str:
    """An SSP 1.0 parameter set (.ssv) with hierarchical names ``component.variable``."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if description:
        # XML comments must not contain "--"
        text = f"{description} (generated by bilateral.cosim.project from the evaluate scenario)".replace("--", "- -")
        lines.append(f"<!-- {text} -->")
    lines.append('<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
                 f'version="1.0" name={quoteattr(name)}>')
    lines.append("  <ssv:Parameters>")
    for key in sorted(params):
        lines.append(f"    <ssv:Parameter name={quoteattr(key)}>{_value_xml(params[key])}</ssv:Parameter>")
    lines.append("  </ssv:Parameters>")
    lines.append("</ssv:ParameterSet>")
    return "\n".join(lines) + "\n"


def parameter_set_parameters(name: str) -> dict:
    """``{"component.variable": value}`` of one entry of :data:`PARAMETER_SETS`."""
    spec, _, *controller = PARAMETER_SETS[name]
    params = parameters_for(spec)
    if controller:
        params = {k: v for k, v in params.items() if not k.startswith("controller.")}
        params.update(controller[0](spec))
    return params


def parameter_set_files() -> dict:
    """``{relative path: text}`` of every parameter set."""
    return {f"parameters/{name}.ssv": ssv_text(name, parameter_set_parameters(name), entry[1])
            for name, entry in PARAMETER_SETS.items()}


def write_parameter_sets(ssp_dir: Path = SSP_DIR) -> list:
    out = []
    for rel, text in parameter_set_files().items():
        path = Path(ssp_dir) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        out.append(path)
    return out


def write_archive(dist: Path, ssp_dir: Path = SSP_DIR, name: str = "bilateral.ssp") -> Path:
    """``dist/bilateral.ssp``: the SSD, ``parameters/*.ssv`` and ``resources/<FMU>.fmu``.

    Entries sorted, fixed dates and permissions: the same inputs give the same bytes.
    """
    dist = Path(dist)
    entries = {SSD_NAME: (Path(ssp_dir) / SSD_NAME).read_bytes()}
    for ssv in sorted((Path(ssp_dir) / "parameters").glob("*.ssv")):
        entries[f"parameters/{ssv.name}"] = ssv.read_bytes()
    for fmu in FMUS:
        src = dist / f"{fmu}.fmu"
        if not src.is_file():
            raise FileNotFoundError(f"{src} is missing: build the FMUs first (python build_fmu.py)")
        entries[f"resources/{fmu}.fmu"] = src.read_bytes()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for member in sorted(entries):
            info = zipfile.ZipInfo(member, date_time=(1980, 1, 1, 0, 0, 0))
            info.create_system = 3
            info.external_attr = (0o100644) << 16
            # the FMUs are zips already: store them, deflate the XML
            method = zipfile.ZIP_STORED if member.endswith(".fmu") else zipfile.ZIP_DEFLATED
            zf.writestr(info, entries[member], compress_type=method)
    out = dist / name
    out.write_bytes(buf.getvalue())
    return out


if __name__ == "__main__":  # python -m bilateral.cosim.project: regenerate ssp/parameters/
    for path in write_parameter_sets():
        print(path)
