"""The closed loop as ONE FMI 2.0 co-simulation FMU: ``dist/BilateralLoop.fmu``.

    python build_fmu.py --loop-from dist/native     # or: build_loop(fmu_dir, out) below

The FMU is the native edition's generic system engine (``native/system/bl_system.c``: component
instances of native models called through their hooks, a connection table, the Gauss-Seidel
order, the master's initialization and steps) over the neutral core and its FMI 2.0 face
(``native/core/bl_core.c``, ``native/fmi2/bl_fmi2.c``), with a C table generated here from the
project's SSP, read by the master (:func:`bilateral.cosim.load_system`), so the SSP and the loop
FMU never drift:

- the eight components of the SSD, each an instance of one of the four native models (their
  faces and algorithms, compiled in: the very sources of the FMUs in ``fmu_dir``, checked byte
  for byte at build time);
- per component the connections into it, and the SSD's Gauss-Seidel order: the master's
  default coupling, so ``fmpy simulate BilateralLoop.fmu`` equals ``bilateral simulate`` on the
  SSP, noisy sets included (the controller's sample at the end of initialization sees the loop's
  values at t0, as in the master);
- every resolved start value of :data:`DEFAULT_SET` (the master's, for Gauss-Seidel) as the
  components' start values; the :func:`scenario_parameters` as the FMU's parameters, named as in
  the SSP (``reference.amplitude``, ``controller.preset``, ...), declared as the component
  declares them (type, range, unit, variability, description); every output of every component
  as an output (``scan_mirror.theta``, ``controller.u_s``, ``controller.status``, ...).

A communication step is a whole multiple of the SSD's step (2 ms): that many steps of the loop.
A diverging controller refuses its step: the loop's doStep returns fmi2Discard with the reason
logged ("controller: ..."), ``fmi2GetBooleanStatus(fmi2Terminated)`` is true and the outputs
keep their values at the last successful communication point, so ``fmpy simulate`` keeps the
rows computed so far.  The FMU state (getFMUstate, serialization) is a byte copy, as for every
native FMU.

**Every other shipped set** is one start-values file away: ``BilateralLoop/<set>.txt`` holds
``name value`` lines (the set's ``controller.preset``, then the scenario parameters that differ
from the default set) for
``fmpy simulate dist/BilateralLoop.fmu --output-interval 0.002 --start-values $(cat
dist/BilateralLoop/<set>.txt)``.  The scenario parameters include every parameter that differs
between two shipped sets, so no set needs anything else (checked at build time).

Why not a container builder (fmu-manipulation-toolbox's ``fmucontainer``, used before): its
runtime costs about 1.3 us of CPU per step around the FMUs, more than the whole budget of the
2000x-real-time target, it reports a Discard as fmi2Error (so ``fmpy simulate`` wrote no rows)
and offers no FMU state.  See docs/loop.md.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
from pathlib import Path
from typing import Optional, Sequence

from . import ROOT
from .cgen import c_double

#: the generator BilateralLoop.c names in its first line (a source of the loop FMU: part of its GUID)
GENERATOR = "bilateral.build.loop"

NAME = "BilateralLoop"
DEFAULT_SET = "robust-bilateral"
COUPLING = "gauss-seidel"
DESCRIPTION = ("The bilateral closed loop of Ren & Wang (2023), Fig. 1: two motors, their measurement delays and the "
               "compound controller (the project's SSP as one FMU; defaults: the robust-bilateral experiment)")
#: the generic system engine of the native edition
ENGINE = tuple(ROOT / "native" / "system" / n for n in ("bl_system.c", "bl_system.h"))

#: per model, the parameters a user chooses a scenario with (besides every parameter that differs
#: between shipped sets and every controller parameter but the loop's timing)
SCENARIO = {
    "SignalSource": ("kind", "amplitude", "frequency", "phase", "offset", "start_time"),
    "MotorPlant": ("K", "tau", "model", "meas_noise_std", "enc_noise_std", "meas_noise_seed", "enc_noise_seed",
                   "coulomb", "imbalance", "theta0", "omega0"),
    "TransportDelay": (),
}
#: controller parameters fixed by the loop (its step and delays, which must match the delay FMUs and the coupling)
LOOP_TIMING = ("dt", "delay", "encoder_delay")


def _system(fmu_dir: Path, parameter_set: str, tmp: Path):
    """The master's System of the SSD variant of ``parameter_set`` with the FMUs of ``fmu_dir``."""
    from bilateral import project
    from bilateral.cosim import load_system

    d = tmp / parameter_set
    (d / "resources").mkdir(parents=True)
    (d / project.SSD_NAME).write_bytes(project.variant_ssd(parameter_set))
    for model in project.FMUS:
        src = Path(fmu_dir) / f"{model}.fmu"
        if not src.is_file():
            raise FileNotFoundError(f"{src} is missing: build the FMUs first")
        shutil.copyfile(src, d / "resources" / f"{model}.fmu")
    return load_system(d)


def resolved(system) -> dict:
    """``{"component.variable": value}`` of every parameter: the start value the master sets for
    :data:`COUPLING`, else the FMU's own."""
    from bilateral.cosim.values import parse_value

    starts = system.start_values(COUPLING)
    out = {}
    for comp in system.components:
        for v in comp.model_description.modelVariables:
            if v.causality == "parameter":
                given = starts[comp.name].get(v.name)
                out[f"{comp.name}.{v.name}"] = given[0] if given else parse_value(v, v.start, v.name)
    return out


def scenario_parameters(system, varying=()) -> list:
    """The container's parameters (``component.variable``, SSD order, then declaration order)."""
    out = []
    for comp in system.components:
        model = comp.model_description.modelName
        for v in comp.model_description.modelVariables:
            if v.causality != "parameter":
                continue
            name = f"{comp.name}.{v.name}"
            if (v.name in SCENARIO.get(model, ()) or name in varying
                    or (model == "BilateralController" and v.name not in LOOP_TIMING)):
                out.append(name)
    return out


def outputs(system) -> list:
    return [f"{c.name}.{v.name}" for c in system.components for v in c.model_description.modelVariables
            if v.causality == "output"]


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


#: listed in every start-values file, so that none is empty (``--start-values`` needs a pair)
ALWAYS = ("controller.preset",)


def start_values_text(values: dict, base: dict, exposed, name: str) -> str:
    """The ``name value`` lines of a start-values file: the controller preset (:data:`ALWAYS`), then the
    entries of ``values`` that differ from the loop's ``base``; ValueError naming any of them the loop does
    not expose (a value it fixes, e.g. its delays)."""
    values = {**base, **values}
    changed = {k: values[k] for k in ALWAYS}
    changed.update({k: v for k, v in values.items() if k not in base or _text(v) != _text(base[k])})
    hidden = sorted(k for k in changed if k not in exposed)
    if hidden:
        raise ValueError(f"set {name}: {', '.join(hidden[:4])} differ from {DEFAULT_SET} but are not parameters "
                         f"of the loop FMU (it fixes them): run the set in the SSP instead")
    return "".join(f"{k} {_text(v)}\n" for k, v in changed.items())


def start_values_files(systems: dict, exposed) -> dict:
    """``{set: "name value" lines}``: the controller preset, then the scenario parameters in which each
    set differs from the default."""
    base = resolved(systems[DEFAULT_SET])
    return {name: start_values_text(resolved(system), base, exposed, name) for name, system in systems.items()}


def exposed_parameters(systems: dict) -> list:
    """The loop's parameters (:func:`scenario_parameters` of the default set, with every parameter that
    differs between the sets of ``systems``)."""
    values = [resolved(s) for s in systems.values()]
    varying = {k for k in values[0] if len({_text(v[k]) for v in values}) > 1}
    return scenario_parameters(systems[DEFAULT_SET], varying)


def set_start_values(params: dict, loop_parameters: dict, name: str) -> str:
    """The start-values file of a parameter set that is not shipped (e.g. written by ``bilateral design``):
    ``params`` counted as the shipped sets count them (:func:`bilateral.project.parameter_sets.shipped`),
    ``loop_parameters`` the loop FMU's ``{parameter: start}`` (:func:`loop_parameters`).  The values the loop
    fixes are the default set's (:func:`bilateral.project.parameter_sets.parameter_set_parameters`)."""
    from bilateral import project

    base = {**project.parameter_set_parameters(DEFAULT_SET), **loop_parameters}
    return start_values_text(params, base, loop_parameters, name)


def loop_parameters(loop_fmu) -> dict:
    """``{parameter: start value}`` of a built loop FMU (its model description)."""
    from fmpy import read_model_description

    from bilateral.cosim.values import parse_value

    path = Path(loop_fmu)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no loop FMU (build it: python build_fmu.py)")
    md = read_model_description(str(path), validate=False)
    if md.modelName != NAME:
        raise ValueError(f"{path} is {md.modelName}, not the loop FMU {NAME}")
    return {v.name: parse_value(v, v.start, v.name) for v in md.modelVariables if v.causality == "parameter"}


# ------------------------------------------------------------------------- the C table
def table(system, exposed: Sequence[str]) -> dict:
    """What the loop FMU runs, from the master's System: ``components`` (name, model, start values
    ``{vr: value}``, inputs ``[(source index, source vr, vr, factor, offset, transformed)]``), the
    Gauss-Seidel ``order`` (indices), ``ports`` (per loop variable: component index, vr) and
    ``step``.  The loop's variables are ``exposed`` (parameters), then :func:`outputs`."""
    idx = {c.name: i for i, c in enumerate(system.components)}
    starts = system.start_values(COUPLING)
    comps = []
    for c in system.components:
        inputs = []
        for conn in system.connections:
            if conn.dst is not c:
                continue
            if conn.transformed and conn.type != "Real":
                raise ValueError(f"{conn.name}: a LinearTransformation on a {conn.type} connection")
            inputs.append((idx[conn.src.name], c_vr(conn.src, conn.src_var), c_vr(c, conn.dst_var),
                           float(conn.factor), float(conn.offset), bool(conn.transformed)))
        comps.append({"name": c.name, "model": c.model_description.modelName,
                      "start": {c_vr(c, k): float(v) for k, (v, _) in starts[c.name].items()},
                      "inputs": inputs})
    ports = [(idx[n.split(".", 1)[0]], c_vr(system.component(n.split(".", 1)[0]), n.split(".", 1)[1]))
             for n in [*exposed, *outputs(system)]]
    return {"components": comps, "order": [idx[c.name] for c in system.order(COUPLING)], "ports": ports,
            "n_parameters": len(exposed), "step": float(system.step_size)}


def c_vr(comp, var: str) -> int:
    return comp.variables[var].valueReference


def system_source(tab: dict, names: Sequence[str], nvars: dict) -> str:
    """``BilateralLoop.c``: the loop's table for the generic engine and its BLModel (the hooks
    with the table); ``names``: the loop's variable names (comments), ``nvars``: model -> count."""
    comps = tab["components"]
    models = sorted({c["model"] for c in comps})
    max_nvars = max(nvars[m] for m in models)
    out = [f"/* {NAME}: generated by {GENERATOR} from the project's SSP -- do not edit */",
           f'#include "{NAME}_variables.h"', '#include "bl_system.h"', "",
           f"extern const BLModel {', '.join(f'bl_model_{m}' for m in models)};", ""]
    for i, c in enumerate(comps):
        out.append(f"/* {c['name']} ({c['model']}) */")
        if c["start"]:
            vrs = sorted(c["start"])
            out.append(f"static const unsigned START_VR_{i}[] = {{{', '.join(map(str, vrs))}}};")
            out.append(f"static const double START_{i}[] = {{{', '.join(c_double(c['start'][k]) for k in vrs)}}};")
        if c["inputs"]:
            out.append(f"static const BLConnection INPUTS_{i}[] = {{")
            for src, svr, dvr, factor, offset, transformed in c["inputs"]:
                out.append(f"    {{{{{src}, {svr}}}, {dvr}, {int(transformed)}, {c_double(factor)}, {c_double(offset)}}},"
                           f" /* {comps[src]['name']} -> {c['name']} */")
            out.append("};")
    out.append("static const BLComponent COMPONENTS[] = {")
    for i, c in enumerate(comps):
        st = f"START_VR_{i}, START_{i}, {len(c['start'])}u" if c["start"] else "NULL, NULL, 0u"
        ins = f"INPUTS_{i}, {len(c['inputs'])}u" if c["inputs"] else "NULL, 0u"
        out.append(f'    {{"{c["name"]}", &bl_model_{c["model"]}, {st}, {ins}}},')
    out.append("};")
    out.append(f"static const unsigned ORDER[] = {{{', '.join(map(str, tab['order']))}}};")
    out.append("static const BLPort PORTS[BL_NVARS] = {")
    out += [f"    {{{ci}, {vr}}}, /* {names[k]} */" for k, (ci, vr) in enumerate(tab["ports"])]
    out.append("};")
    outs = list(range(tab["n_parameters"], len(tab["ports"])))
    out.append(f"static const unsigned OUTPUTS[] = {{{', '.join(map(str, outs))}}};")
    out += [f"#define MAX_NVARS {max_nvars}u",
            f"static const BLSystem SYSTEM = {{COMPONENTS, {len(comps)}u, ORDER, PORTS, BL_NVARS, OUTPUTS, "
            f"{len(outs)}u, MAX_NVARS, {c_double(tab['step'])}}};",
            "",
            "/* the loop as a model of the FMI layer: the engine's hooks with this table */",
            "static int check(const double *v, char *why, size_t why_len) {",
            "    double scratch[MAX_NVARS];",
            "    return bl_system_check(&SYSTEM, v, scratch, why, why_len);",
            "}",
            "static size_t state_size(const double *v, double h) {",
            "    double scratch[MAX_NVARS];",
            "    return bl_system_state_size(&SYSTEM, v, h, scratch);",
            "}",
            "static int setup(BLInstance *inst, void *state, double *v, double t0, char *why, size_t why_len) {",
            "    return bl_system_setup(&SYSTEM, inst, state, v, t0, why, why_len);",
            "}",
            "static int check_step(BLInstance *inst, const double *v, double h, char *why, size_t why_len) {",
            "    double scratch[MAX_NVARS];",
            "    return bl_system_check_step(&SYSTEM, inst, v, h, scratch, why, why_len);",
            "}",
            "static int begin(BLInstance *inst, void *state, double *v, double h, char *why, size_t why_len) {",
            "    double scratch[MAX_NVARS];",
            "    return bl_system_begin(&SYSTEM, inst, state, v, h, scratch, why, why_len);",
            "}",
            "static int step(BLInstance *inst, void *state, double *v, double t, double h, char *why, size_t why_len) {",
            "    return bl_system_step(&SYSTEM, inst, state, v, t, h, why, why_len);",
            "}",
            "static int retune(BLInstance *inst, void *state, double *v, const unsigned char *changed, char *why,",
            "                  size_t why_len) {",
            "    return bl_system_retune(&SYSTEM, inst, state, v, changed, why, why_len);",
            "}",
            "static int validate(const double *v, const void *state, size_t size, double h, char *why, size_t why_len) {",
            "    double scratch[MAX_NVARS];",
            "    return bl_system_validate(&SYSTEM, v, state, size, h, scratch, why, why_len);",
            "}",
            "",
            "/* a constant communication step (a whole multiple of the system's) */",
            "const BLModel bl_model = {BL_MODEL_NAME, BL_GUID, BL_VARIABLES, BL_NVARS, -1, NULL, 1,",
            "                          check, state_size, setup, check_step, begin, step, retune, validate};", ""]
    return "\n".join(out)


@dataclasses.dataclass
class LoopDeclaration:
    """The loop FMU's declaration, for the native generator (like a face's): its variables are the
    components' declared variables, renamed ``component.variable``, starting at the default set."""

    variables: object
    default_experiment: object
    model_name: str = NAME
    description: str = DESCRIPTION
    author: Optional[str] = None
    license: Optional[str] = None
    version: Optional[str] = None
    constant_step: bool = True  # a whole multiple of the system's step, the same at every step
    fixed_step_parameter: Optional[str] = None


def declaration(system, exposed: Sequence[str], faces: dict) -> LoopDeclaration:
    """``faces``: model name -> its face (declaration owner)."""
    from pythonfmu.default_experiment import DefaultExperiment

    from bilateral.fmi.variables import Variables

    starts = resolved(system)
    out = []
    for name in [*exposed, *outputs(system)]:
        comp, var = name.split(".", 1)
        v = faces[system.component(comp).model_description.modelName].variables[var]
        if v.causality == "output":
            out.append(dataclasses.replace(v, name=name, depends=()))  # the loop has no inputs
        else:
            out.append(dataclasses.replace(v, name=name, start=v.coerce(starts[name])))
    exp = system.info.experiment
    some = next(iter(faces.values()))
    return LoopDeclaration(Variables(tuple(out), {v.name: v for v in out}),
                           DefaultExperiment(start_time=float(exp.start or 0.0), stop_time=float(exp.stop),
                                             step_size=float(system.step_size)),
                           author=getattr(some, "author", None), license=getattr(some, "license", None))


def _same_sources(fmu: Path, ours: dict) -> None:
    """Refuse to build the loop from FMUs whose sources are not the ones compiled into it."""
    import zipfile

    with zipfile.ZipFile(fmu) as zf:
        theirs = {n[len("sources/"):]: zf.read(n) for n in zf.namelist() if n.startswith("sources/")}
    if theirs != ours:
        diff = sorted(n for n in set(theirs) | set(ours) if theirs.get(n) != ours.get(n))
        raise ValueError(f"{fmu} was built from other sources than this checkout's ({', '.join(diff[:4])}): "
                         "rebuild it (python build_fmu.py)")


def build_loop(fmu_dir: Path, out: Path, platforms=("linux64",), version: str = "0.1.0",
               verbose: bool = True) -> Path:
    """Build ``out/BilateralLoop.fmu`` from the native models of the four FMUs in ``fmu_dir`` and
    write ``out/BilateralLoop/<set>.txt`` for every shipped set.  The models' declarations and
    build-time start values are :func:`bilateral.build.products.build_products`'."""
    import fmpy

    from bilateral import project

    from . import fmi2
    from . import models as native
    from .products import build_products

    out = Path(out)
    models = native.models()
    with tempfile.TemporaryDirectory(prefix="bilateral_loop_") as tmp:
        tmp = Path(tmp)
        systems = {name: _system(fmu_dir, name, tmp) for name in project.PARAMETER_SETS}
        try:
            base = systems[DEFAULT_SET]
            exposed = exposed_parameters(systems)
            starts = start_values_files(systems, set(exposed))
            used = sorted({c.model_description.modelName for c in base.components})
            faces, gen = {}, tmp / "generated"
            gen.mkdir()
            algorithm, generated = [], []
            for m in used:
                model = models[m]
                face, start, _ = build_products(ROOT / model.script)
                faces[m] = face
                guid = fmpy.read_model_description(str(Path(fmu_dir) / f"{m}.fmu")).guid
                _same_sources(Path(fmu_dir) / f"{m}.fmu",
                              {**native.source_files(model), f"{m}_variables.h": model.variables_header(
                                  face, start, guid).encode()})
                (gen / f"{m}_variables.h").write_text(model.variables_header(face, start, guid,
                                                                            symbol=f"bl_model_{m}"))
                algorithm += [model.face, *model.algorithm]
                for n, text in model.generated_headers().items():  # what its algorithm includes
                    (gen / n).write_text(text)
                    generated.append(gen / n)
            decl = declaration(base, exposed, faces)
            tab = table(base, exposed)
            (gen / f"{NAME}.c").write_text(system_source(tab, [v.name for v in decl.variables],
                                                         {m: len(faces[m].variables) for m in used}))
            loop_model = native.NativeModel(NAME, gen / f"{NAME}.c", tuple(algorithm),
                                            declaration=decl,
                                            extra_sources=(*ENGINE, *(gen / f"{m}_variables.h" for m in used),
                                                           *sorted(generated)))
            target = fmi2.build_fmu(loop_model, decl, {}, out, platforms=platforms, version=version)
        finally:
            for s in systems.values():
                s.close()
    sets = out / NAME
    sets.mkdir(exist_ok=True)
    for name, text in starts.items():
        (sets / f"{name}.txt").write_text(text)
    if verbose:
        print(f"built {target} ({len(exposed)} parameters, {len(outputs(base))} outputs; {', '.join(platforms)}) "
              f"and {len(starts)} start-values files in {sets}")
    return target
