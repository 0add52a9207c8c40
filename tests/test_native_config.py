"""The native controller's name-bound C is generated from the declarations, not written by hand.

``bilateral.build.controller_config`` writes ``blc_Config`` (BilateralController_config.h) and the retune and
name table ``BLC_FIELDS`` (BilateralController_ranges.h) from
``bilateral.fmi.controller.declarations.parameter_variables``; native/models/controller names no parameter
in a string (docs/native.md, "One declaration").
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from bilateral.fmi.controller.declarations import io_variables, parameter_variables
from bilateral.parameters import paper as P
from bilateral.parameters.axes import SUFFIXES
from bilateral.build import controller_config as native_config, models as native
from bilateral.fmi.variables import Var

ROOT = Path(__file__).resolve().parents[1]
CONTROLLER = ROOT / "native" / "models" / "controller"
C_TYPES = {"Real": "double", "Integer": "int", "Enumeration": "int", "Boolean": "int"}


def _struct(header: str, typedef: str = "blc_Config") -> list[tuple[str, str, int]]:
    """``[(type, field, length)]`` of a struct in a generated header (length 0: a scalar)."""
    body = re.search(r"typedef struct \{([^{}]*)\} " + typedef + ";", header, re.S).group(1)
    return [(t, n, int(k) if k else 0) for t, n, k in re.findall(r"^\s+(double|int) (\w+)(?:\[(\d+)\])?;$", body, re.M)]


def _table(text: str) -> dict[str, tuple]:
    """``{field: (length, is_int, reads, tunable, gain_axis)}`` of BLC_FIELDS."""
    rows = re.findall(r'\{"(\w+)", offsetof\(blc_Config, \1\), (\d+), (\d), (\d), (\d), (-?\d)\},', text)
    return {r[0]: tuple(map(int, r[1:])) for r in rows}


def test_the_face_and_the_native_build_read_one_list(face_module):
    assert list(face_module.BilateralController.variables) == [*io_variables(), *parameter_variables()]


def test_the_inputs_and_outputs_are_the_declaration():
    header = native_config.controller_config_header()
    for typedef, causality in (("blc_Inputs", "input"), ("blc_Outputs", "output")):
        declared = [(C_TYPES[v.type], v.name, 0) for v in io_variables() if v.causality == causality]
        assert _struct(header, typedef) == declared


def test_the_struct_is_the_declaration():
    """One field per declared parameter in value-reference order, blocks <base>_<k> as arrays, the declared
    type; every FMU parameter is a field or an element."""
    params = parameter_variables()
    struct = _struct(native_config.controller_config_header())
    names = []
    for typ, name, n in struct:
        elements = [f"{name}_{k}" for k in range(n)] if n else [name]
        names += elements
        assert {C_TYPES[cp_type] for cp_type in (p.type for p in params if p.name in elements)} == {typ}, name
    assert names == [p.name for p in params]


def test_a_declared_parameter_added_or_removed_changes_the_generated_c():
    params = list(parameter_variables())
    added = [*params, Var("robust_zeta", "parameter", start=0.5, variability="tunable"),
             *(Var(f"robust_w_{k}", "parameter", "Integer", start=0) for k in range(3))]
    struct = _struct(native_config.controller_config_header(added))
    assert struct[-2:] == [("double", "robust_zeta", 0), ("int", "robust_w", 3)]
    table = _table(native_config.controller_fields_table(added))
    assert table["robust_zeta"] == (1, 0, 2, 1, -1) and table["robust_w"] == (3, 1, 2, 0, -1)

    removed = [p for p in params if p.name != "robust_phi" and not p.name.startswith("dob_q_den_")]
    struct = {n for _, n, _ in _struct(native_config.controller_config_header(removed))}
    assert "robust_phi" not in struct and "dob_q_den" not in struct and "dob_q_num" in struct
    table = _table(native_config.controller_fields_table(removed))
    assert "robust_phi" not in table and "dob_q_den" not in table

    with pytest.raises(ValueError, match="rdob_q_num_s_3"):  # a block whose elements are not in order
        native_config.controller_config_header([p for p in params if p.name != "rdob_q_num_s_2"])


def test_the_retune_table_is_the_faces(face_module):
    """Which preset reads each field, whether it is tunable and the paper gains' axes: the face's
    PAPER_ONLY / ROBUST_ONLY / ADAPTIVE_ONLY and the declared variabilities."""
    bc = face_module
    table = _table(native_config.controller_fields_table())
    fields = native_config.fields(parameter_variables())
    assert list(table) == [name for name, _, _ in fields]
    for name, _, elements in fields:
        v = elements[0]
        reads = (1 if v.name in bc.PAPER_ONLY else 2 if v.name in bc.ROBUST_ONLY else
                 3 if v.name in bc.ADAPTIVE_ONLY else 0)
        gain, _, sfx = name.rpartition("_")
        axis = SUFFIXES.index(sfx) if gain in P.AXIS_GAINS.names and sfx in SUFFIXES else -1
        assert table[name] == (len(elements), int(v.type != "Real"), reads, int(v.variability == "tunable"), axis)


def test_the_build_ships_the_generated_headers():
    model = native.models()["BilateralController"]
    files = native.source_files(model)
    assert files["BilateralController_config.h"].decode() == native_config.controller_config_header()
    assert "BLC_FIELDS[BLC_NFIELDS]" in files["BilateralController_ranges.h"].decode()
    assert '#include "BilateralController_config.h"' in files["bilateral_controller.h"].decode()


def _literals(path: Path) -> list[str]:
    text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
    text = re.sub(r"^\s*#\s*include.*$", "", text, flags=re.M)
    return re.findall(r'"((?:[^"\\]|\\.)*)"', text)


PRINTF = r"%[-+ #0-9.]*(?:hh|h|ll|l|z)?[diouxXeEfgGcsp%]"
#: single-word parameter names that the messages use as English words ("the paper preset", "design the
#: observer", "the per-axis solve": the Python edition's texts)
ENGLISH = {"preset", "observer", "solve"}


def test_no_parameter_name_is_written_by_hand_in_the_controller():
    """No string literal of native/models/controller (or of the controller's face) names a parameter, a
    block, a name prefix (``adaptive_``) or an Enumeration item: they come from the generated tables."""
    params = parameter_variables()
    names = {p.name for p in params} | {name for name, _, _ in native_config.fields(params)}
    names |= {v.name for v in io_variables() if "_" in v.name}  # "u" and "s" are the Python message's lists
    items = {it for p in params for it in p.items}
    sources = [*sorted(CONTROLLER.glob("*.[ch]")), ROOT / "native" / "faces" / "BilateralController.c"]
    found = []
    for path in sources:
        for lit in _literals(path):
            if lit in items:
                found.append((path.name, lit))
            for word in re.findall(r"[A-Za-z_]\w*", re.sub(PRINTF, " ", lit)):
                if word in ENGLISH:
                    continue
                if word in names or (word.endswith("_") and any(n.startswith(word) for n in names)):
                    found.append((path.name, lit))
    assert not found, found
    # the check sees a hand-written name
    assert any(w in names for w in re.findall(r"[A-Za-z_]\w*", '"robust_horizon = 1 with beta > 0"'))
