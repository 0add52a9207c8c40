"""Complete pythonfmu's modelDescription.xml from the single declaration.

pythonfmu 0.7 writes no units, min/max, output
dependencies or InitialUnknowns, writes a random GUID and the build time, and
prints Real start values with only 16 significant digits.  ``complete``
rewrites it, checking first that pythonfmu's variables (names, value
references, causality, variability) are exactly the declared ones.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional

from lxml import etree

from bilateral.fmi.variables import UNITS, Var, Variables

# the FMI 2.0 schema's order of the children of fmiModelDescription
_ORDER = (
    "ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
    "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure",
)


def fmt_value(var: Var, value: Any) -> str:
    """An XML attribute value; Reals with repr (shortest exact round trip)."""
    if var.type == "Real":
        return repr(float(value))
    if var.type in ("Integer", "Enumeration"):
        return str(int(value))
    if var.type == "Boolean":
        return "true" if value else "false"
    return str(value)


def xml_type(var: Var) -> str:
    """The type element written for ``var``: an Enumeration is written as an Integer with min/max.

    libcosim (the Open Simulation Platform engine) leaves Enumeration variables out of its model,
    so they could be neither read nor set there; an Integer with min = 1, max = n and the items
    in the description reaches every importer, and the FMU sees the same fmi2SetInteger calls
    (FMI 2.0 sets an enumeration with them).  The face keeps checking the value as declared."""
    return "Integer" if var.type == "Enumeration" else var.type


def xml_description(var: Var) -> str:
    """The description written for ``var``; an Enumeration's items are listed unless it names them all."""
    text = var.description or var.name
    if var.type == "Enumeration" and not all(f"{i} = " in text for i in range(1, len(var.items) + 1)):
        text += " (" + ", ".join(f"{i} = {item}" for i, item in enumerate(var.items, start=1)) + ")"
    return text


def _bound(var: Var, value) -> str:
    return repr(float(value)) if var.type == "Real" else str(int(value))


def complete(
    xml: bytes,
    variables: Variables,
    *,
    guid: str,
    start: Optional[Mapping[str, Any]] = None,
    cosim_flags: Optional[Mapping[str, bool]] = None,
    generation_tool: Optional[str] = None,
    version: Optional[str] = None,
) -> bytes:
    """Return the completed modelDescription.xml (deterministic bytes)."""
    start = dict(start or {})
    parser = etree.XMLParser(remove_blank_text=True)
    root = etree.fromstring(xml, parser)

    # -- header: reproducible GUID, no timestamp
    root.set("guid", guid)
    if "generationDateAndTime" in root.attrib:
        del root.attrib["generationDateAndTime"]
    if generation_tool:
        root.set("generationTool", generation_tool)
    if version:
        root.set("version", version)

    cs = root.find("CoSimulation")
    for key, value in (cosim_flags or {}).items():
        cs.set(key, "true" if value else "false")

    # -- variables: check pythonfmu's registration against the declaration
    mv = root.find("ModelVariables")
    svs = list(mv.findall("ScalarVariable"))
    decl = list(variables)
    if [sv.get("name") for sv in svs] != [v.name for v in decl]:
        raise ValueError("pythonfmu's variables differ from the declaration: "
                         f"{[sv.get('name') for sv in svs]} vs {[v.name for v in decl]}")
    for vr, (sv, var) in enumerate(zip(svs, decl)):
        if sv.get("valueReference") != str(vr):
            raise ValueError(f"{var.name}: valueReference {sv.get('valueReference')} != {vr}")
        if sv.get("causality") != var.causality or sv.get("variability") != var.variability:
            raise ValueError(f"{var.name}: causality/variability differ from the declaration")
        for key in list(sv.attrib):
            del sv.attrib[key]
        sv.set("name", var.name)
        sv.set("valueReference", str(vr))
        sv.set("description", xml_description(var))
        sv.set("causality", var.causality)
        sv.set("variability", var.variability)
        if var.initial is not None:
            sv.set("initial", var.initial)
        for child in list(sv):
            sv.remove(child)
        t = etree.SubElement(sv, xml_type(var))
        if var.quantity:
            t.set("quantity", var.quantity)
        if var.unit:
            t.set("unit", var.unit)
        if var.min is not None:
            t.set("min", _bound(var, var.min))
        if var.max is not None:
            t.set("max", _bound(var, var.max))
        value = start.get(var.name, var.start)
        if value is not None:
            reason = var.check_value(value)
            if reason:
                raise ValueError(f"start value of {var.name}: {reason}")
            t.set("start", fmt_value(var, value))

    # -- UnitDefinitions (no TypeDefinitions: enumerations are written as Integer, see xml_type)
    for tag in ("UnitDefinitions", "TypeDefinitions", "ModelStructure"):
        for old in root.findall(tag):
            root.remove(old)
    units = sorted({v.unit for v in decl if v.unit})
    if units:
        ud = etree.Element("UnitDefinitions")
        for name in units:
            u = etree.SubElement(ud, "Unit", name=name)
            base = etree.SubElement(u, "BaseUnit")
            for key, exp in UNITS[name].items():
                base.set(key, str(exp))
        root.append(ud)

    # -- ModelStructure: Outputs with dependencies, InitialUnknowns
    ms = etree.Element("ModelStructure")
    outputs = [v for v in decl if v.causality == "output"]
    if outputs:
        out = etree.SubElement(ms, "Outputs")
        for v in outputs:
            u = etree.SubElement(out, "Unknown", index=str(variables.index(v.name)))
            if v.depends is not None:
                idx = sorted(variables.index(d) for d in v.depends)
                u.set("dependencies", " ".join(map(str, idx)))
                u.set("dependenciesKind", " ".join("dependent" for _ in idx))
    initial = [v for v in outputs if v.initial in ("approx", "calculated")]
    if initial:
        iu = etree.SubElement(ms, "InitialUnknowns")
        for v in initial:
            # no 'dependencies' attribute: depends on all knowns (always correct)
            etree.SubElement(iu, "Unknown", index=str(variables.index(v.name)))
    root.append(ms)

    # -- children in schema order
    children = sorted(root, key=lambda e: _ORDER.index(e.tag) if e.tag in _ORDER else len(_ORDER))
    for c in list(root):
        root.remove(c)
    for c in children:
        root.append(c)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
