"""The plant algorithms in C (native/models/plants/) against the Python edition, before any FMI layer:
compiled into a shared library here and driven with ctypes.

- MotorPlant (both models, nonlinear torques, both noises), TransportDelay and SignalSource equal the
  pure-Python closed loop's recorded signals and the pythonfmu FMUs bit for bit;
- refusals give the Python edition's reasons (u = 1e308, out-of-range parameters, a fractional delay);
- a copy of the state block resumes exactly;
- a C driver replays every model under AddressSanitizer + UBSan.
"""

from __future__ import annotations

import ctypes as C
import math
import random
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from bilateral.plants.delay import TransportDelay, delay_samples
from bilateral.plants.motor import MotorPlant
from bilateral.plants.noise import GaussianNoise
from bilateral.plants.signals import KINDS, Signal
from bilateral.sim import bench as B

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "native" / "models" / "plants"
SOURCES = sorted(PLANTS.glob("*.c"))
FLAGS = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic"]  # as the FMU build
H = 0.002
D = C.c_double


class MotorConfig(C.Structure):
    _fields_ = [("K", D), ("tau", D), ("model", C.c_int), ("a1", D), ("a2", D), ("b0", D), ("b1", D), ("dt", D),
                ("coulomb", D), ("imbalance", D), ("max_substep", D), ("theta0", D), ("omega0", D),
                ("enc_noise_std", D), ("enc_noise_seed", C.c_int64), ("meas_noise_std", D),
                ("meas_noise_seed", C.c_int64)]


class MotorInputs(C.Structure):
    _fields_ = [("u", D), ("d", D)]


class MotorOutputs(C.Structure):
    _fields_ = [("theta", D), ("omega", D), ("theta_enc", D), ("theta_meas", D)]


class DelayConfig(C.Structure):
    _fields_ = [("D", D), ("h", D), ("initial", D)]


class DelayOutputs(C.Structure):
    _fields_ = [("out", D), ("y", D)]


class SourceConfig(C.Structure):
    _fields_ = [("kind", C.c_int), ("amplitude", D), ("frequency", D), ("phase", D), ("offset", D),
                ("start_time", D), ("preview_h", D)]


class SourceOutputs(C.Structure):
    _fields_ = [("y", D), ("y_next", D)]


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    return cc


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """The generated headers the algorithms include (``<Model>_ranges.h``), as the build writes them."""
    from bilateral.build import models

    return models.write_ranges_headers(tmp_path_factory.mktemp("generated"))


@pytest.fixture(scope="module")
def lib(tmp_path_factory, generated):
    so = tmp_path_factory.mktemp("plants") / "libplants.so"
    subprocess.run([_cc(), *FLAGS, "-O2", "-shared", "-fPIC", "-I", str(PLANTS), "-I", str(generated), *map(str, SOURCES), "-o", str(so),
                    "-lm"], check=True)
    L = C.CDLL(str(so))
    P, S = C.c_void_p, C.c_size_t
    sig = {
        "blm_state_size": (S, [C.POINTER(MotorConfig)]),
        "blm_init": (C.c_int, [P, C.POINTER(MotorConfig), C.c_char_p, S]),
        "blm_step": (C.c_int, [P, C.POINTER(MotorInputs), D, C.POINTER(MotorOutputs), C.c_char_p, S]),
        "blm_outputs": (None, [P, C.POINTER(MotorOutputs)]),
        "blm_time": (D, [P]),
        "bld_samples": (C.c_int, [D, D, C.POINTER(C.c_long), C.c_char_p, S]),
        "bld_check_fmu": (C.c_int, [D, D, C.c_char_p, S]),
        "bld_state_size": (S, [C.POINTER(DelayConfig)]),
        "bld_init": (C.c_int, [P, C.POINTER(DelayConfig), C.c_char_p, S]),
        "bld_step": (C.c_int, [P, C.POINTER(D), C.POINTER(DelayOutputs), C.c_char_p, S]),
        "bld_peek": (D, [P]),
        "bld_n": (C.c_long, [P]),
        "bls_validate": (C.c_int, [C.POINTER(SourceConfig), C.c_char_p, S]),
        "bls_value": (D, [C.POINTER(SourceConfig), D]),
        "bls_state_size": (S, [C.POINTER(SourceConfig)]),
        "bls_init": (C.c_int, [P, C.POINTER(SourceConfig), D, C.c_char_p, S]),
        "bls_step": (C.c_int, [P, D, D, C.POINTER(SourceOutputs), C.c_char_p, S]),
        "bls_retune": (C.c_int, [P, C.c_int, D, C.c_char_p, S]),
        "bls_outputs": (None, [P, C.POINTER(SourceOutputs)]),
        "bl_repr": (C.c_char_p, [C.c_char_p, S, D]),
    }
    for name, (res, args) in sig.items():
        f = getattr(L, name)
        f.restype, f.argtypes = res, args
    return L


# ------------------------------------------------------------------ C drivers
class CMotor:
    def __init__(self, lib, **cfg):
        self.lib, self.cfg = lib, MotorConfig(**cfg)
        self.state = C.create_string_buffer(lib.blm_state_size(C.byref(self.cfg)))
        self.why = C.create_string_buffer(256)
        self.rc = lib.blm_init(self.state, C.byref(self.cfg), self.why, 256)

    def outputs(self):
        o = MotorOutputs()
        self.lib.blm_outputs(self.state, C.byref(o))
        return o.theta, o.omega, o.theta_enc, o.theta_meas

    def step(self, u, d, h=H):
        o = MotorOutputs()
        return self.lib.blm_step(self.state, C.byref(MotorInputs(u, d)), h, C.byref(o), self.why, 256)


class CDelay:
    def __init__(self, lib, D_, h=H, initial=0.0):
        self.lib, self.cfg = lib, DelayConfig(D_, h, initial)
        self.state = C.create_string_buffer(max(1, lib.bld_state_size(C.byref(self.cfg))))
        self.why = C.create_string_buffer(256)
        self.rc = lib.bld_init(self.state, C.byref(self.cfg), self.why, 256)

    def step(self, u):
        o = DelayOutputs()
        assert self.lib.bld_step(self.state, C.byref(D(u)), C.byref(o), self.why, 256) == 0
        return o.out, o.y


class CSource:
    def __init__(self, lib, t_start=0.0, preview_h=H, **sig):
        self.lib = lib
        self.cfg = SourceConfig(kind=KINDS.index(sig.pop("kind", "constant")) + 1, preview_h=preview_h, **sig)
        self.state = C.create_string_buffer(lib.bls_state_size(C.byref(self.cfg)))
        self.why = C.create_string_buffer(256)
        self.rc = lib.bls_init(self.state, C.byref(self.cfg), t_start, self.why, 256)

    def outputs(self):
        o = SourceOutputs()
        self.lib.bls_outputs(self.state, C.byref(o))
        return o.y, o.y_next

    def step(self, t, h):
        o = SourceOutputs()
        assert self.lib.bls_step(self.state, t, h, C.byref(o), self.why, 256) == 0
        return o.y, o.y_next


def motor_config(plant: MotorPlant, enc=(0.0, 1), meas=(0.0, 2)) -> dict:
    model = 1 if plant.model == "continuous" else 2
    return dict(K=plant.K, tau=plant.tau, model=model, a1=plant.a[1], a2=plant.a[2], b0=plant.b[0], b1=plant.b[1],
                dt=plant.dt, coulomb=plant.coulomb, imbalance=plant.imbalance, max_substep=plant.max_substep,
                theta0=plant.theta, omega0=plant.omega, enc_noise_std=enc[0], enc_noise_seed=enc[1],
                meas_noise_std=meas[0], meas_noise_seed=meas[1])


# ------------------------------------------------------- recorded closed loop
@pytest.fixture(scope="module", params=["printed", "continuous"])
def recorded(request):
    """1 s of bench-B (sine reference, the paper's disturbances and noise) under the robust preset
    (the paper's literal design diverges with noise), pure-Python loop of bilateral.sim."""
    bench = replace(B.BENCHES["bench-B"], plant=request.param, duration=1.0, seed=3)
    return bench, B.run("robust", bench)


def test_plants_replay_the_python_closed_loop_bit_for_bit(lib, recorded):
    """Motor (noise on both measurements), delay and sources reproduce every plant-side signal of the
    pure-Python closed loop exactly, from its recorded controls."""
    bench, tr = recorded
    assert not tr.diverged and tr.n == 500 and bench.noise == 0.01
    for i, ax in enumerate(B.make_setups(bench)):
        assert (ax.meas_noise.seed, ax.enc_noise.seed) == (3000 + 10 * i + 1, 3000 + 10 * i + 2)
        m = CMotor(lib, **motor_config(ax.plant, enc=(ax.enc_noise.std, ax.enc_noise.seed),
                                       meas=(ax.meas_noise.std, ax.meas_noise.seed)))
        delay = CDelay(lib, bench.delay * bench.dt, bench.dt)
        dsig = ax.disturbance
        src = CSource(lib, kind=dsig.kind, amplitude=dsig.amplitude, frequency=dsig.frequency)
        assert m.rc == delay.rc == src.rc == 0
        for k in range(tr.n):
            theta, _, enc, meas = m.outputs()
            assert theta == tr.theta[k, i] and enc == tr.enc[k, i], (i, k)
            assert delay.step(meas)[0] == tr.y_meas[k, i], (i, k)
            assert src.outputs()[0] == tr.d[k, i], (i, k)
            assert m.step(tr.u[k, i], tr.d[k, i], bench.dt) == 0, m.why.value
            src.step(k * bench.dt, bench.dt)
    r = bench.reference
    ref = CSource(lib, kind=r.kind, amplitude=r.amplitude, frequency=r.frequency)
    for k in range(tr.n):
        y, y_next = ref.outputs()
        assert y == tr.yr[k] and y_next == r.value((k + 1) * bench.dt)
        ref.step(k * bench.dt, bench.dt)


CASES = {
    "printed": dict(model="printed-discrete", a=(1.0, -1.607, 0.6065), b=(0.2983, 0.2526)),
    "zoh": dict(model="continuous"),
    "nonlinear": dict(model="continuous", coulomb=0.5, imbalance=0.3, theta0=0.2, omega0=-1.0),
    "coulomb-coarse": dict(model="continuous", coulomb=2.0, max_substep=7e-4),
}


@pytest.mark.parametrize("case,h", [(c, h) for c in CASES for h in (H, 0.0007, 0.011)
                                    if h == H or CASES[c]["model"] == "continuous"])  # printed: its dt only
def test_motor_equals_python_motor_and_face_rule(lib, case, h):
    kw = CASES[case]
    py = MotorPlant(**kw)
    enc, meas = GaussianNoise(0.001, 11), GaussianNoise(0.01, 12)
    c = CMotor(lib, **motor_config(py, enc=(0.001, 11), meas=(0.01, 12)))
    assert c.rc == 0, c.why.value

    def py_outputs():  # the MotorPlant face's rule: encoder first, then the measurement
        th = py.theta
        return th, py.omega, th + enc.sample(), th + meas.sample()

    rng = random.Random(case)
    assert c.outputs() == py_outputs()
    for k in range(400):
        u, d = rng.gauss(0.0, 0.5), 0.1 * math.sin(5 * math.pi * k * h)
        py.step(u, d, h)
        assert c.step(u, d, h) == 0, c.why.value
        assert c.outputs() == py_outputs(), (case, k)
    assert lib.blm_time(c.state) == py.t


@pytest.fixture(scope="module")
def plant_fmus(tmp_path_factory):
    sys.path.insert(0, str(ROOT))
    from bilateral.build import python_edition

    out = tmp_path_factory.mktemp("dist")
    fmus = [python_edition.build_one(s, out, verbose=False) for s in python_edition.FMUS if s.script.startswith("plants/")]
    return {Path(f).stem: Path(f) for f in fmus}


def test_motor_equals_the_pythonfmu_fmu(lib, plant_fmus):
    from fmu_host import Instance

    params = dict(coulomb=0.4, imbalance=0.2, enc_noise_std=0.002, enc_noise_seed=21, meas_noise_std=0.01,
                  meas_noise_seed=22, theta0=0.1)
    c = CMotor(lib, **motor_config(MotorPlant(coulomb=0.4, imbalance=0.2, theta0=0.1), enc=(0.002, 21),
                                   meas=(0.01, 22)))
    names = ("theta", "omega", "theta_enc", "theta_meas")
    rng = random.Random(4)
    with Instance(plant_fmus["MotorPlant"]) as m:
        m.initialize(**params)
        assert tuple(m.get(*names)) == c.outputs()
        for _ in range(300):
            u, d = rng.gauss(0, 1), rng.gauss(0, 0.1)
            m.set(u=u, d=d)
            assert m.step(H) == 0 and c.step(u, d) == 0
            assert tuple(m.get(*names)) == c.outputs()
        # an overflowing input: both refuse, naming the variables, with the same reason
        m.set(u=1e308)
        before = bytes(c.state)
        assert m.step(H) == 2 and c.step(1e308, d) == 1
        reason = c.why.value.decode()
        assert reason.startswith("the motor state would not be finite (theta = ") and "u = 1e+308" in reason
        assert any(reason in t for s, _, t in m.messages if s == 3), (reason, m.text())
        assert bytes(c.state) == before  # nothing lost, nothing drawn


def test_delay_and_source_equal_the_pythonfmu_fmus(lib, plant_fmus):
    from fmu_host import Instance

    rng = random.Random(8)
    with Instance(plant_fmus["TransportDelay"]) as m:
        m.initialize(D=0.014, initial=0.25)
        c = CDelay(lib, 0.014, H, 0.25)
        assert c.rc == 0 and m.get("y") == [0.25]
        for _ in range(40):
            u = rng.uniform(-1, 1)
            m.set(u=u)
            assert m.step(H) == 0
            assert m.get("y") == [c.step(u)[1]]
    sig = dict(kind=3, amplitude=0.5, frequency=1.5, phase=0.3, offset=0.1, start_time=0.013)
    c = CSource(lib, t_start=0.5, kind="sine", **{k: v for k, v in sig.items() if k != "kind"})
    with Instance(plant_fmus["SignalSource"]) as m:
        m.fmu.setupExperiment(startTime=0.5)  # (initialize() has its own start_time argument)
        m.fmu.enterInitializationMode()
        m.set(**sig)
        m.fmu.exitInitializationMode()
        m.time = 0.5
        assert tuple(m.get("y", "y_next")) == c.outputs()
        for k, h in enumerate([H] * 7 + [0.001] * 5 + [0.003] * 6):
            if k == 9:  # a tunable change between steps, then the kind
                m.set(amplitude=2.0)
                assert lib.bls_retune(c.state, 1, 2.0, c.why, 256) == 0
            if k == 14:
                m.set(kind=4)
                assert lib.bls_retune(c.state, 0, 4.0, c.why, 256) == 0
            t = m.time
            assert m.step(h) == 0
            assert tuple(m.get("y", "y_next")) == c.step(t, h), k


@pytest.mark.parametrize("D_,h", [(0.003, 0.002), (0.0, 0.002), (0.02, 0.002), (-1.0, 0.002), (0.02, 0.0),
                                  (math.nan, 0.002), (0.02, math.inf), (1.0, 1.0 / 3.0), (0.005, 0.001)])
def test_delay_samples_same_rule_and_reason(lib, D_, h):
    n, why = C.c_long(-1), C.create_string_buffer(256)
    try:
        expected = delay_samples(D_, h)
    except ValueError as exc:
        assert lib.bld_samples(D_, h, C.byref(n), why, 256) == 1
        assert why.value.decode() == str(exc)
    else:
        assert lib.bld_samples(D_, h, C.byref(n), why, 256) == 0 and n.value == expected


@pytest.mark.parametrize("n", [0, 1, 3, 10])
def test_delay_fifo_equals_python(lib, n):
    py, c = TransportDelay(n * H, H, -0.5), CDelay(lib, n * H, H, -0.5)
    assert c.rc == 0 and lib.bld_n(c.state) == n
    rng = random.Random(n)
    for _ in range(50):
        u = rng.gauss(0, 1)
        out, y = c.step(u)
        assert out == py.step(u)
        assert y == py.peek() or (n == 0 and math.isnan(y) and math.isnan(py.peek()))


def test_delay_fmu_rule_reasons_are_the_pythonfmu_reasons(lib, plant_fmus):
    from fmu_host import Instance

    why = C.create_string_buffer(512)
    for D_ in (0.0, 0.005):
        with Instance(plant_fmus["TransportDelay"]) as m:
            m.initialize(D=D_)
            assert m.step(H) == 2
            assert lib.bld_check_fmu(D_, H, why, 512) == 1
            if D_ == 0.0:  # refused where it is set: the declaration says D > 0 (bilateral.parameters.delay)
                assert any("D = 0.0 refused: must be > 0.0" in t for s, _, t in m.messages if s == 3), m.text()
            else:
                assert any(why.value.decode() in t for s, _, t in m.messages if s == 3), (why.value, m.text())
    assert lib.bld_check_fmu(0.02, H, why, 512) == 0 and lib.bld_check_fmu(0.02, 0.0, why, 512) == 0


@pytest.mark.parametrize("kind", KINDS)
def test_signal_value_equals_python(lib, kind):
    rng = random.Random(kind)
    for _ in range(30):
        s = Signal(kind, rng.uniform(-2, 2), rng.uniform(0, 20), rng.uniform(-3, 3), rng.uniform(-1, 1),
                   rng.choice([0.0, 0.1, rng.uniform(0, 1)]))
        cfg = SourceConfig(KINDS.index(kind) + 1, s.amplitude, s.frequency, s.phase, s.offset, s.start_time, H)
        for t in [s.start_time - 1e-12, s.start_time - 2e-12, s.start_time] + [rng.uniform(-1, 5) for _ in range(20)]:
            assert lib.bls_value(C.byref(cfg), t) == s.value(t)


def test_refusals_give_the_python_reasons(lib):
    def motor_reason(**kw):
        try:
            MotorPlant(**kw)
        except ValueError as exc:
            return str(exc)

    base = motor_config(MotorPlant())
    for kw in (dict(K=0.0), dict(K=-700.0), dict(tau=-1e-3), dict(dt=math.inf), dict(coulomb=-0.5),
               dict(imbalance=math.nan), dict(max_substep=0.0)):
        c = CMotor(lib, **{**base, **kw})
        assert c.rc == 1 and c.why.value.decode() == motor_reason(**kw), kw
    for kw, name in ((dict(enc_noise_std=-1.0), "std"), (dict(meas_noise_std=math.inf), "std"),
                     (dict(meas_noise_seed=-3), "seed")):
        c = CMotor(lib, **{**base, **kw})
        value = next(iter(kw.values()))
        with pytest.raises(ValueError) as exc:
            GaussianNoise(value, 1) if name == "std" else GaussianNoise(0.01, value)
        assert c.rc == 1 and c.why.value.decode() == str(exc.value), kw
    assert CMotor(lib, **{**base, "model": 3}).rc == 1
    # the printed model at another step
    py, c = MotorPlant(model="printed-discrete"), CMotor(lib, **{**base, "model": 2})
    with pytest.raises(ValueError) as exc:
        py.step(0.0, 0.0, 0.001)
    assert c.step(0.0, 0.0, 0.001) == 1 and c.why.value.decode() == str(exc.value)
    # u = 1e308 through the Python face's checked step: the same words, the state kept
    py, c = MotorPlant(), CMotor(lib, **base)
    saved = py.get_state()
    with pytest.raises(ValueError) as exc:
        py.step_checked(1e308, 0.0, H)
    assert py.get_state() == saved
    assert c.step(1e308, 0.0) == 1 and c.why.value.decode() == str(exc.value)
    assert "theta = " in str(exc.value) and "u = 1e+308" in str(exc.value)
    # signals
    why = C.create_string_buffer(256)
    for bad in (dict(amplitude=math.inf), dict(frequency=-1.0), dict(start_time=math.nan)):
        cfg = SourceConfig(**{**dict(kind=3, preview_h=H), **bad})
        with pytest.raises(ValueError) as exc:
            Signal("sine", **bad)
        assert lib.bls_validate(C.byref(cfg), why, 256) == 1 and why.value.decode() == str(exc.value)
    src = CSource(lib, kind="sine", amplitude=1.0, frequency=2.0)
    before = bytes(src.state)
    assert lib.bls_retune(src.state, 2, -1.0, why, 256) == 1 and why.value == b"signal frequency = -1.0 must be >= 0"
    assert lib.bls_retune(src.state, 0, 5.0, why, 256) == 1 and b"got 5.0" in why.value
    assert bytes(src.state) == before


def test_state_block_copy_resumes_exactly(lib):
    cfg = motor_config(MotorPlant(coulomb=0.3, imbalance=0.1), enc=(0.001, 5), meas=(0.01, 6))
    a, b = CMotor(lib, **cfg), CMotor(lib, **cfg)
    rng = random.Random(1)
    inputs = [(rng.gauss(0, 1), rng.gauss(0, 0.1)) for _ in range(120)]
    for u, d in inputs[:51]:  # odd: a polar pair is half used
        a.step(u, d)
    C.memmove(b.state, bytes(a.state), len(a.state))
    for u, d in inputs[51:]:
        a.step(u, d)
        b.step(u, d)
        assert a.outputs() == b.outputs()
    assert bytes(a.state) == bytes(b.state)
    d1, d2 = CDelay(lib, 0.01), CDelay(lib, 0.01)
    for k in range(7):
        d1.step(k)
    C.memmove(d2.state, bytes(d1.state), len(d1.state))
    assert [d1.step(x) for x in range(20)] == [d2.step(x) for x in range(20)]
    s1 = CSource(lib, kind="ramp", amplitude=1.0)
    s2 = CSource(lib, kind="step")
    for k in range(5):
        s1.step(k * H, H)
    C.memmove(s2.state, bytes(s1.state), len(s1.state))
    assert [s1.step((5 + k) * H, H) for k in range(5)] == [s2.step((5 + k) * H, H) for k in range(5)]


def test_repr_is_pythons(lib):
    rng = random.Random(3)
    xs = [0.0, -0.0, 0.002, 0.1, 1e16, 1e15, 9999999999999998.0, 12345678901234568.0, 1e-4, 1e-5, 1.5e-05,
          123.0, 5e-324, 1.7976931348623157e308, 1e308, 1 / 3, -2.5, math.inf, -math.inf, math.nan, 1e22, 0.5]
    xs += [rng.uniform(-1e3, 1e3) for _ in range(300)]
    xs += [math.ldexp(rng.random(), rng.randint(-1070, 1020)) for _ in range(300)]
    buf = C.create_string_buffer(64)
    for x in xs:
        assert lib.bl_repr(buf, 64, x).decode() == repr(x), x


SAN_DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include "motor_plant.h"
#include "transport_delay.h"
#include "signal_source.h"
#include "bl_repr.h"
int main(void) {
    char why[256], r[BL_REPR_LEN];
    int model, k, fails = 0;
    for (model = 1; model <= 2; ++model) {
        blm_Config c = {700.0, 0.004, 1, -1.607, 0.6065, 0.2983, 0.2526, 0.002, 0.5, 0.3, 2.5e-4,
                        0.0, 0.0, 0.001, 1, 0.01, 2};
        blm_Inputs in = {0.0, 0.0};
        blm_Outputs o;
        void *s, *copy;
        c.model = model;
        s = malloc(blm_state_size(&c));
        copy = malloc(blm_state_size(&c));
        fails += blm_init(s, &c, why, sizeof why) != 0;
        for (k = 0; k < 200; ++k) {
            in.u = 0.01 * (k % 17) - 0.08;
            fails += blm_step(s, &in, 0.002, &o, why, sizeof why) != 0;
        }
        memcpy(copy, s, blm_state_size(&c));
        in.u = 1e308;
        fails += blm_step(s, &in, 0.002, &o, why, sizeof why) != 1;
        fails += memcmp(copy, s, blm_state_size(&c)) != 0;
        printf("%d %a %s\n", model, o.theta_meas, why);
        free(s);
        free(copy);
    }
    {
        bld_Config c = {0.02, 0.002, 0.5};
        bld_Inputs in;
        bld_Outputs o;
        void *s = malloc(bld_state_size(&c));
        fails += bld_init(s, &c, why, sizeof why) != 0;
        for (k = 0; k < 25; ++k) {
            in.u = k;
            bld_step(s, &in, &o, why, sizeof why);
        }
        printf("%a %a\n", o.out, o.y);
        fails += bld_check_fmu(0.005, 0.002, why, 16) != 1; /* a truncated reason */
        free(s);
    }
    {
        bls_Config c = {3, 0.5, 1.0, 0.0, 0.0, 0.1, 0.002};
        bls_Outputs o;
        void *s = malloc(bls_state_size(&c));
        fails += bls_init(s, &c, 0.0, why, sizeof why) != 0;
        for (k = 0; k < 30; ++k)
            bls_step(s, k * 0.002, 0.002, &o, why, sizeof why);
        fails += bls_retune(s, BLS_KIND, 9.0, why, sizeof why) != 1;
        printf("%a %a %s\n", o.y, o.y_next, bl_repr(r, sizeof r, o.y));
        free(s);
    }
    return fails;
}
"""


def test_sanitizers_replay_every_model(tmp_path, generated):
    src = tmp_path / "driver.c"
    src.write_text(SAN_DRIVER)
    exe = tmp_path / "driver"
    subprocess.run([_cc(), *FLAGS, "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                    "-I", str(PLANTS), "-I", str(generated), str(src), *map(str, SOURCES), "-o", str(exe), "-lm"], check=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 4 and "the motor state would not be finite" in lines[0]
    assert [float.fromhex(x) for x in lines[2].split()] == [14.0, 15.0]  # u(k - 10), u(k + 1 - 10) at k = 24
    py = MotorPlant(model="printed-discrete", coulomb=0.5, imbalance=0.3)
    meas = GaussianNoise(0.01, 2)
    for _ in range(200):  # the draws at t = 0 and after steps 1..199
        meas.sample()
    for k in range(200):
        py.step(0.01 * (k % 17) - 0.08, 0.0, H)
    assert float.fromhex(lines[1].split()[1]) == py.theta + meas.sample()


def test_the_c_checks_refuse_what_the_declarations_refuse(lib):
    """Walked over every declared range the native motor and signal source check (<Model>_ranges.h, generated
    from bilateral.parameters): the C refuses exactly what the Python edition refuses, in its words."""
    from bilateral.build import models

    motor = motor_config(MotorPlant())
    walked = 0
    for field, shown, param in models._motor_ranges()["MOTOR"]:
        if param.type not in ("Real", "Integer"):  # the model Enumeration: the algorithm's own check
            continue
        r = param.range
        bounds = [b for b in (r.min, r.max) if b is not None]
        for x in [math.inf, math.nan, *(v for b in bounds for v in (b, math.nextafter(b, -math.inf)))]:
            c = CMotor(lib, **{**motor, field: x})
            try:
                MotorPlant(**{field: x})
                py = None
            except ValueError as exc:
                py = str(exc)
            assert (c.rc != 0) == (py is not None) and (py is None or c.why.value.decode() == py), (field, x)
            walked += 1
    why = C.create_string_buffer(256)
    for field, shown, param in models._signal_ranges()["SIGNAL"]:
        if param.type not in ("Real", "Integer"):
            continue
        r = param.range
        bounds = [b for b in (r.min, r.max) if b is not None]
        for x in [math.inf, math.nan, *(v for b in bounds for v in (b, math.nextafter(b, -math.inf)))]:
            cfg = SourceConfig(**{"kind": 3, "preview_h": H, field: x})
            try:
                Signal("sine", **{field: x})
                py = None
            except ValueError as exc:
                py = str(exc)
            rc = lib.bls_validate(C.byref(cfg), why, 256)
            assert (rc != 0) == (py is not None) and (py is None or why.value.decode() == py), (field, x)
            walked += 1
    assert walked > 20
