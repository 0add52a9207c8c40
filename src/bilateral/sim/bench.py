"""Benchmark scenarios of the robust mode: paper vs robust vs industry (PID + Smith) vs LQG.

Registered with :func:`bilateral.sim.scenarios.register` (``bilateral
evaluate bench-A`` etc.); ``python -m bilateral.sim.bench`` prints the whole
comparison table.

Common setting (both axes, T = 2 ms, 10 s runs, metrics over t in [5, 10] s
on the true outputs, plus the whole-run max of the sync error): the delayed
(10 samples) position measurement and the undelayed encoder each carry white
noise of std 0.01 rad (seeded: measurement seed 1000 s + 10 i + 1, encoder
+ 2, as :func:`bilateral.sim.scenarios.build`); every controller gets the
one-sample reference preview.

- ``bench-A``: step yr = 1 rad at t = 0.1 s, no disturbance.
- ``bench-B``: yr = 0.5 sin(2 pi t), input disturbances 0.1 sin(5 pi t)
  (scan mirror) and 0.1 sin(15 pi t) (detector).
- ``bench-C``: bench-B without noise.
- ``bench-B-60s``: bench-B over 60 s (metrics over [55, 60] s): long-run stability.

The noise level of these scenarios is fixed (the ``noise_levels`` argument
of ``bilateral evaluate`` is ignored); the result is keyed
``{VARIANT: {"noise-STD": RECORD}}`` like the paper's scenarios.

Variants: ``paper`` (faithful NSMP + RDOB, literal fal), ``paper-sat``
(saturating fal), ``robust`` (:mod:`bilateral.control.robust`),
``pid-smith`` (:mod:`bilateral.control.pid_smith`), ``lqg``
(:mod:`bilateral.control.lqg`), ``adaptive`` (:mod:`bilateral.control.adaptive`)
and ``lqg-oracle`` (the LQG told the true disturbance frequencies, see
:func:`oracle_frequencies`).

Benchmarks of the adaptive mode (docs/adaptive.md), bench-B with other
disturbances: ``bench-B-swapped`` (7.5 Hz scan mirror, 2.5 Hz detector),
``bench-B-15Hz`` (15 Hz on both), ``bench-chirp`` (2 -> 10 Hz over the run on
both, metrics over [1, 10] s), ``bench-random`` (band-limited 1-20 Hz random,
rms of a 0.1 sine, metrics over [1, 10] s), ``bench-step`` (2.5 -> 12 Hz on the
scan mirror and 7.5 -> 3 Hz on the detector at 5 s, metrics over [7, 10] s).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

from bilateral.control.plant import DETECTOR, SCAN_MIRROR, identify
from bilateral.parameters.motor import noise_seeds
from bilateral.plants.motor import MotorPlant
from bilateral.plants.noise import GaussianNoise
from bilateral.plants.signals import Signal
from bilateral.sim.disturbances import AmplitudeStep, BandLimitedNoise, Chirp, FrequencyStep, Periodic, Sum, known_content
from bilateral.sim.closed_loop import AxisSetup, simulate
from bilateral.sim.metrics import closed_loop_record

NOISE = 0.01
STEP = Signal("step", 1.0, start_time=0.1)
SINE = Signal("sine", 0.5, 1.0)
DISTURBANCES = (Signal("sine", 0.1, 2.5), Signal("sine", 0.1, 7.5))
NO_DISTURBANCE = (Signal("constant"), Signal("constant"))
MODELS = (SCAN_MIRROR, DETECTOR)
VARIANTS = ("paper", "paper-sat", "robust", "pid-smith", "lqg", "adaptive", "lqg-oracle")


@dataclass(frozen=True)
class Bench:
    """One benchmark run (plant side and signals)."""

    reference: Signal = field(default_factory=lambda: SINE)
    disturbances: tuple = DISTURBANCES
    noise: float = NOISE
    duration: float = 10.0
    t_ss: float = 5.0
    plant: str = "printed"  # printed | continuous
    seed: int = 0
    dt: float = 0.002
    delay: int = 10
    K_scale: tuple = (1.0, 1.0)  # plant-side parameter changes (continuous plant only)
    tau_scale: tuple = (1.0, 1.0)
    coulomb: tuple = (0.0, 0.0)  # Coulomb friction per axis (continuous plant only, eq. 1)


BENCHES = {
    "bench-A": Bench(reference=STEP, disturbances=NO_DISTURBANCE),
    "bench-B": Bench(),
    "bench-C": Bench(noise=0.0),
    "bench-B-60s": Bench(duration=60.0, t_ss=55.0),
}
_ADAPTIVE_BENCHES = {
    "bench-B-swapped": lambda: Bench(disturbances=DISTURBANCES[::-1]),
    "bench-B-15Hz": lambda: Bench(disturbances=(Signal("sine", 0.1, 15.0), Signal("sine", 0.1, 15.0))),
    "bench-chirp": lambda: Bench(disturbances=(Chirp(), Chirp(phase=1.0)), t_ss=1.0),
    "bench-random": lambda: Bench(disturbances=(BandLimitedNoise(seed=7), BandLimitedNoise(seed=8)), t_ss=1.0),
    "bench-step": lambda: Bench(disturbances=(FrequencyStep(0.1, 2.5, 12.0), FrequencyStep(0.1, 7.5, 3.0)), t_ss=7.0),
}
BENCHES.update({name: make() for name, make in _ADAPTIVE_BENCHES.items()})


def _lines(*spec):
    """A :class:`Sum` of sines ``(amplitude, frequency, phase)`` and, for a plain number, a constant load."""
    return Sum(tuple(Signal("constant", offset=x) if isinstance(x, float) else Signal("sine", x[0], x[1], x[2])
                     for x in spec))


_LOAD_BENCHES = {  # issue 23: the loads a real motor carries (own frequencies and noise seeds; docs/adaptive.md)
    "load-dc": lambda: Bench(disturbances=(_lines(0.02), _lines(-0.03)), seed=31),
    "load-dc-lines-small": lambda: Bench(disturbances=(_lines((0.1, 6.0, 0.0), 0.002),
                                                       _lines((0.1, 13.0, 0.5), -0.002)), seed=32),
    "load-dc-lines": lambda: Bench(disturbances=(_lines((0.1, 6.0, 0.0), 0.01), _lines((0.1, 13.0, 0.5), 0.01)),
                                   seed=33),
    "load-dc-2lines": lambda: Bench(disturbances=(_lines((0.1, 6.0, 0.0), (0.05, 11.0, 1.0), 0.05),
                                                  _lines((0.08, 3.5, 0.3), (0.04, 13.0, 0.0), -0.05)), seed=34),
    "load-friction-small": lambda: Bench(plant="continuous", coulomb=(0.005, 0.005), seed=35),
    "load-friction": lambda: Bench(plant="continuous", coulomb=(0.03, 0.03), seed=36),
    "load-friction-only": lambda: Bench(plant="continuous", coulomb=(0.03, 0.02), disturbances=NO_DISTURBANCE,
                                        seed=37),
    "load-2lines": lambda: Bench(disturbances=(_lines((0.1, 6.0, 0.0), (0.03, 13.0, 0.4)),
                                               _lines((0.06, 4.0, 0.0), (0.09, 9.5, 1.2))), seed=38),
    "load-3lines": lambda: Bench(disturbances=(_lines((0.08, 3.0, 0.0), (0.05, 8.0, 0.7), (0.03, 17.0, 1.3)),
                                               _lines((0.04, 5.0, 0.2), (0.09, 11.0, 0.0), (0.02, 23.0, 2.0))),
                                 seed=39),
    "load-square": lambda: Bench(disturbances=(Periodic("square", 0.1, 6.0), Periodic("square", 0.08, 4.0)),
                                 seed=40),
    "load-triangle": lambda: Bench(disturbances=(Periodic("triangle", 0.1, 6.0), Periodic("triangle", 0.1, 3.0)),
                                   seed=41),
    "load-sawtooth": lambda: Bench(disturbances=(Periodic("sawtooth", 0.1, 5.0), Periodic("sawtooth", 0.06, 3.5)),
                                   seed=42),
    "load-random-narrow": lambda: Bench(disturbances=(BandLimitedNoise(f_low=4.0, f_high=7.0, seed=21),
                                                      BandLimitedNoise(f_low=2.0, f_high=12.0, seed=22)),
                                        t_ss=1.0, seed=43),
    "load-mixture": lambda: Bench(disturbances=(
        Sum((Signal("sine", 0.08, 6.5), BandLimitedNoise(rms=0.02, seed=23), Signal("constant", offset=0.01))),
        Sum((Signal("sine", 0.05, 12.0), BandLimitedNoise(rms=0.03, f_low=2.0, f_high=30.0, seed=24)))),
        t_ss=1.0, seed=44),
    "load-jump": lambda: Bench(disturbances=(FrequencyStep(0.1, 4.0, 9.0), FrequencyStep(0.1, 11.0, 6.0)),
                               t_ss=7.0, seed=45),
    "load-amplitude-step": lambda: Bench(disturbances=(AmplitudeStep(0.05, 0.15, 6.0), AmplitudeStep(0.15, 0.05, 10.0)),
                                         t_ss=7.0, seed=46),
}
BENCHES.update({name: make() for name, make in _LOAD_BENCHES.items()})
LOAD_CLASSES = {  # class -> (benches, target): "oracle" = within 1.5x of the lqg-oracle, "robust" = <= 1.05x robust
    "dc": (("load-dc",), "robust"),
    "dc under lines": (("load-dc-lines-small", "load-dc-lines", "load-dc-2lines"), "oracle"),
    "friction": (("load-friction-small", "load-friction", "load-friction-only"), "robust"),
    "several lines": (("load-2lines", "load-3lines"), "oracle"),
    "harmonics": (("load-square", "load-triangle", "load-sawtooth"), "oracle"),
    "random": (("bench-random", "load-random-narrow"), "robust"),
    "mixture": (("load-mixture",), "robust"),
    "transients": (("load-jump", "load-amplitude-step"), "peak"),
}
EVENT_TIME = 5.0
"""The load-jump and load-amplitude-step events' time (s)."""


def make_setups(b: Bench) -> list[AxisSetup]:
    setups = []
    for i, model in enumerate(MODELS):
        servo = identify(model)
        if b.plant == "printed":
            if b.K_scale[i] != 1.0 or b.tau_scale[i] != 1.0 or b.coulomb[i]:
                raise ValueError("K/tau changes and friction need the continuous plant")
            plant = MotorPlant(K=servo.K, tau=servo.tau, model="printed-discrete", a=model.a, b=model.b, dt=b.dt)
        elif b.plant == "continuous":
            plant = MotorPlant(K=servo.K * b.K_scale[i], tau=servo.tau * b.tau_scale[i], model="continuous", dt=b.dt,
                               coulomb=b.coulomb[i])
        else:
            raise ValueError(f"plant must be printed or continuous, got {b.plant!r}")
        meas_seed, enc_seed = noise_seeds(b.seed, i)
        setups.append(AxisSetup(plant=plant, disturbance=b.disturbances[i],
                                meas_noise=GaussianNoise(b.noise, meas_seed),
                                enc_noise=GaussianNoise(b.noise, enc_seed)))
    return setups


# -- the controllers ------------------------------------------------------------
@lru_cache(maxsize=None)
def _paper_rdob_designs():
    from bilateral.sim.scenarios import rdob_design

    return tuple(rdob_design(m, 0.98) for m in MODELS)


def make_controller(variant: str, **overrides):
    """A fresh controller of one benchmark variant (``overrides``: flat parameters of robust/pid-smith/lqg)."""
    if variant in ("paper", "paper-sat"):
        from bilateral.control import observers, presets
        from bilateral.control.nsmp import CompoundController

        cfg = presets.paper_bilateral(switching="fal" if variant == "paper" else "saturation", **overrides)
        return CompoundController(cfg, [observers.RDOB.from_design(d) for d in _paper_rdob_designs()])
    if variant == "robust":
        from bilateral.control import robust

        return robust.robust_controller(robust.RobustParameters(**overrides))
    if variant == "pid-smith":
        from bilateral.control import pid_smith

        return pid_smith.pid_smith_controller(pid_smith.PIDSmithParameters(**overrides))
    if variant == "lqg":
        from bilateral.control import lqg

        return lqg.lqg_controller(lqg.LQGParameters(**overrides))
    if variant == "adaptive":
        from bilateral.control import adaptive

        return adaptive.adaptive_controller(adaptive.AdaptiveParameters(**overrides))
    if variant == "lqg-oracle":
        from bilateral.control import lqg

        return lqg.oracle_controller(overrides.pop("freq_s", 0.0), overrides.pop("freq_I", 0.0),
                                     overrides.pop("lines", ()), **overrides)
    raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")


def oracle_frequencies(bench: Bench) -> tuple:
    """The frequencies (Hz) the lqg-oracle is told: each axis' sine, 0 for anything else (no fixed line)."""
    return tuple(d.frequency if isinstance(d, Signal) and d.kind == "sine" else 0.0 for d in bench.disturbances)


def oracle_overrides(bench: Bench) -> dict:
    """What the lqg-oracle is told of a bench: each axis' sine frequency (:func:`oracle_frequencies`), or,
    where an axis carries several lines, a wave's harmonics or a constant load, every line and the constant
    (:func:`bilateral.sim.disturbances.known_content`: the multi-line oracle)."""
    content = [known_content(d) for d in bench.disturbances]
    if all(len(fs) <= 1 and not dc for fs, dc in content):
        return dict(zip(("freq_s", "freq_I"), oracle_frequencies(bench)))
    return {"freq_s": 0.0, "freq_I": 0.0, "lines": tuple(fs for fs, _ in content)}


def run(variant: str, bench: Bench, controller=None, **overrides):
    """Simulate one variant on one bench; returns the :class:`~bilateral.sim.closed_loop.Trajectory`."""
    if variant == "lqg-oracle" and controller is None:
        overrides = {**oracle_overrides(bench), **overrides}
    ctrl = controller if controller is not None else make_controller(variant, **overrides)
    return simulate(ctrl, make_setups(bench), bench.reference, bench.duration, bench.dt, bench.delay)


def record(variant: str, bench: Bench, controller=None, **overrides) -> dict:
    return closed_loop_record(run(variant, bench, controller, **overrides), t_ss=bench.t_ss)


def evaluate_bench(name: str, plant: str = "printed", variants=VARIANTS) -> dict:
    b = replace(BENCHES[name], plant=plant)
    return {v: {f"noise-{b.noise:g}": record(v, b)} for v in variants}


def _register() -> None:
    from bilateral.sim import scenarios

    for name in BENCHES:
        if name not in scenarios.REGISTRY:
            scenarios.register(name, lambda levels, plant, _n=name: evaluate_bench(_n, plant))


_register()

COLUMNS = ("track_s_rms", "track_i_rms", "sync_rms", "u_s_rms", "u_i_rms")


def comparison_table(names=("bench-A", "bench-B", "bench-C"), plants=("printed", "continuous"),
                     variants=VARIANTS) -> str:
    """The Markdown comparison table of the docs (every variant x bench x plant)."""
    head = "| bench | plant | variant | " + " | ".join(COLUMNS) + " | diverged |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 4)]
    for name in names:
        for plant in plants:
            res = evaluate_bench(name, plant, variants)
            for v in variants:
                rec = next(iter(res[v].values()))
                cells = ["-" if rec[c] is None else f"{rec[c]:.4f}" for c in COLUMNS]
                div = f"at {rec['t_diverged']:.3f} s" if rec["diverged"] else "no"
                lines.append(f"| {name} | {plant} | {v} | " + " | ".join(cells) + f" | {div} |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import sys
    import warnings

    warnings.simplefilter("ignore")
    names = tuple(sys.argv[1:]) or ("bench-A", "bench-B", "bench-C")
    print(comparison_table(names))
