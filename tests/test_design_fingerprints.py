"""No silent mismatch (issue 27): a controller whose observer coefficients were not designed for its K/tau
(or its nominal model), or whose coefficient blocks come from different designs, is refused at set-up --
in the pythonfmu edition, the native FMI 2.0 and FMI 3.0 editions and the SSP through the master (the
loop FMU: tests/test_loop_fmu.py) -- with a message naming the parameters (docs/designs.md)."""

from __future__ import annotations

import random
import re
import struct
from pathlib import Path

import pytest
from lxml import etree

from bilateral.fmi.controller.fingerprints import blocks_of, check_designs, fingerprint, signed, used_blocks
from bilateral.fmi.controller.from_fmu import robust_from_fmu
from bilateral.fmi.controller.names import ADAPTIVE_TAPS, RDOB_POLYS, ROBUST_TAPS, adaptive_filter_name, robust_filter_name

ROOT = Path(__file__).resolve().parents[1]
H = 0.002
K_CHANGED = ("robust preset: robust_K_s = 350.0 but robust_rdob_*_s were designed for robust_K_s = 700.0 "
             "(robust_rdob_design_K_s): design the observer for this motor (bilateral design) or set robust_K_s back")
SWAPPED = re.compile(r"robust preset: robust_rdob_\*_s and robust_rdob_design_\*_s do not match "
                     r"robust_rdob_fingerprint_s = 796288460 \(they give (\d+)\): the coefficients were edited or come "
                     r"from different designs")


def _ssv(name: str) -> dict:
    """``{controller parameter: value}`` of a shipped set ``ssp/parameters/<name>.ssv``."""
    out = {}
    for p in etree.parse(str(ROOT / "ssp" / "parameters" / f"{name}.ssv")).getroot().iter("{*}Parameter"):
        comp, _, var = p.get("name").partition(".")
        if comp != "controller":
            continue
        v = p[0]
        tag, text = etree.QName(v).localname, v.get("value")
        out[var] = {"Real": float, "Integer": int, "Boolean": lambda t: t == "true"}[tag](text)
    return out


def _defaults(fmu) -> dict:
    import fmpy

    out = {}
    for v in fmpy.read_model_description(str(fmu)).modelVariables:
        if v.causality == "parameter":
            out[v.name] = (v.start == "true") if v.type == "Boolean" else (
                int(v.start) if v.type in ("Integer", "Enumeration") else float(v.start))
    return out


def _swapped(values: dict) -> dict:
    """The robust preset with the scan mirror's robust_rdob_* block replaced by the adaptive preset's Q_n
    (another design for the same motor: it passes Q = G KS, so only the fingerprint can tell)."""
    out = dict(values, preset=2)
    for poly in RDOB_POLYS:
        for k in range(ROBUST_TAPS):
            out[robust_filter_name(poly, 0, k)] = (values[adaptive_filter_name(poly, 0, k)]
                                                      if k < ADAPTIVE_TAPS else 0.0)
    return out


@pytest.fixture(scope="module")
def defaults(built_fmus) -> dict:
    return _defaults(built_fmus / "BilateralController.fmu")


# -- the definition ----------------------------------------------------------------------------------
def test_every_shipped_set_and_the_defaults_carry_their_designs(defaults):
    """Every committed set (and the FMU defaults, in each preset) passes the design checks; the same set with
    its observer on another motor does not."""
    from bilateral import project

    for preset in (1, 2, 3):
        check_designs({**defaults, "preset": preset})
    for name in project.PARAMETER_SETS:
        values = {**defaults, **_ssv(name)}
        assert used_blocks(values), name  # every shipped set runs an observer of a design
        check_designs(values)
        runtime = used_blocks(values)[0].inputs[0][0]
        bad = dict(values, **{runtime: values[runtime] * 1.5})
        with pytest.raises(ValueError, match=f"{re.escape(runtime)} = .* but .* were designed for"):
            (check_designs if values["preset"] == 1 else robust_from_fmu)(bad)


def test_the_fingerprint_covers_the_design_and_the_coefficients_and_nothing_else(defaults):
    b = blocks_of("robust", 0)[0]
    fp = fingerprint(defaults, b)
    assert fp == defaults[b.fingerprint] and 0 <= fp < 2**31
    for name in (b.coefficients[3], b.inputs[0][1]):  # one coefficient, one design parameter: one bit
        bits = struct.unpack("<q", struct.pack("<d", defaults[name]))[0] ^ 1
        assert fingerprint({**defaults, name: struct.unpack("<d", struct.pack("<q", bits))[0]}, b) != fp
    # what a user changes without redesign is outside it: gains, the reference, beta, the run-time K
    assert fingerprint({**defaults, "robust_k1": 9.0, "beta": 0.3, "robust_K_s": 1.0}, b) == fp
    assert not set(b.hashed) & {"robust_k1", "beta", "robust_phi", "robust_K_s", "dt"}


# -- every edition -----------------------------------------------------------------------------------
def _fmi2(fmu, values) -> str:
    """The error messages of an FMI 2.0 instance set to ``values`` up to its first step."""
    from fmu_host import Instance

    with Instance(fmu) as m:
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        m.set(**{k: v for k, v in values.items() if m.vars[k].variability != "constant"})
        try:
            m.fmu.exitInitializationMode()
            status = 0
        except Exception as exc:  # fmpy raises on fmi2Error
            status = getattr(exc, "status", 3)
        if status == 0:
            status = m.step(H)
        return status, "\n".join(t for s, c, t in m.messages if s >= 3)


def _fmi3(fmu, values, tmp_path) -> tuple:
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    messages = []
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / "fmi3")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    slave.instantiate(logMessage=lambda env, status, cat, msg: messages.append((status, msg.decode())))
    slave.enterInitializationMode(startTime=0.0)
    by_name = {v.name: v for v in md.modelVariables}
    for name, value in values.items():
        v = by_name[name]
        setter = {"Float64": slave.setFloat64, "Int32": slave.setInt32, "Boolean": slave.setBoolean,
                  "Enumeration": slave.setInt64}[v.type]
        setter([v.valueReference], [value])
    try:
        slave.exitInitializationMode()
        status = 0
    except Exception as exc:
        status = getattr(exc, "status", 3)
    slave.freeInstance()
    return status, "\n".join(m for s, m in messages if s >= 3)


@pytest.mark.parametrize("edition", ["pythonfmu", "native", "fmi3"])
def test_each_edition_refuses_another_motor_and_a_block_of_another_design(built_fmus, defaults, edition, tmp_path):
    fmu = {"pythonfmu": built_fmus / "BilateralController.fmu", "native": built_fmus / "native" /
           "BilateralController.fmu", "fmi3": built_fmus / "fmi3" / "BilateralController.fmu"}[edition]
    paper_swap = {**defaults, **{k: v for k, v in _ssv("gamma-1.065").items() if re.fullmatch(r"rdob_\w+_s_\d+", k)}}
    cases = [({"preset": 2, "robust_K_s": 350.0}, K_CHANGED),
             (_swapped(defaults), SWAPPED),
             ({**defaults, "preset": 3, "robust_tau_I": 0.005},
              "robust preset: robust_tau_I = 0.005 but robust_rdob_*_I were designed for robust_tau_I = 0.0034282"),
             ({"a1_s": -1.6}, "paper preset: a1_s = -1.6 but rdob_*_s were designed for a1_s = -1.607 "
                              "(rdob_design_a1_s)"),
             (paper_swap, "paper preset: rdob_*_s and rdob_design_*_s do not match rdob_fingerprint_s = ")]
    for values, reason in cases:
        if edition == "fmi3":
            status, text = _fmi3(fmu, values, tmp_path)
        else:
            status, text = _fmi2(fmu, values)
        # fmi2Error / fmi3Error; pythonfmu cannot return fmi2Error (docs/fmi.md): it logs the reason at
        # exitInitializationMode and refuses the first doStep (fmi2Discard)
        assert status == (2 if edition == "pythonfmu" else 3), (edition, values.get("preset"), text)
        assert text.startswith("exitInitializationMode: model setup refused the parameters: "
                               if edition == "pythonfmu" else ""), text
        found = reason.search(text) if isinstance(reason, re.Pattern) else reason in text
        assert found, (edition, text)
    # the shipped robust set itself initialises (the other sets: the SSP tests run them in every edition)
    status, text = (_fmi3(fmu, {**defaults, **_ssv("robust-bilateral")}, tmp_path) if edition == "fmi3"
                    else _fmi2(fmu, {**defaults, **_ssv("robust-bilateral")}))
    assert status == 0, text


def _random_design(rng, values, block) -> dict:
    """Random filters that pass every check but the fingerprint: Q = z^-1 B N / D, KS = A N / D on the
    block's nominal model (Q = G KS for any N, D), D stable, N random, the unused taps 0.0 or -0.0."""
    import numpy as np

    from bilateral.control.smith import NominalModel

    K, tau = (values[r] for r, _ in block.inputs[:2]) if block.preset != "paper" else (700.0, 0.004)
    a, b = NominalModel(K, tau, values["dt"]).ab
    taps = len(block.coefficients) // 4
    n = [1.0, rng.uniform(-1, 1) * 10 ** rng.randint(-6, 2), rng.uniform(-1, 1)]
    d = np.poly([rng.uniform(-0.9, 0.9) for _ in range(taps - 2)])
    polys = {"q_num": np.convolve([0.0, *b], n), "q_den": d, "ks_num": np.convolve(a, n), "ks_den": d}
    out = {}
    for poly, c in polys.items():
        for k in range(taps):
            out[f"{block.prefix}{poly}_{block.block[-1]}_{k}"] = float(c[k]) if k < len(c) else rng.choice((0.0, -0.0))
    assert set(out) == set(block.coefficients)
    return out


def test_both_editions_compute_the_same_fingerprint(built_fmus, defaults):
    """Random filter coefficients (random bits, signed zeros in the unused taps) in a block of each preset,
    its fingerprint off by one: the native edition's refusal gives the fingerprint Python computes, in the
    pythonfmu edition's words."""
    rng = random.Random(27)
    fmu, py = built_fmus / "native" / "BilateralController.fmu", built_fmus / "BilateralController.fmu"
    for preset, block in ((1, blocks_of("paper", 1)[0]), (2, blocks_of("robust", 0)[0]),
                          (3, blocks_of("adaptive", 1)[0])):
        for _ in range(3):
            values = signed({**defaults, "preset": preset, **_random_design(rng, defaults, block)})
            want = fingerprint(values, block)
            values[block.fingerprint] = (want + 1) % 2**31
            status, text = _fmi2(fmu, values)
            got = re.search(rf"{block.fingerprint} = {values[block.fingerprint]} \(they give (\d+)\)", text)
            assert status == 3 and got, text
            assert int(got.group(1)) == want, block.fingerprint
            reason = re.compile(r"\w+ preset: .*?\(bilateral design writes it\)")
            assert reason.findall(_fmi2(py, values)[1])[0] == reason.findall(text)[0]


def test_the_ssp_refuses_a_set_with_another_motor(built_fmus, tmp_path):
    """The master on dist/bilateral.ssp and dist/bilateral-native.ssp: the robust set with the controller's
    robust_K_s changed stops at initialization with the controller's reason."""
    from bilateral.cosim import load_system, simulate_system

    for archive in ("bilateral.ssp", "bilateral-native.ssp"):
        with load_system(built_fmus / archive, parameter_set="robust-bilateral",
                         overrides={"controller.robust_K_s": 350.0}) as s:
            with pytest.raises(Exception) as exc:
                simulate_system(s, stop=0.01, logging_on=True)
        assert "robust_K_s = 350.0 but robust_rdob_*_s were designed for robust_K_s = 700.0" in str(exc.value), (
            archive, str(exc.value))
