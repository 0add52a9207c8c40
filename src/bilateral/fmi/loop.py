"""The closed loop as ONE FMI 2.0 co-simulation FMU: ``dist/BilateralLoop.fmu``.

    python build_fmu.py --loop-from dist/native     # or: build_loop(fmu_dir, out) below

The container is built by fmu-manipulation-toolbox (``fmucontainer``, PyPI) from a JSON
description that is generated here from the project's SSP, read by the master
(:func:`bilateral.cosim.load_system`), so the SSP and the loop FMU never drift:

- the eight components of the SSD, each an instance of one of the four FMUs in ``fmu_dir``
  (``reference.fmu`` -> ``SignalSource.fmu``, ...), in the SSD's Gauss-Seidel order;
- its twelve connections as links;
- ``sequential`` scheduling: the container steps the FMUs one after the other in that order, each
  on the outputs just computed -- the master's default ``gauss-seidel`` coupling, so
  ``fmpy simulate BilateralLoop.fmu`` equals ``bilateral simulate`` on the SSP;
- every resolved start value of :data:`DEFAULT_SET` (the master's, for Gauss-Seidel) as the
  container's start values; the :func:`scenario_parameters` as the container's parameters, named
  as in the SSP (``reference.amplitude``, ``controller.preset``, ...); every output of every
  component as an output (``scan_mirror.theta``, ``controller.u_s``, ``controller.status``, ...).

**Initialization.**  The toolbox initializes the embedded FMUs one by one in the topological order
of the links and cuts a loop before its first FMU in the configuration order: that FMU is
initialized before the loop's values reach it (the toolbox warns).  The controller takes its
first sample from its inputs at the end of initialization, so it must not be cut; the delays
(output ``initial``) and the plants (``theta0`` plus noise) compute their outputs at t0 without
their inputs.  In the SSD's Gauss-Seidel order (controller last) the cuts fall before the delays
and the plants only (:func:`initialization_cuts`, printed at build time), so the controller starts
on the loop's values at t0, as in the master: the results are the master's bit for bit, noisy sets
included (tests/test_loop_fmu.py).  An order with the controller first would cut before it.

**Every other shipped set** is one start-values file away: ``BilateralLoop/<set>.txt`` holds
``name value`` lines (the set's ``controller.preset``, then the scenario parameters that differ
from the default set) for
``fmpy simulate dist/BilateralLoop.fmu --output-interval 0.002 --start-values $(cat
dist/BilateralLoop/<set>.txt)``.  The scenario parameters include every parameter that differs
between two shipped sets, so no set needs anything else (checked at build time).

The modelDescription is completed for reproducibility and truth: a GUID derived from the
content, no timestamp, the SSD's DefaultExperiment, and
``canHandleVariableCommunicationStepSize`` as the embedded FMUs allow.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path

NAME = "BilateralLoop"
DEFAULT_SET = "robust-bilateral"
COUPLING = "gauss-seidel"  # the toolbox's sequential mode
NAMESPACE = uuid.UUID("0b6f5c8e-3a51-4c7b-9d2e-7f3a1c9e5b42")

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
    from bilateral.cosim.system import parse_value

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


def initialization_cuts(system, order) -> list:
    """The FMUs before which the toolbox cuts a loop at initialization (its rule: topological order
    of the links, a loop cut before its first FMU in ``order``); raises if one of them has an
    output that depends on an input at a communication point (direct feedthrough: it cannot start
    from values the loop has not computed)."""
    succ = {n: set() for n in order}
    for conn in system.connections:
        if conn.src.name != conn.dst.name:
            succ[conn.src.name].add(conn.dst.name)
    preds = {n: sum(n in s for s in succ.values()) for n in order}
    remaining, cuts = list(order), []
    while remaining:
        ready = [n for n in remaining if preds[n] == 0]
        n = ready[0] if ready else remaining[0]
        if not ready:
            cuts.append(n)
            feedthrough = [c.name for c in system.connections if c.dst.name == n and c.feedthrough]
            if feedthrough:
                raise ValueError(f"the container would initialize {n} before the loop's values reach its "
                                 f"direct-feedthrough inputs ({', '.join(feedthrough)}): change the order")
        remaining.remove(n)
        for m in succ[n]:
            preds[m] -= 1
    return cuts


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def description(system, exposed) -> dict:
    """The fmucontainer JSON description of the loop (instances named ``<component>.fmu``)."""
    order = [c.name for c in system.order(COUPLING)]
    from bilateral.fmi.crosscheck import SAMPLED  # the FMUs that sample their inputs at the end of initialization

    for name in initialization_cuts(system, order):
        if system.component(name).model_description.modelName in SAMPLED:
            raise ValueError(f"the container would initialize {name} before the loop's values reach it")
    model_of = {c.name: c.model_description.modelName for c in system.components}
    starts = resolved(system)
    return {
        "name": f"{NAME}.fmu",
        "step_size": system.step_size,
        "sequential": True, "mt": False,
        "auto_link": False, "auto_input": False, "auto_output": False, "auto_parameter": False,
        "auto_local": False,
        "fmu": [f"{n}.fmu" for n in order],
        "path": {f"{n}.fmu": f"{model_of[n]}.fmu" for n in order},
        "link": [[f"{c.src.name}.fmu", c.src_var, f"{c.dst.name}.fmu", c.dst_var] for c in system.connections],
        "input": [[name, f"{name.split('.')[0]}.fmu", name.split(".", 1)[1]] for name in exposed],
        "output": [[f"{name.split('.')[0]}.fmu", name.split(".", 1)[1], name] for name in outputs(system)],
        "start": [[f"{k.split('.')[0]}.fmu", k.split(".", 1)[1], _text(v)] for k, v in starts.items()],
    }


def _complete(xml: bytes, system, guid: str) -> bytes:
    """Reproducible, truthful modelDescription: content GUID, no timestamp, the SSD's experiment."""
    from lxml import etree

    root = etree.fromstring(xml, etree.XMLParser(remove_blank_text=True))
    svs = root.find("ModelVariables").findall("ScalarVariable")
    names_by_index = {sec.tag: {u.get("index"): svs[int(u.get("index")) - 1].get("name") for u in sec}
                       for sec in root.find("ModelStructure")}
    root.set("guid", guid)
    root.attrib.pop("generationDateAndTime", None)
    root.attrib.pop("author", None)
    root.set("description", "The bilateral closed loop of Ren & Wang (2023), Fig. 1: two motors, their measurement "
                            "delays and the compound controller (the project's SSP as one FMU; defaults: the "
                            f"{DEFAULT_SET} experiment)")
    # the toolbox also lists each link's buffer as a local named like the output it carries (two
    # variables of one name: fmpy validate refuses it); the outputs hold the same values
    mv = root.find("ModelVariables")
    for sv in mv.findall("ScalarVariable"):
        if sv.get("causality") == "local":
            mv.remove(sv)
    position = {sv.get("name"): i for i, sv in enumerate(mv.findall("ScalarVariable"), start=1)}
    ms = root.find("ModelStructure")
    for section in ms:
        for u in section:
            u.set("index", str(position[names_by_index[section.tag][u.get("index")]]))
    cs = root.find("CoSimulation")
    variable = all(c.model_description.coSimulation.canHandleVariableCommunicationStepSize
                   for c in system.components)
    cs.set("canHandleVariableCommunicationStepSize", "true" if variable else "false")
    de = root.find("DefaultExperiment")
    exp = system.info.experiment
    de.set("startTime", repr(float(exp.start or 0.0)))
    de.set("stopTime", repr(float(exp.stop)))
    de.set("stepSize", repr(float(system.step_size)))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _zip(entries: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.create_system = 3
            info.external_attr = (0o100755 if name.startswith("binaries/") else 0o100644) << 16
            zf.writestr(info, entries[name], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
    return buf.getvalue()


#: listed in every start-values file, so that none is empty (``--start-values`` needs a pair)
ALWAYS = ("controller.preset",)


def start_values_files(systems: dict, exposed) -> dict:
    """``{set: "name value" lines}``: the controller preset, then the scenario parameters in which each
    set differs from the default."""
    base = resolved(systems[DEFAULT_SET])
    out = {}
    for name, system in systems.items():
        vals = resolved(system)
        changed = {k: vals[k] for k in ALWAYS}
        changed.update({k: v for k, v in vals.items() if _text(v) != _text(base[k])})
        hidden = sorted(k for k in changed if k not in exposed)
        if hidden:
            raise ValueError(f"set {name}: {hidden[:4]} differ from {DEFAULT_SET} but are not parameters of the loop")
        out[name] = "".join(f"{k} {_text(v)}\n" for k, v in changed.items())
    return out


def build_loop(fmu_dir: Path, out: Path, verbose: bool = True) -> Path:
    """Build ``out/BilateralLoop.fmu`` from the four FMUs in ``fmu_dir`` and write
    ``out/BilateralLoop/<set>.txt`` for every shipped set."""
    from fmu_manipulation_toolbox.assembly import Assembly

    from bilateral import project

    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="bilateral_loop_") as tmp:
        tmp = Path(tmp)
        systems = {name: _system(fmu_dir, name, tmp) for name in project.PARAMETER_SETS}
        try:
            base = systems[DEFAULT_SET]
            values = [resolved(s) for s in systems.values()]
            varying = {k for k in values[0] if len({_text(v[k]) for v in values}) > 1}
            exposed = scenario_parameters(base, varying)
            desc = description(base, exposed)
            starts = start_values_files(systems, set(exposed))
            work = tmp / "container"
            work.mkdir()
            for model in project.FMUS:
                shutil.copyfile(Path(fmu_dir) / f"{model}.fmu", work / f"{model}.fmu")
            (work / f"{NAME}.json").write_text(json.dumps(desc, indent=1))
            quiet = logging.getLogger("fmu_manipulation_toolbox")
            level = quiet.level
            if not verbose:
                quiet.setLevel(logging.ERROR)
            try:
                Assembly(f"{NAME}.json", fmu_directory=work).make_fmu()
            finally:
                quiet.setLevel(level)
            with zipfile.ZipFile(work / f"{NAME}.fmu") as zf:
                entries = {i.filename: zf.read(i) for i in zf.infolist() if not i.is_dir()}
            # the JSON the container was made from, as written here (the toolbox embeds a copy)
            entries = {k: v for k, v in entries.items() if not k.endswith(f"{NAME}.json")}
            entries["documentation/BilateralLoop.json"] = json.dumps(desc, indent=1).encode()
            entries["modelDescription.xml"] = _complete(entries["modelDescription.xml"], base, "")
            h = hashlib.sha256()
            for name in sorted(entries):
                h.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
            guid = "{" + str(uuid.uuid5(NAMESPACE, h.hexdigest())) + "}"
            entries["modelDescription.xml"] = _complete(entries["modelDescription.xml"], base, guid)
        finally:
            for s in systems.values():
                s.close()
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{NAME}.fmu"
    target.write_bytes(_zip(entries))
    sets = out / NAME
    sets.mkdir(exist_ok=True)
    for name, text in starts.items():
        (sets / f"{name}.txt").write_text(text)
    if verbose:
        print(f"built {target} ({len(exposed)} parameters, {len(desc['output'])} outputs) and "
              f"{len(starts)} start-values files in {sets}")
    return target
