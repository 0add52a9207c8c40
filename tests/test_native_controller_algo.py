"""The BilateralController algorithm in C (native/models/controller) against the Python edition.

The C library is compiled into tmp_path and driven with ctypes.  The reference is the pythonfmu
face's own code path (fmu_src/bilateral_controller.py: ``setup`` builds the controller from the
FMU parameters, ``_sample`` steps it, ``retune`` applies tunable parameters), fed with inputs
recorded from the Python closed loop (bilateral.sim) for each preset and structural option, with
and without noise.  Every output is compared BIT FOR BIT (both editions use this machine's libm).
One run also goes through a small C driver built with -fsanitize=address,undefined.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bilateral.control.presets import NMRL

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "native" / "models" / "controller"
HEADER = SRC / "bilateral_controller.h"
H = 0.002
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
OUTPUTS = ("u_s", "u_I", "uf_s", "uf_I", "d_hat_s", "d_hat_I", "y_hat_s", "y_hat_I", "s_s", "s_I")
INPUTS = ("yr", "yr_next", "y_s", "y_I", "enc_s", "enc_I")
ENUMS = {"structure": ("bilateral", "unilateral"), "solve": ("joint", "decentralised"),
         "predictor": ("gpc", "none"), "switching": ("fal", "saturation", "sgn"),
         "observer": ("rdob", "dob", "none")}
BLC_OK, BLC_REFUSED, BLC_DIVERGED, BLC_IGNORED = 0, 1, 2, 3
GAINS = ("alpha", "c", "k1", "k2", "k3", "alpha1", "alpha2", "rho")

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


# ---------------------------------------------------------------------- the C side
def _config_header() -> str:
    """The generated BilateralController_config.h (blc_Config), as the build writes it."""
    from bilateral.build import controller_config

    return controller_config.controller_config_header()


def _struct_fields(name: str):
    """(field, ctype) of a typedef struct in the header or the generated config header (so the test cannot
    drift from them)."""
    text = re.sub(r"/\*.*?\*/", "", HEADER.read_text() + _config_header(), flags=re.S)
    macros = {m[0]: int(m[1]) for m in re.findall(r"#define\s+(\w+)\s+(\d+)", text)}
    body = re.search(r"typedef struct \{([^{}]*)\}\s*" + name + ";", text).group(1)
    fields = []
    for stmt in body.split(";"):
        stmt = stmt.strip()
        if not stmt:
            continue
        typ, rest = stmt.split(None, 1)
        ctype = {"double": ctypes.c_double, "int": ctypes.c_int}[typ]
        for decl in rest.split(","):
            decl = decl.strip()
            m = re.fullmatch(r"(\w+)\[(\w+)\]", decl)
            if m:
                fields.append((m[1], ctype * (macros[m[2]] if m[2] in macros else int(m[2]))))
            else:
                fields.append((decl, ctype))
    return fields


class Config(ctypes.Structure):
    _fields_ = _struct_fields("blc_Config")


class Inputs(ctypes.Structure):
    _fields_ = _struct_fields("blc_Inputs")


class Outputs(ctypes.Structure):
    _fields_ = _struct_fields("blc_Outputs")


ARRAYS = {n: t._length_ for n, t in Config._fields_ if hasattr(t, "_length_")}


SHARED = ROOT / "native" / "models" / "plants"  # bl_repr (Python's float repr), bl_math, bl_strict_fp.h
# every C file of the folder, as the build takes them (bilateral.build.models.source_files)
LIB_SOURCES = (*sorted(SRC.glob("*.c")), SHARED / "bl_repr.c", SHARED / "bl_math.c")


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """The generated headers the algorithm includes (``<Model>_ranges.h``), as the build writes them."""
    from bilateral.build import models

    return models.write_ranges_headers(tmp_path_factory.mktemp("generated"))


def _compile(out: Path, generated: Path, extra=(), sources=()) -> Path:
    cmd = ["cc", *CFLAGS, "-I", str(SHARED), "-I", str(generated), *extra, *map(str, LIB_SOURCES), *map(str, sources), "-o", str(out),
           "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def objects(tmp_path_factory, generated):
    """The algorithm's object files (-fPIC), compiled once."""
    out = tmp_path_factory.mktemp("blc")
    objs = []
    for src in LIB_SOURCES:
        obj = out / (src.stem + ".o")
        subprocess.run(["cc", *CFLAGS, "-fPIC", "-I", str(SHARED), "-I", str(generated), "-c", str(src), "-o",
                        str(obj)], check=True)
        objs.append(obj)
    return objs


@pytest.fixture(scope="module")
def lib_path(objects):
    so = objects[0].parent / "libblc.so"
    subprocess.run(["cc", "-shared", *map(str, objects), "-o", str(so), "-lm"], check=True)
    return so


@pytest.fixture(scope="module")
def lib(lib_path):
    so = ctypes.CDLL(str(lib_path))
    so.blc_state_size.restype = ctypes.c_size_t
    so.blc_state_size.argtypes = [ctypes.POINTER(Config)]
    so.blc_init.argtypes = [ctypes.c_void_p, ctypes.POINTER(Config), ctypes.c_char_p, ctypes.c_size_t]
    so.blc_step.argtypes = [ctypes.c_void_p, ctypes.POINTER(Inputs), ctypes.c_double, ctypes.POINTER(Outputs),
                            ctypes.c_char_p, ctypes.c_size_t]
    so.blc_retune.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
    so.blc_outputs.argtypes = [ctypes.c_void_p, ctypes.POINTER(Outputs)]
    so.blc_state_valid.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
    return so


class Native:
    """One C controller instance (state block owned by Python)."""

    def __init__(self, lib, values: dict):
        self.lib = lib
        self.cfg = config_from_values(values)
        self.size = lib.blc_state_size(ctypes.byref(self.cfg))
        self.state = ctypes.create_string_buffer(self.size)
        self.why = ctypes.create_string_buffer(2048)
        self.rc = lib.blc_init(self.state, ctypes.byref(self.cfg), self.why, len(self.why))
        self.inp, self.out = Inputs(), Outputs()

    @property
    def reason(self) -> str:
        return self.why.value.decode()

    def step(self, row, t):
        for name, v in zip(INPUTS, row):
            setattr(self.inp, name, v)
        rc = self.lib.blc_step(self.state, ctypes.byref(self.inp), t, ctypes.byref(self.out), self.why, len(self.why))
        return rc, [getattr(self.out, n) for n in OUTPUTS] + [self.out.status]

    def retune(self, name, value):
        return self.lib.blc_retune(self.state, name.encode(), float(value), self.why, len(self.why))

    def save(self) -> bytes:
        return self.state.raw

    def restore(self, raw: bytes) -> None:
        ctypes.memmove(self.state, raw, self.size)


def config_from_values(values: dict) -> Config:
    cfg = Config()
    for name, typ in Config._fields_:
        if name in ARRAYS:
            arr = getattr(cfg, name)
            for k in range(ARRAYS[name]):
                arr[k] = float(values[f"{name}_{k}"])
        else:
            v = values[name]
            setattr(cfg, name, int(v) if typ is ctypes.c_int else float(v))
    return cfg


# ---------------------------------------------------------------------- the Python side
@pytest.fixture(scope="module")
def defaults(face_module):
    """Every FMU parameter at its start value, the RDOB filters from the build hook (as in the FMU)."""
    cls = face_module.BilateralController
    from bilateral.control import adaptive, presets, robust
    from bilateral.control.plant import DETECTOR, SCAN_MIRROR
    from bilateral.fmi.controller.to_fmu import adaptive_fmu_parameters, paper_axis_fmu_parameters, robust_fmu_parameters
    from bilateral.sim.scenarios import rdob_design

    values = {v.name: v.start for v in cls.variables if v.causality == "parameter"}
    # = cls.build_hook(None)["start"] (test_controller_fmu checks that), from the designs the
    # closed-loop recordings use too (cached: each H-infinity synthesis runs once)
    values.update({n: v for n, v in robust_fmu_parameters(robust.design_robust()).items()
                   if n.startswith("robust_rdob_")})
    values.update({n: v for n, v in adaptive_fmu_parameters(adaptive.design_adaptive()).items()
                   if n.startswith("adaptive_rdob_")})
    for axis, (model, gains) in enumerate(((SCAN_MIRROR, presets.NSMP_SCAN_MIRROR), (DETECTOR, presets.NSMP_DETECTOR))):
        design = rdob_design(model, 0.98)
        values.update({n: v for n, v in paper_axis_fmu_parameters(axis, gains, model, design).items()
                       if n.startswith("rdob_")})
    return values


class Face:
    """The pythonfmu face's model hooks, without FMI around them."""

    def __init__(self, bc, values: dict):
        self.f = bc.BilateralController(instance_name="ref", resources=None)
        self.f.values.update(values)
        self.error = None
        try:
            self.f.setup()
        except ValueError as exc:
            self.error = str(exc)

    def step(self, row, t):
        v = self.f.values
        for name, x in zip(INPUTS, row):
            v[name] = x
        try:
            self.f._sample(t)
            err = None
        except ValueError as exc:
            err = str(exc)
        return err, [float(v[n]) for n in OUTPUTS] + [int(v["status"])]

    def retune(self, name, value):
        self.f.values[name] = value
        try:
            self.f.retune({name})
        except ValueError as exc:
            return str(exc)
        return None


# ---------------------------------------------------------------------- recorded inputs
def _record_paper(spec_fields: dict, noise: float, duration: float = 1.0) -> np.ndarray:
    from bilateral.sim.scenarios import SINE, RunSpec, run

    spec = RunSpec(noise=noise, duration=duration, reference=SINE, **spec_fields)
    return _rows(run(spec), spec.reference)


def _record_bench(variant: str, noise: float, duration: float = 1.0) -> np.ndarray:
    from bilateral.sim import bench

    b = bench.Bench(noise=noise, duration=duration)
    return _rows(bench.run(variant, b), b.reference)


def _record_robust(noise: float, duration: float = 1.0) -> np.ndarray:
    return _record_bench("robust", noise, duration)


def _record_adaptive(noise: float, duration: float = 2.0) -> np.ndarray:
    """2 s of the adaptive bench: the tracker locks and the gate opens within it."""
    return _record_bench("adaptive", noise, duration)


def _rows(traj, reference) -> np.ndarray:
    n = len(traj.t)
    yr_next = np.array([reference.value((k + 1) * H) for k in range(n)])
    return np.column_stack([traj.yr, yr_next, traj.y_meas[:, 0], traj.y_meas[:, 1], traj.enc[:, 0], traj.enc[:, 1]])


def _bits(rows) -> np.ndarray:
    return np.asarray(rows, dtype=float).view(np.int64)


def _replay(lib, bc, values, rows, changes=None):
    """Both editions over the recorded rows; ``changes``: {sample: {name: value}} retuned before it."""
    native, face = Native(lib, values), Face(bc, values)
    assert face.error is None and native.rc == BLC_OK, (face.error, native.reason)
    py, c = [], []
    for k, row in enumerate(rows.tolist()):  # Python floats, as the FMU's inputs are
        for name, value in (changes or {}).get(k, {}).items():
            assert face.retune(name, value) is None
            assert native.retune(name, value) == BLC_OK, native.reason
        t = k * H
        err, out_py = face.step(row, t)
        rc, out_c = native.step(row, t)
        py.append(out_py)
        c.append(out_c)
        if err is not None:
            assert rc == BLC_DIVERGED and native.reason == err
            break
        assert rc == BLC_OK, native.reason
    return np.array(py), np.array(c)


def _assert_bitwise(py, c):
    assert py.shape == c.shape
    diff = np.argwhere(_bits(py) != _bits(c))
    if diff.size:
        k, j = diff[0]
        name = (OUTPUTS + ("status",))[j]
        pytest.fail(f"first difference at sample {k}, {name}: python {py[k, j]!r} != C {c[k, j]!r} "
                    f"(max |diff| {np.nanmax(np.abs(py - c)):.3g}, {len(diff)} values differ)")


# name: (face parameters, RunSpec fields of the recording)
PAPER_CASES = {
    "default": ({}, {}),
    "decentralised": ({"solve": 2}, {"solve": "decentralised"}),
    "unilateral": ({"structure": 2}, {"structure": "unilateral"}),
    "beta-0.5": ({"beta": 0.5}, {"beta": 0.5}),
    "no-prediction": ({"predictor": 2, **{f"{g}_{x}": getattr(NMRL, g) for g in GAINS for x in "sI"}},
                      {"predictor": "none", "gains": (NMRL, NMRL)}),
    "saturation": ({"switching": 2}, {"switching": "saturation"}),
    "sgn": ({"switching": 3}, {"switching": "sgn"}),
    "dob": ({"observer": 2}, {"observer": "dob"}),
    "no-observer": ({"observer": 3}, {"observer": "none"}),
    "no-preview": ({"preview": False}, {"preview": False}),
    "encoder-delay-1": ({"encoder_delay": 1}, {}),
    "delay-3": ({"delay": 3}, {"delay": 3}),
    "delay-0": ({"delay": 0}, {"delay": 0}),
    "dob-encoder-delay-2": ({"observer": 2, "encoder_delay": 2}, {"observer": "dob"}),
    "unilateral-decentralised-saturation": ({"structure": 2, "solve": 2, "switching": 2},
                                            {"structure": "unilateral", "solve": "decentralised",
                                             "switching": "saturation"}),
    # RDOB with KS and Q on different denominators: two filters instead of the shared one
    "rdob-unfused": ("unfused", {}),
    # order-0 RDOB polynomials (static gains)
    "rdob-static": ({**{f"rdob_{p}_{x}_{k}": 0.0 for p in ("q_num", "q_den", "ks_num", "ks_den") for x in "sI"
                        for k in range(8)},
                     "rdob_q_den_s_0": 1.0, "rdob_q_den_I_0": 1.0, "rdob_ks_den_s_0": 2.0, "rdob_ks_den_I_0": 1.0,
                     "rdob_ks_num_s_0": 0.25, "rdob_ks_num_I_0": 0.5}, {}),
}


def _unfused(values: dict) -> dict:
    """The build-time RDOBs with KS's denominator moved by 1e-9 (scan mirror) or one tap longer (detector)."""
    out = dict(values)
    out["rdob_ks_den_s_1"] = values["rdob_ks_den_s_1"] * (1 + 1e-9)
    last = max(k for k in range(8) if values[f"rdob_ks_den_I_{k}"] != 0.0)
    out[f"rdob_ks_den_I_{last + 1}"] = 1e-7
    return _signed(out)


def _signed(values: dict) -> dict:
    """``values`` whose edited coefficients are taken as their design's (the fingerprints computed again)."""
    from bilateral.fmi.controller.fingerprints import signed

    return signed(values)

ROBUST_CASES = {
    "default": {},
    "encoder-delay-1": {"encoder_delay": 1},
    "mismatch-pole": {"robust_mismatch_pole": 0.5},
    "no-observer": {"robust_observer": False},
    "horizon-1-beta-0": {"robust_horizon": 1, "beta": 0.0},
    "horizon-3": {"robust_horizon": 3, "beta": 2.0},
    "rdob-unfused": "unfused",  # KS's denominator moved by 1e-13: Q = G KS still holds to 1e-9
}


@pytest.fixture(scope="module")
def recordings():
    return {}


def _recorded(recordings, key, make):
    if key not in recordings:
        recordings[key] = make()
    return recordings[key]


def _paper_rows(recordings, noise=0.003):
    """The paper preset's closed loop (it survives noise 0.003 rad; at the paper's 0.01 it diverges)."""
    return _recorded(recordings, ("paper", (), noise), lambda: _record_paper({}, noise))


@pytest.mark.parametrize("noise", [0.0, 0.003], ids=["clean", "noisy"])
@pytest.mark.parametrize("case", list(PAPER_CASES))
def test_paper_preset_is_bit_for_bit_the_python_controller(lib, face_module, defaults, recordings, case, noise):
    params, spec = PAPER_CASES[case]
    rows = _recorded(recordings, ("paper", tuple(sorted(spec.items())), noise), lambda: _record_paper(spec, noise))
    values = _unfused(defaults) if params == "unfused" else _signed({**defaults, **params})
    py, c = _replay(lib, face_module, values, rows)
    assert len(py) == len(rows)  # up to the end, or the sample where the closed loop diverged
    print(case, noise, len(rows))
    _assert_bitwise(py, c)


@pytest.mark.parametrize("noise", [0.0, 0.01], ids=["clean", "noisy"])
@pytest.mark.parametrize("case", list(ROBUST_CASES))
def test_robust_preset_is_bit_for_bit_the_python_controller(lib, face_module, defaults, recordings, case, noise):
    rows = _recorded(recordings, ("robust", noise), lambda: _record_robust(noise))
    changes = ROBUST_CASES[case]
    if changes == "unfused":
        changes = {f"robust_rdob_ks_den_{x}_1": defaults[f"robust_rdob_ks_den_{x}_1"] * (1 + 1e-13) for x in "sI"}
    py, c = _replay(lib, face_module, _signed({**defaults, "preset": 2, **changes}), rows)
    assert len(py) == len(rows)
    _assert_bitwise(py, c)


def test_retuning_while_running_is_the_python_retune(lib, face_module, defaults, recordings):
    rows = _paper_rows(recordings)
    changes = {150: {"beta": 0.3, "k1_s": 2.0, "alpha_I": 0.001}, 300: {"rho_s": 0.3, "c_I": 1.5}}
    py, c = _replay(lib, face_module, defaults, rows, changes)
    _assert_bitwise(py, c)
    rows = _recorded(recordings, ("robust", 0.01), lambda: _record_robust(0.01))
    changes = {150: {"beta": 0.5, "robust_k1": 8.0}, 300: {"robust_phi": 0.1, "robust_alpha2": 1.2, "robust_c": 2.0}}
    py, c = _replay(lib, face_module, {**defaults, "preset": 2}, rows, changes)
    _assert_bitwise(py, c)


def test_divergence_latches_with_the_python_message(lib, face_module, defaults, recordings):
    # the paper preset's own closed loop diverges at the paper's noise level (0.084 s)
    rows = _paper_rows(recordings, 0.01)
    py, c = _replay(lib, face_module, defaults, rows)
    assert c[-1, -1] == 1 and len(c) == len(rows) < 100
    _assert_bitwise(py, c)
    # a tight bound on a loop that runs: both presets latch where Python does
    rows = _paper_rows(recordings)
    for preset in (1, 2):
        values = {**defaults, "preset": preset, "divergence_bound": 0.05}
        py, c = _replay(lib, face_module, values, rows)
        assert c[-1, -1] == 1 and len(c) < len(rows)  # diverged (and the same message: in _replay)
        _assert_bitwise(py, c)
        native = Native(lib, values)
        for k, row in enumerate(rows[: len(c)]):
            rc, out = native.step(row, k * H)
        assert rc == BLC_DIVERGED
        held = out
        for k in range(3):  # latched: later steps change nothing
            rc, out = native.step(rows[len(c) + k], (len(c) + k) * H)
            assert rc == BLC_DIVERGED and out == held and "controller diverged at t = " in native.reason


def test_state_copy_resumes_exactly(lib, defaults, recordings):
    for preset in (1, 2, 3):
        rows = (_paper_rows(recordings) if preset == 1 else
                _recorded(recordings, ("robust", 0.01), lambda: _record_robust(0.01)) if preset == 2 else
                _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0)))
        values = {**defaults, "preset": preset, "encoder_delay": 1}
        a = Native(lib, values)
        for k in range(200):
            a.step(rows[k], k * H)
        saved = a.save()
        first = [a.step(rows[k], k * H)[1] for k in range(200, 450)]
        a.retune("beta", 0.2)  # the copy holds the tunables too
        a.restore(saved)
        again = [a.step(rows[k], k * H)[1] for k in range(200, 450)]
        assert _bits(first).tolist() == _bits(again).tolist()
        b = Native(lib, values)  # a second instance restored from the bytes continues identically
        assert lib.blc_state_valid(saved, len(saved)) == 1
        b.restore(saved)
        other = [b.step(rows[k], k * H)[1] for k in range(200, 450)]
        assert _bits(first).tolist() == _bits(other).tolist()


def test_state_check_refuses_foreign_or_damaged_bytes(lib, defaults):
    paper = Native(lib, defaults).save()
    robust = Native(lib, {**defaults, "preset": 2, "delay": 4}).save()
    assert lib.blc_state_valid(paper, len(paper)) == 1 and lib.blc_state_valid(robust, len(robust)) == 1
    assert lib.blc_state_valid(paper, len(paper) - 8) == 0  # truncated
    assert lib.blc_state_valid(paper[:len(robust)], len(robust)) == 0
    assert lib.blc_state_valid(bytes(len(paper)), len(paper)) == 0  # zeros: no magic
    assert lib.blc_state_valid(b"\xff" * len(paper), len(paper)) == 0
    refused = Native(lib, {**defaults, "k1_s": 0.0})
    assert lib.blc_state_valid(refused.save(), refused.size) == 0  # a refused init leaves no valid state


# ---------------------------------------------------------------------- refusals
def _python_setup_error(face_module, values):
    return Face(face_module, values).error


PAPER_REFUSALS = [  # changes, C reason, Python reason (where it differs: the Python names its own objects)
    ({"k1_s": 0.0}, "k1_s = 0.0 must be > 0", "scan_mirror.k1 = 0.0 must be > 0"),
    ({"alpha2_I": 2.0}, "alpha2_I = 2.0 must be in [1, 2)", "detector.alpha2 = 2.0 must be in [1, 2)"),
    ({"rho_s": math.inf}, "rho_s = inf must be finite", "scan_mirror.rho = inf must be finite"),
    ({"rdob_q_den_s_0": 0.0}, "rdob_q_den_s_0 must be non-zero (the RDOB filter denominator)", None),
    ({"rdob_ks_den_I_0": 0.0}, "rdob_ks_den_I_0 must be non-zero (the RDOB filter denominator)", None),
    ({"rdob_q_num_I_0": 0.25},
     "rdob_q_num_I_0 = 0.25: Q must be strictly proper (q_num[0] == 0): G contains z^-1",
     "Q must be strictly proper (q_num[0] == 0): G contains z^-1"),
    ({"b0_s": 0.0}, "b0_s must be non-zero", "scan_mirror: b0 must be non-zero"),
    ({"observer": 2, "b0_I": 0.0}, "b0_I must be non-zero: (A/B) is realised as a causal filter",
     "b[0] must be non-zero: (A/B) is realised as a causal filter"),
    ({"observer": 2, "dob_q_den_0": 0.0},
     "dob_q_den_0 must be non-zero (the denominator must start with a non-zero coefficient)",
     "denominator must start with a non-zero coefficient"),
    ({"beta": -1.0}, "beta = -1.0 must be >= 0", None),
    ({"dt": 0.0}, "dt = 0.0 must be > 0", None),
    ({"divergence_bound": 0.0}, "divergence_bound = 0.0 must be > 0", None),
    ({"delay": -1}, "delay = -1 must be in [0, 4096]", None),
    ({"structure": 3}, "structure = 3 must be one of 1 (bilateral), 2 (unilateral)", "(not reachable)"),
]


@pytest.mark.parametrize("changes, reason, py_reason", PAPER_REFUSALS, ids=[str(c[0]) for c in PAPER_REFUSALS])
def test_paper_refusals_name_the_fmu_variable(lib, face_module, defaults, changes, reason, py_reason):
    values = {**defaults, **changes}
    native = Native(lib, values)
    assert native.rc == BLC_REFUSED and native.reason == reason
    if py_reason == "(not reachable)":  # the FMU's declared range refuses it before the model sees it
        return
    assert _python_setup_error(face_module, values) == (py_reason or reason)


def _unstable_but_matching_filters(values, K, tau, dt, den=(1.0, -2.1, 1.1)):
    """Q = z^-1 B / D, KS = A / D: Q = G KS holds whatever D; the default D = (1 - 1.1 z^-1)(1 - z^-1)
    has its poles at 1.1 and 1."""
    from bilateral.control.smith import NominalModel

    a, b = NominalModel(K, tau, dt).ab
    out = dict(values)
    polys = {"q_num": [0.0, *b], "q_den": list(den), "ks_num": list(a), "ks_den": list(den)}
    for poly, coeffs in polys.items():
        for k in range(12):
            out[f"robust_rdob_{poly}_s_{k}"] = coeffs[k] if k < len(coeffs) else 0.0
    return _signed(out)


def test_robust_refusals_are_the_python_refusals(lib, face_module, defaults):
    base = {**defaults, "preset": 2}
    cases = [
        {"robust_K_s": 707.0},  # filters of another model: Q != G KS
        {"robust_tau_I": 0.0035},
        {"robust_horizon": 1},  # with beta = 1
        {"robust_phi": 0.0},
        {"robust_alpha1": 1.5},
        {"robust_mismatch_pole": 1.0},
        {"delay": -2},
        {"robust_rdob_q_den_s_0": 0.0},
        {"robust_rdob_ks_den_I_0": 0.0},
        {"robust_rdob_q_num_I_0": 0.125},
        {"divergence_bound": -1.0},
    ]
    for changes in cases:
        values = {**base, **changes}
        native = Native(lib, values)
        py = _python_setup_error(face_module, values)
        assert py is not None and native.rc == BLC_REFUSED, changes
        assert native.reason == py, changes
    assert Native(lib, {**base, **cases[0]}).reason.startswith(
        "robust preset: robust_K_s = 707.0 but robust_rdob_*_s were designed for robust_K_s = 700.0 "
        "(robust_rdob_design_K_s)")
    # the design parameters changed with K (fingerprint computed again), the coefficients not: Q != G KS
    values = _signed({**base, **cases[0], "robust_rdob_design_K_s": 707.0})
    native, py = Native(lib, values), _python_setup_error(face_module, values)
    assert native.rc == BLC_REFUSED and native.reason == py
    assert "do not belong to the nominal model robust_K_s, robust_tau_s, dt" in native.reason
    assert native.reason.endswith("synthesise them for that model with bilateral design PLANT.toml --preset robust")
    values = _unstable_but_matching_filters(base, base["robust_K_s"], base["robust_tau_s"], base["dt"])
    native, py = Native(lib, values), _python_setup_error(face_module, values)
    assert native.rc == BLC_REFUSED and py and native.reason == py
    assert "robust_rdob_q_den_s_*: the RDOB filter is unstable (pole radius 1.1)" == native.reason
    # the pole radius of the band-designed denominator (order 9, poles near 0.9986) pushed out by r:
    # the C root finder (Aberth) and np.roots (companion eigenvalues) print the same 6 digits
    q_den = [defaults[f"robust_rdob_q_den_s_{k}"] for k in range(10)]
    for r in (1.002, 1.01, 1.3):
        den = [c * r**k for k, c in enumerate(q_den)]
        v = _unstable_but_matching_filters(base, base["robust_K_s"], base["robust_tau_s"], base["dt"], den)
        native, py = Native(lib, v), _python_setup_error(face_module, v)
        assert native.rc == BLC_REFUSED and "unstable" in native.reason and native.reason == py, r
    # the observer off: the filters are not read
    assert Native(lib, {**values, "robust_observer": False}).rc == BLC_OK


def test_bad_retunes_are_refused_like_python_and_change_nothing(lib, face_module, defaults, recordings):
    rows = _paper_rows(recordings)
    cases = {
        1: [("k1_s", -1.0, "k1_s = -1.0 must be > 0", "scan_mirror.k1 = -1.0 must be > 0"),
            ("alpha1_I", 1.0, "alpha1_I = 1.0 must be in (0, 1)", "detector.alpha1 = 1.0 must be in (0, 1)"),
            ("beta", -0.5, "beta = -0.5 must be >= 0", None),
            ("delay", 3, "delay cannot be changed while running", None),
            ("a1_s", -1.6, "a1_s cannot be changed while running", None)],
        2: [("robust_phi", 0.0, "robust_phi = 0.0 must be > 0", None),
            ("beta", -1.0, "beta = -1.0 must be >= 0", None),
            ("robust_K_s", 710.0, "robust_K_s cannot be changed while running", None),
            ("robust_horizon", 1, "robust_horizon cannot be changed while running", None)],
    }
    for preset, table in cases.items():
        values = {**defaults, "preset": preset}
        for name, value, reason, py_reason in table:
            native, face = Native(lib, values), Face(face_module, values)
            for k in range(50):
                native.step(rows[k], k * H)
                face.step(rows[k], k * H)
            before = native.save()
            assert native.retune(name, value) == BLC_REFUSED and native.reason == reason
            assert native.save() == before  # refused: the state is unchanged
            assert face.retune(name, value) == (py_reason or reason)
    # the other preset's parameters: ignored (the face warns), no effect
    native = Native(lib, {**defaults, "preset": 2})
    before = native.save()
    assert native.retune("k1_s", 3.0) == BLC_IGNORED and native.save() == before
    native = Native(lib, defaults)
    assert native.retune("robust_k1", 3.0) == BLC_IGNORED
    # robust: horizon 1 needs beta = 0, so beta > 0 is refused with the rule's reason
    values = {**defaults, "preset": 2, "robust_horizon": 1, "beta": 0.0}
    native, face = Native(lib, values), Face(face_module, values)
    assert native.retune("beta", 0.5) == BLC_REFUSED and native.reason == face.retune("beta", 0.5)


def test_no_mutable_global_state(objects):
    """No globals: every data object of the algorithm is read-only (.rodata / .data.rel.ro), so
    instances are independent and thread-safe."""
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("needs objdump")
    for obj in objects:
        table = subprocess.run([objdump, "-t", str(obj)], capture_output=True, text=True, check=True).stdout
        data = [line.split() for line in table.splitlines() if " O " in line]
        assert all(d[3].startswith((".rodata", ".data.rel.ro")) for d in data), data


def test_every_fmu_parameter_is_retuned_ignored_or_refused_as_the_face_does(lib, face_module, defaults):
    """blc_retune's name tables against the declaration: the other preset's parameters are ignored
    (fmu_src PAPER_ONLY / ROBUST_ONLY), the tunable ones applied, every other one refused."""
    cls = face_module.BilateralController
    names = [v.name for v in cls.variables if v.causality == "parameter"]
    paper_tunable = {"beta", *(f"{g}_{x}" for g in GAINS for x in "sI")}
    from bilateral.control import robust
    from bilateral.fmi.controller.names import robust_name

    robust_tunable = {robust_name(f) for f in ("beta", *robust.TUNABLE_GAINS)}
    for preset, ignored, tunable in ((1, face_module.ROBUST_ONLY + face_module.ADAPTIVE_ONLY, paper_tunable),
                                     (2, face_module.PAPER_ONLY + face_module.ADAPTIVE_ONLY, robust_tunable)):
        native = Native(lib, {**defaults, "preset": preset})
        for name in names:
            rc = native.retune(name, float(defaults[name]))
            want = BLC_IGNORED if name in ignored else BLC_OK if name in tunable else BLC_REFUSED
            assert rc == want, (preset, name, native.reason)
            if want == BLC_REFUSED:
                assert native.reason == f"{name} cannot be changed while running"
        assert native.retune("no_such_parameter", 1.0) == BLC_REFUSED


ADAPTIVE_CASES = {
    "default": {},
    "encoder-delay-1": {"encoder_delay": 1},
    "no-robust-observer": {"robust_observer": False},
    "fast-gate": {"adaptive_gate_tc": 0.01, "adaptive_rho_acquire": 0.8, "adaptive_power_tc": 0.05},
    # the residual gate (A12)-(A13) open on bench-B's printed scan-mirror mismatch (its ratio there ~5e-5)
    "residual-gate": {"adaptive_resid_on": 1e-6, "adaptive_resid_off": 1e-5, "adaptive_resid_tc": 0.02},
    # the event detector (A18)-(A19) raising alarms on the noise itself (2 sigma): its gates' resets exercised
    "event-alarms": {"adaptive_event_threshold": 2.0},
}


@pytest.mark.parametrize("noise", [0.0, 0.01], ids=["clean", "noisy"])
@pytest.mark.parametrize("case", list(ADAPTIVE_CASES))
def test_adaptive_preset_is_bit_for_bit_the_python_controller(lib, face_module, defaults, recordings, case, noise):
    """preset = 3 on the adaptive bench's recorded closed-loop inputs (2 s: the tracker locks and the gate
    opens within it): every output of every sample equal to the pythonfmu face's AdaptiveController."""
    rows = _recorded(recordings, ("adaptive", noise), lambda: _record_adaptive(noise, 2.0))
    py, c = _replay(lib, face_module, {**defaults, "preset": 3, **ADAPTIVE_CASES[case]}, rows)
    assert len(py) == len(rows)
    _assert_bitwise(py, c)


def test_adaptive_gate_opens_on_the_recording(lib, face_module, defaults, recordings):
    """The comparison above exercises the adaptive path, not only its g = 0 fallback (= the robust mode)."""
    rows = _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0))
    face = Face(face_module, {**defaults, "preset": 3})
    for k, row in enumerate(rows.tolist()):
        face.step(row, k * H)
    assert max(r.g for r in face.f.controller.rejection) > 0.5
    adaptive, robust = Native(lib, {**defaults, "preset": 3}), Native(lib, {**defaults, "preset": 2})
    d_hat = OUTPUTS.index("d_hat_s")
    diff = [abs(adaptive.step(r, k * H)[1][d_hat] - robust.step(r, k * H)[1][d_hat]) for k, r in enumerate(rows.tolist())]
    assert max(diff) > 1e-3  # the C adaptive preset is not the robust one on this run


def test_adaptive_residual_gate_opens_in_the_residual_gate_case(lib, face_module, defaults, recordings):
    """The ``residual-gate`` comparison exercises the residual gate's blend (A11, b > 0), not only b = 0, and
    the C edition's outputs then differ from those with the default thresholds (where b stays ~0)."""
    rows = _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0))
    face = Face(face_module, {**defaults, "preset": 3, **ADAPTIVE_CASES["residual-gate"]})
    bs = []
    for k, row in enumerate(rows.tolist()):
        face.step(row, k * H)
        bs.append(max(r.b for r in face.f.controller.rejection))
    assert max(bs) > 0.5
    gated = Native(lib, {**defaults, "preset": 3, **ADAPTIVE_CASES["residual-gate"]})
    plain = Native(lib, {**defaults, "preset": 3})
    d_hat = OUTPUTS.index("d_hat_s")
    diff = [abs(gated.step(r, k * H)[1][d_hat] - plain.step(r, k * H)[1][d_hat]) for k, r in enumerate(rows.tolist())]
    assert max(diff) > 1e-4


def test_adaptive_event_alarms_fire_in_the_event_alarms_case(lib, face_module, defaults, recordings):
    """The ``event-alarms`` comparison exercises the event detector's alarm (A19), not only its silence, and the
    C edition's outputs then differ from those with the default threshold (no alarm after the start)."""
    rows = _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0))
    face = Face(face_module, {**defaults, "preset": 3, **ADAPTIVE_CASES["event-alarms"]})
    alarms = 0
    for k, row in enumerate(rows.tolist()):
        face.step(row, k * H)
        alarms += k >= 500 and any(r.event.alarm for r in face.f.controller.rejection)
    assert alarms > 10
    alarmed = Native(lib, {**defaults, "preset": 3, **ADAPTIVE_CASES["event-alarms"]})
    plain = Native(lib, {**defaults, "preset": 3})
    d_hat = OUTPUTS.index("d_hat_s")
    diff = [abs(alarmed.step(r, k * H)[1][d_hat] - plain.step(r, k * H)[1][d_hat]) for k, r in enumerate(rows.tolist())]
    assert max(diff) > 1e-4


def _record_lines(duration: float = 3.5) -> np.ndarray:
    """3.5 s of load-3lines (three lines on each axis): the line finder promotes its sections (A16) and the
    joint observer (A17) runs from about 2 s."""
    from dataclasses import replace

    from bilateral.sim import bench

    b = replace(bench.BENCHES["load-3lines"], duration=duration)
    return _rows(bench.run("adaptive", b), b.reference)


@pytest.mark.parametrize("case", ["default", "encoder-delay-1", "event-alarms"])
def test_adaptive_several_lines_are_bit_for_bit_the_python_controller(lib, face_module, defaults, recordings, case):
    """The line finder, the sections and the joint observer (A14)-(A17) on three lines per axis: every output of
    every sample equal to the pythonfmu face's, and the run does reach several sections on both axes."""
    extra = {"default": {}, "encoder-delay-1": {"encoder_delay": 1},
             "event-alarms": {"adaptive_event_threshold": 2.0}}[case]
    rows = _recorded(recordings, ("lines",), _record_lines)
    values = {**defaults, "preset": 3, **extra}
    py, c = _replay(lib, face_module, values, rows)
    assert len(py) == len(rows)
    _assert_bitwise(py, c)
    face = Face(face_module, values)
    for k, row in enumerate(rows.tolist()):
        face.step(row, k * H)
    rej = face.f.controller.rejection
    reached = [len(r._active()) for r in rej if r.multi]
    # three sections on both axes; with the encoder delay the recording (made without it) is a mismatched
    # plant: several sections on one axis at least
    assert reached == [3, 3] if case == "default" else reached
    native, one = Native(lib, values), Native(lib, {**values, "adaptive_lines": 1})
    d_hat = OUTPUTS.index("d_hat_s")
    diff = [abs(native.step(r, k * H)[1][d_hat] - one.step(r, k * H)[1][d_hat]) for k, r in enumerate(rows.tolist())]
    assert max(diff) > 1e-3  # several lines are not the one-line mode on this run


def test_adaptive_several_lines_state_copy_resumes_exactly(lib, defaults, recordings):
    rows = _recorded(recordings, ("lines",), _record_lines)
    a = Native(lib, {**defaults, "preset": 3})
    for k in range(1200):
        a.step(rows[k], k * H)
    saved = a.save()
    first = [a.step(rows[k], k * H)[1] for k in range(1200, 1700)]
    b = Native(lib, {**defaults, "preset": 3})
    b.restore(saved)
    again = [b.step(rows[k], k * H)[1] for k in range(1200, 1700)]
    assert _bits(first).tolist() == _bits(again).tolist()


def test_adaptive_retune_and_refusals_are_the_python_ones(lib, face_module, defaults, recordings):
    rows = _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0))[:600]
    changes = {150: {"beta": 0.5, "robust_k1": 8.0}, 300: {"robust_phi": 0.1, "robust_c": 2.0}}
    py, c = _replay(lib, face_module, {**defaults, "preset": 3}, rows, changes)
    _assert_bitwise(py, c)
    native = Native(lib, {**defaults, "preset": 3})
    assert native.retune("adaptive_rho", 0.8) == BLC_REFUSED
    assert native.reason == "adaptive_rho cannot be changed while running"
    assert native.retune("k1_s", 2.0) == BLC_IGNORED
    bad = [{"adaptive_f_max": 300.0}, {"adaptive_rho_acquire": 0.95}, {"adaptive_gate_on": 0.5},
           {"adaptive_resid_on": 0.01}, {"adaptive_resid_high_hz": 300.0}, {"adaptive_resid_max": 1.5},
           {"adaptive_forget": 0.0}, {"adaptive_rdob_q_den_s_0": 0.0}, {"adaptive_rdob_q_num_I_0": 0.1},
           {"adaptive_rdob_ks_num_s_1": defaults["adaptive_rdob_ks_num_s_1"] * 1.01},
           # the several lines' relations (A14)-(A16) and ranges
           {"adaptive_peak_window": 5.0}, {"adaptive_peak_f_low": 39.0}, {"adaptive_peak_f_high": 300.0},
           {"adaptive_peak_window": 2.0, "adaptive_peak_f_high": 200.0}, {"adaptive_lines": 6},
           {"adaptive_peak_rel": 1.0}]
    for change in bad:
        values = {**defaults, "preset": 3, **change}
        face, native = Face(face_module, values), Native(lib, values)
        assert face.error is not None and native.rc == BLC_REFUSED, change
        assert native.reason == face.error, change
    assert Native(lib, {**defaults, "preset": 4}).reason == "preset = 4 must be one of 1 (paper), 2 (robust), 3 (adaptive)"


# ---------------------------------------------------------------------- sanitizers
DRIVER = r"""
/* replay: driver CONFIG.bin INPUTS.csv -> one line of outputs per sample (%.17g); exercises state copy */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bilateral_controller.h"
int main(int argc, char **argv)
{
    blc_Config cfg; blc_Inputs in; blc_Outputs out; char why[1024];
    FILE *f = fopen(argv[1], "rb"); FILE *csv = fopen(argv[2], "r");
    size_t n; void *st, *copy; int k = 0, rc;
    if (argc < 3 || !f || !csv || fread(&cfg, sizeof cfg, 1, f) != 1) return 2;
    fclose(f);
    n = blc_state_size(&cfg); st = malloc(n); copy = malloc(n);
    if (blc_init(st, &cfg, why, sizeof why)) { printf("refused: %s\n", why); return 3; }
    while (fscanf(csv, "%lf,%lf,%lf,%lf,%lf,%lf", &in.yr, &in.yr_next, &in.y_s, &in.y_I, &in.enc_s, &in.enc_I) == 6) {
        if (k == 100) { memcpy(copy, st, n); blc_retune(st, "beta", 0.25, why, sizeof why); memcpy(st, copy, n); }
        rc = blc_step(st, &in, k * 0.002, &out, why, sizeof why);
        printf("%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d\n", rc, out.u_s, out.u_I, out.uf_s,
               out.uf_I, out.d_hat_s, out.d_hat_I, out.y_hat_s, out.y_hat_I, out.s_s, out.s_I, out.status);
        k++;
    }
    fclose(csv); free(st); free(copy);
    return 0;
}
"""


def test_replay_is_clean_under_address_and_undefined_behaviour_sanitizers(lib, defaults, recordings, tmp_path,
                                                                         generated):
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER)
    try:
        exe = _compile(tmp_path / "driver", generated, ("-O0", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                                             "-I", str(SRC)), (driver,))
    except subprocess.CalledProcessError as exc:
        pytest.fail(f"sanitizer build failed: {exc.stderr}")
    paper = _paper_rows(recordings)[:400]
    robust = _recorded(recordings, ("robust", 0.01), lambda: _record_robust(0.01))[:400]
    adaptive = _recorded(recordings, ("adaptive", 0.01), lambda: _record_adaptive(0.01, 2.0))[:600]
    for changes, rows in (({"encoder_delay": 2}, paper),
                          ({"observer": 2, "predictor": 2, "switching": 3, "delay": 4}, paper),
                          ({"observer": 3, "structure": 2, "solve": 2, "switching": 2, "delay": 0}, paper),
                          ({"preset": 2, "encoder_delay": 2}, robust),
                          ({"preset": 2, "robust_observer": False, "robust_mismatch_pole": 0.3}, robust),
                          ({"preset": 3, "encoder_delay": 2}, adaptive)):
        values = {**defaults, **changes}
        (tmp_path / "cfg.bin").write_bytes(bytes(config_from_values(values)))
        (tmp_path / "in.csv").write_text("".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
        run = subprocess.run([str(exe), str(tmp_path / "cfg.bin"), str(tmp_path / "in.csv")], capture_output=True,
                             text=True, timeout=60)
        assert run.returncode == 0 and "runtime error" not in run.stderr and "Sanitizer" not in run.stderr, run.stderr
        got = np.array([[float(x) for x in line.split()[1:]] for line in run.stdout.splitlines()])
        native = Native(lib, values)
        want = np.array([native.step(r, k * H)[1] for k, r in enumerate(rows)])
        assert got.shape == want.shape
        assert _bits(got).tolist() == _bits(want).tolist()


def _probes(param) -> list:
    """Values at and around each declared bound (and the non-finite ones for a Real)."""
    r = param.range
    bounds = [b for b in (r.min, r.max) if b is not None]
    if param.type == "Integer":
        return sorted({int(b) + d for b in bounds for d in (-1, 0, 1)})
    return [math.inf, -math.inf, math.nan,
            *(x for b in bounds for x in (float(b), math.nextafter(b, -math.inf), math.nextafter(b, math.inf)))]


def test_the_c_checks_refuse_what_the_declarations_refuse(lib, defaults):
    """Walked over every declared range the native controller checks (BilateralController_ranges.h, generated
    from bilateral.parameters): a value the declaration refuses is refused with the declaration's words."""
    from bilateral.fmi.controller.declarations import range_groups

    preset_of = {"PAPER": 1, "ROBUST": 2, "ADAPTIVE": 3}
    walked = 0
    for group, rows in range_groups().items():
        preset = preset_of.get(group, 1)  # GAINS_<suffix>: the paper preset's
        for name, shown, param in rows:
            if param.type not in ("Real", "Integer"):
                continue
            for x in _probes(param):
                native = Native(lib, {**defaults, "preset": preset, name: x})
                why = param.reason(x)
                if why:
                    assert native.rc == BLC_REFUSED and native.reason == f"{shown} = {x!r} {why}", (name, x)
                else:  # accepted by the range (a relation or a filter check may still refuse it)
                    assert native.reason != f"{shown} = {x!r} must be {param.range}", (name, x)
                walked += 1
    assert walked > 200
