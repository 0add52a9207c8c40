"""bilateral identify / bilateral design (docs/retarget.md): the fit, the plant FMU experiment, the designs over
the served range, and bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from bilateral.cli import main
from bilateral.control import identification as idf
from bilateral.control.identification import MotorModel
from bilateral.plants.motor import MotorPlant

DT = 0.002


def _measured(model, seconds=5.0, amplitude=0.05, noise=0.01, seed=0, kind="prbs"):
    u = idf.excitation(kind, seconds, DT, amplitude)
    theta = idf.simulate(model, u, DT) + noise * np.random.default_rng(seed).standard_normal(u.size)
    return u, theta


def test_the_model_output_is_the_motor_plants():
    """simulate() (a difference equation, the fractional delay split inside the sample) equals MotorPlant
    stepped piece by piece, linear and with friction (MotorPlant itself, the ETD-RK2 path)."""
    u = idf.excitation("chirp", 1.0, DT, 0.02)
    for delay in (0.0, 0.007, 0.02):
        m = MotorModel(350.0, 0.012, delay, offset=0.001, theta0=0.3)
        plant = MotorPlant(K=350.0, tau=0.012, theta0=0.3)
        early, late, frac = idf.delayed_inputs(u, delay, DT)
        ref = []
        for k in range(u.size):
            ref.append(plant.theta)
            if frac:
                plant.step(early[k] + 0.001, 0.0, frac * DT)
            plant.step(late[k] + 0.001, 0.0, DT - frac * DT)
        assert np.max(np.abs(idf.simulate(m, u, DT) - ref)) < 1e-9
    # with friction: close to MotorPlant's ETD-RK2 (the torque held per piece instead of ramped)
    plant = MotorPlant(K=350.0, tau=0.012, coulomb=0.002)
    ref = []
    for k in range(u.size):
        ref.append(plant.theta)
        plant.step(u[k], 0.0, DT)
    with_friction = idf.simulate(MotorModel(350.0, 0.012, coulomb=0.002), u, DT)
    frictionless = idf.simulate(MotorModel(350.0, 0.012), u, DT)
    assert np.max(np.abs(with_friction - ref)) < 0.05 * np.max(np.abs(frictionless - ref))


@pytest.mark.parametrize("K, tau, delay", [(700.0, 0.004, 0.02), (350.0, 0.012, 0.024)])
def test_fit_recovers_the_motor_within_its_standard_errors(K, tau, delay):
    u, theta = _measured(MotorModel(K, tau, delay, theta0=0.1))
    fit = idf.fit(u, theta, DT)
    m = fit.model
    assert abs(m.K / K - 1) < 0.01 and abs(m.tau / tau - 1) < 0.04 and abs(m.delay - delay) < 1e-3
    for name, true in (("K", K), ("tau", tau), ("delay", delay)):
        assert 0 < fit.stderr[name] and abs(getattr(m, name) - true) < 4 * fit.stderr[name], name
    assert 0.009 < fit.rms < 0.011  # the residual is the noise


def test_fit_with_friction_and_offset():
    true = MotorModel(700.0, 0.004, 0.01, offset=0.002, coulomb=0.004)
    u, theta = _measured(true, seconds=1.2, amplitude=0.05, noise=0.005, kind="steps")
    fit = idf.fit(u, theta, DT, coulomb=True, offset=True, max_delay=0.03)
    assert abs(fit.model.coulomb / true.coulomb - 1) < 0.2
    assert abs(fit.model.offset - true.offset) < 5e-4
    assert abs(fit.model.K / true.K - 1) < 0.03


def test_excitations_keep_their_amplitude_limit():
    for kind in idf.EXCITATIONS:
        u = idf.excitation(kind, 2.0, DT, 0.03)
        assert u.size == 1000 and np.max(np.abs(u)) <= 0.03 + 1e-15 and np.ptp(u) > 0.03


def test_the_sized_excitation_moves_every_motor_alike_within_the_limit():
    """Without --amplitude the excitation is sized by a pilot fit: a motor 10x weaker gets ~10x the input, its
    angle std is the target excursion; the limit holds."""
    amps = {}
    for K in (210.0, 2100.0):
        rng = np.random.default_rng(3)

        def run(u, model=MotorModel(K, 0.004, 0.01)):
            return idf.simulate(model, u, DT) + 0.01 * rng.standard_normal(u.size)

        u, theta, amps[K], pilot = idf.sized_experiment(run, "prbs", 2.0, DT)
        assert abs(pilot.model.K / K - 1) < 0.05 and np.max(np.abs(u)) <= amps[K] + 1e-15
        assert abs(np.std(theta) / idf.EXCURSION - 1) < 0.05
    assert abs(amps[210.0] / amps[2100.0] / 10 - 1) < 0.05
    rng = np.random.default_rng(3)
    _, _, limited, _ = idf.sized_experiment(lambda u: idf.simulate(MotorModel(210.0, 0.004), u, DT)
                                            + 0.01 * rng.standard_normal(u.size), "prbs", 2.0, DT, max_amplitude=0.02)
    assert limited == 0.02


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _csv(path, u, theta):
    path.write_text("u,theta\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(u, theta)))


def test_identify_from_data_writes_the_plant_file(tmp_path, capsys):
    u, theta = _measured(MotorModel(350.0, 0.012, 0.024))
    _csv(tmp_path / "run.csv", u, theta)
    code, out, _ = _run(["identify", "--data", str(tmp_path / "run.csv"), "--dt", str(DT), "--out",
                         str(tmp_path / "plant.toml"), "--plot", str(tmp_path / "fit.png")], capsys)
    assert code == 0 and "K = 3" in out and "residual rms" in out
    from bilateral.retarget import plantfile

    p = plantfile.read(tmp_path / "plant.toml")
    assert abs(p.axis("detector").model.K / 350 - 1) < 0.01 and p.axis("scan_mirror").stderr["tau"] > 0
    assert (tmp_path / "fit.png").stat().st_size > 1000


def test_identify_from_parquet_takes_dt_from_its_time_column(tmp_path, capsys):
    import pyarrow as pa
    import pyarrow.parquet as pq

    u, theta = _measured(MotorModel(700.0, 0.004, 0.02))
    pq.write_table(pa.table({"time": np.arange(u.size) * DT, "torque": u, "angle": theta}), tmp_path / "run.parquet")
    code, out, _ = _run(["identify", "--data", str(tmp_path / "run.parquet"), "--u-column", "torque",
                         "--theta-column", "angle"], capsys)
    assert code == 0 and "(dt = 0.002 s)" in out and "K = 699." in out


@pytest.mark.parametrize("case, message", [
    ("gap", "missing or non-finite"), ("short", "too short"), ("static", "not a motor"), ("column", "no column"),
    ("missing-row", "not evenly spaced"),
])
def test_identify_refuses_bad_data(tmp_path, capsys, case, message):
    u, theta = _measured(MotorModel(700.0, 0.004, 0.02))
    if case == "gap":
        theta[500] = np.nan
    elif case == "short":
        u, theta = u[:100], theta[:100]
    elif case == "static":  # no integrator: theta = 20 u
        theta = 20 * u + 0.01 * np.random.default_rng(1).standard_normal(u.size)
    if case == "missing-row":  # a time column with one row left out
        t = np.delete(np.arange(u.size) * DT, 700)
        rows = zip(t, np.delete(u, 700), np.delete(theta, 700))
        (tmp_path / "run.csv").write_text("t,u,theta\n" + "".join(
            f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in rows))
    else:
        _csv(tmp_path / "run.csv", u, theta)
    extra = ["--theta-column", "angle"] if case == "column" else []
    code, out, err = _run(["identify", "--data", str(tmp_path / "run.csv"), "--dt", str(DT), "--out",
                           str(tmp_path / "plant.toml"), *extra], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "plant.toml").exists()


@pytest.fixture(scope="module")
def motor_fmus(built_fmus):
    """The project's MotorPlant FMU in its three editions (the session's build_fmu.py output)."""
    return {"pythonfmu": built_fmus / "MotorPlant.fmu", "native": built_fmus / "native" / "MotorPlant.fmu",
            "fmi3": built_fmus / "fmi3" / "MotorPlant.fmu"}


def test_identify_through_every_edition_of_the_motor_fmu(motor_fmus, tmp_path, capsys):
    from bilateral.retarget import experiment, plantfile

    u = idf.excitation("prbs", 1.0, DT, 0.02)
    ref = idf.simulate(MotorModel(350.0, 0.012), u, DT)
    for edition, fmu in motor_fmus.items():  # the held input reaches every edition sample for sample
        y = experiment.run_fmu(fmu, "u", "theta", u, DT, {"K": 350.0, "tau": 0.012})
        assert np.max(np.abs(y - ref)) < 1e-9, edition
    code, out, _ = _run(["identify", "--fmu", str(motor_fmus["fmi3"]), "--start", "K=350", "--start", "tau=0.012",
                         "--out", str(tmp_path / "plant.toml")], capsys)
    assert code == 0
    m = plantfile.read(tmp_path / "plant.toml").axis("scan_mirror").model
    assert abs(m.K / 350 - 1) < 0.01 and abs(m.tau / 0.012 - 1) < 0.05
    code, _, err = _run(["identify", "--fmu", str(motor_fmus["pythonfmu"]), "--input", "torque", "--out",
                         str(tmp_path / "other.toml")], capsys)
    assert code == 2 and "no input variable 'torque'" in err and "u, d" in err
    assert not (tmp_path / "other.toml").exists()


def _plant_toml(path, K, tau, delay=0.0):
    path.write_text(f"dt = 0.002\n[motor]\nK = {K!r}\ntau = {tau!r}\ndelay = {delay!r}\nresidual_rms = 0.01\n")
    return path


@pytest.mark.parametrize("case, message", [
    ("negative", "is not a motor's"), ("band", "cannot be served"), ("paper-noise", "use --preset robust"),
    ("long-delay", "4096"),
])
def test_design_refuses_what_it_cannot_serve(tmp_path, capsys, case, message):
    plant = _plant_toml(tmp_path / "plant.toml", -350.0 if case == "negative" else 350.0, 0.012)
    extra = {"band": ["--band", "1-40"], "paper-noise": ["--preset", "paper"]}.get(case, [])
    delay = "10" if case == "long-delay" else "0.02"  # 5000 samples: beyond the delay line's declared 4096
    code, _, err = _run(["design", str(plant), "--delay", delay, "--out", str(tmp_path / "set.ssv"), *extra], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "set.ssv").exists() and not (tmp_path / "set.report").exists()


# a coarse grid over the served range (docs/retarget.md; the full grid: benchmarks/bench_retarget.py)
GRID = [(0.3, 0.3, 0.040, 0.02), (0.3, 3.0, 0.010, 0.01), (3.0, 0.3, 0.010, 0.02), (3.0, 3.0, 0.040, 0.01)]


@pytest.mark.parametrize("ks, ts, delay, noise", GRID)
def test_designs_over_the_range_do_not_diverge(ks, ts, delay, noise):
    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    plant = PlantFile(axes={n: AxisPlant(MotorModel(m.K * ks, m.tau * ts)) for n, m in
                            zip(("scan_mirror", "detector"), dz.PAPER_MOTORS)}, dt=DT)
    res = dz.design(plant, "robust", delay=delay, noise=noise, bench=False)
    b = dz.make_bench(res.motors, res.delay, noise, None, DT, duration=3.0, t_ss=1.5)
    rec, _ = dz.run_bench(dz._controller("robust", res.params), b)
    assert not rec["diverged"] and rec["sync_rms"] < 0.05
    # the set carries the plant it was designed for, through the project's set writer, and the controller
    # FMU's own reader takes it (its run-time check: the filters belong to robust_K_*, robust_tau_*)
    from lxml import etree

    from bilateral.fmi.controller.from_fmu import robust_from_fmu

    root = etree.fromstring(dz.set_text(res, "grid").encode())
    values = {p.get("name")[len("controller."):]: float(p[0].get("value")) if p[0].tag.endswith("Real")
              else int(p[0].get("value")) if p[0].tag.endswith("Integer") else p[0].get("value") == "true"
              for p in root.iter("{*}Parameter")}
    design = robust_from_fmu(values)
    assert (design.params.K_s, design.params.tau_I) == (res.motors[0][0], res.motors[1][1])


def _set_values(text: str) -> dict:
    from lxml import etree

    out = {}
    for p in etree.fromstring(text.encode()).iter("{*}Parameter"):
        tag, value = p[0].tag.rsplit("}", 1)[1], p[0].get("value")
        out[p.get("name")[len("controller."):]] = (float(value) if tag == "Real" else int(value) if tag == "Integer"
                                                  else value == "true")
    return out


@pytest.mark.parametrize("preset, noise", [("adaptive", 0.01), ("paper", 0.0)])
def test_other_presets_retarget(preset, noise):
    """The adaptive and the paper preset designed for a motor half as strong and 2.5x slower: the set is taken by
    the controller FMU's reader of that preset, and the design does not diverge on a short bench."""
    from bilateral.fmi.controller.from_fmu import adaptive_from_fmu, paper_from_fmu
    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    plant = PlantFile(axes={"motor": AxisPlant(MotorModel(350.0, 0.010))}, dt=DT)
    res = dz.design(plant, preset, delay=0.02, noise=noise, bench=False)
    values = _set_values(dz.set_text(res, preset))
    if preset == "adaptive":
        assert adaptive_from_fmu(values).robust.params.K_s == 350.0
    else:
        from bilateral.parameters.sampled import SAMPLED

        # parameters_for leaves divergence_bound at the FMU's default, as in the shipped paper sets
        cfg, _ = paper_from_fmu({"divergence_bound": SAMPLED["divergence_bound"].default, **values})
        assert cfg.axes[0].model.a == res.params[1][0].a
    b = dz.make_bench(res.motors, res.delay, noise, None, DT, duration=3.0, t_ss=1.5)
    rec, _ = dz.run_bench(dz._controller(preset, res.params), b)
    assert not rec["diverged"]


def test_every_controller_edition_takes_the_retargeted_set(built_fmus):
    """The robust set designed for another motor initialises and steps the controller FMU in every edition
    (pythonfmu, native FMI 2.0, native FMI 3.0), whose setup checks the filters against robust_K_*, robust_tau_*."""
    from fmpy import simulate_fmu

    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    res = dz.design(PlantFile(axes={"motor": AxisPlant(MotorModel(350.0, 0.010))}, dt=DT), "robust", delay=0.02,
                    noise=0.01, bench=False)
    values = _set_values(dz.set_text(res, "retargeted"))
    # and a tuned set whose detector filters take all ROBUST_TAPS coefficients (the order-7 W_S, docs/retarget.md)
    tuned = dz.design(PlantFile(axes={n: AxisPlant(MotorModel(m.K * 3, m.tau * 3)) for n, m in
                                      zip(("scan_mirror", "detector"), dz.PAPER_MOTORS)}, dt=DT),
                      "robust", delay=0.04, noise=0.02, bench=False)
    assert len(tuned.rdobs[1].q_den) == 12
    for set_values in (values, _set_values(dz.set_text(tuned, "tuned"))):
        for fmu in ("BilateralController.fmu", "native/BilateralController.fmu", "fmi3/BilateralController.fmu"):
            out = simulate_fmu(str(built_fmus / fmu), start_values=set_values, stop_time=0.02, step_size=DT,
                               output_interval=DT, validate=False)
            assert len(out) >= 10, fmu
    # and the check bites: the same filters with the shipped motor's K are refused
    with pytest.raises(Exception):
        simulate_fmu(str(built_fmus / "native/BilateralController.fmu"), start_values={**values, "robust_K_s": 700.0},
                     stop_time=0.02, step_size=DT, output_interval=DT, validate=False)


def test_the_retargeted_set_runs_in_the_ssp_and_names_the_loop_fmus_parameters(built_fmus, tmp_path, capsys):
    """bilateral design's SSP set (the retargeted controller on its predicting bench) runs 1 s in the project's
    SSP without diverging, and the same set with the shipped K is refused at initialization; its loop FMU
    start-values file names loop parameters with the set's values, by the code path of the shipped files."""
    from bilateral.build import dist
    from bilateral import project
    from bilateral.build import loop
    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    res = dz.design(PlantFile(axes={"motor": AxisPlant(MotorModel(350.0, 0.010))}, dt=DT), "robust", delay=0.02,
                    noise=0.01, bench=False)
    (tmp_path / "bench.ssv").write_text(dz.ssp_set_text(res, "bench"))
    ssp = str(built_fmus / "bilateral-native.ssp")
    code, _, err = _run(["simulate", ssp, "-p", str(tmp_path / "bench.ssv"), "--stop-time", "1"], capsys)
    assert code == 0, err
    code, _, err = _run(["simulate", ssp, "-p", str(tmp_path / "bench.ssv"), "--stop-time", "1",
                         "--set", "controller.robust_K_s=700"], capsys)
    assert code == 3 and "robust_K_s = 700.0 but robust_rdob_*_s were designed for" in err
    # the loop's parameters and start values as build_loop declares them
    fmus = built_fmus / dist.LOOP_FMUS
    systems = {name: loop._system(fmus, name, tmp_path / "systems") for name in project.PARAMETER_SETS}
    try:
        exposed = loop.exposed_parameters(systems)
        base = loop.resolved(systems[loop.DEFAULT_SET])
        shipped = loop.start_values_files(systems, set(exposed))
    finally:
        for s in systems.values():
            s.close()
    params = {k: base[k] for k in exposed}
    # a shipped set through the new path gives its shipped file
    assert loop.set_start_values(project.parameter_set_parameters("adaptive-bilateral"), params, "a") \
        == shipped["adaptive-bilateral"]
    values = dz.ssp_parameters(res)
    lines = dict(line.split(" ") for line in loop.set_start_values(values, params, "bench").splitlines())
    assert set(lines) <= set(exposed) and lines["scan_mirror.K"] == repr(res.motors[0][0])
    assert all(lines[k] == loop._text(values[k]) for k in lines)
    assert {k for k in exposed if k in values and loop._text(values[k]) != loop._text(base[k])} <= set(lines)
    with pytest.raises(ValueError, match="delay_s.D"):  # a delay the loop fixes: refused, naming it
        loop.set_start_values({**values, "delay_s.D": 0.04}, params, "bench")


def test_design_tunes_the_strong_slow_motors_to_the_target_and_warns_where_it_misses():
    """At twice the paper's noise on the 3x motors with 40 ms the noise rule's design misses 2 x the shipped set's
    sync rms on its own plant; the tuning (W_KS, the detector's sharper W_S within the FMU's taps, the outer gains)
    meets it (docs/retarget.md), so design does not warn; a prediction above the target is warned about, with both
    figures and the floor."""
    from dataclasses import replace

    from bilateral.fmi.controller.names import ROBUST_TAPS
    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    plant = PlantFile(axes={n: AxisPlant(MotorModel(m.K * 3, m.tau * 3)) for n, m in
                            zip(("scan_mirror", "detector"), dz.PAPER_MOTORS)}, dt=DT)
    res = dz.design(plant, "robust", delay=0.04, noise=0.02)
    target = dz.TARGET_FACTOR * res.own["sync_rms"]
    assert 0.014 < res.own["sync_rms"] < 0.018 and res.predicted["sync_rms"] <= target and not res.warnings
    # the noise rule's design missed the target, by more than 10 %: design tuned W_KS, the detector's W_S and the
    # outer gains to the noise, and the realised filters still fit the FMU's taps
    rule = dz._search_robust(res.motors, res.delay, DT, dz._weights(None, 0.02, DT), "robust RDOB")
    before, _ = dz.run_bench(dz._controller("robust", rule), res.bench)
    assert before["sync_rms"] > target and res.predicted["sync_rms"] < 0.9 * before["sync_rms"]
    assert res.params.wks_I < rule.wks_I and res.params.k1 < rule.k1
    assert res.params.ws_order_I == rule.ws_order_I + dz.WS_STEP[0] and res.params.ws_order_s == rule.ws_order_s
    assert all(len(c) <= ROBUST_TAPS for d in res.rdobs for c in (d.q_num, d.q_den, d.ks_num, d.ks_den))
    assert len(res.rdobs[1].q_den) == ROBUST_TAPS  # all of them: the FMU's reader takes the set's filters whole
    from bilateral.fmi.controller.from_fmu import robust_from_fmu

    read = robust_from_fmu(_set_values(dz.set_text(res, "tuned")))
    pad = lambda c: np.pad(np.array(c, float), (0, ROBUST_TAPS - len(c)))  # noqa: E731
    assert all(np.array_equal(pad(getattr(read, poly)[1]), pad(getattr(res.rdobs[1], poly)))
               for poly in ("q_num", "q_den", "ks_num", "ks_den"))
    assert any(n.startswith("tuned to the noise") and f"{before['sync_rms']:.4g}" in n and "W_S of the imaging "
               "detector order 7" in n for n in res.notes)
    # the floor a warning names: the encoder noise through the RDOBs, noise x ||Q||_2 per axis, most of the prediction
    floor = [0.02 * d.q_h2 for d in res.rdobs]
    assert 0.8 < math.hypot(*floor) / res.predicted["sync_rms"] < 1
    missed = replace(res, predicted={**res.predicted, "sync_rms": 1.1 * target}, warnings=[])
    dz.check_target(missed)
    (warning,) = missed.warnings
    assert f"{1.1 * target:.4g}" in warning and f"{target:.4g}" in warning
    assert " / ".join(f"{x:.3g}" for x in floor) in warning
    assert warning.endswith("--preset adaptive (its line observer rejects the lines without that bandwidth; docs/retarget.md)")
    assert "warning: predicted sync rms" in dz.summary(missed)
    quiet = replace(res, predicted={**res.predicted, "sync_rms": 0.9 * target}, warnings=[])
    dz.check_target(quiet)
    assert not quiet.warnings


def test_a_design_that_meets_the_target_is_not_tuned():
    """The paper's motors at the paper's noise: the noise rule's design meets the target, so tune_to_noise returns it
    as it is (the shipped default design stays the committed one)."""
    from bilateral.control.robust import RobustParameters
    from bilateral.retarget import design as dz

    warnings.simplefilter("ignore")
    p = RobustParameters(delay=10, dt=DT)
    tuned, notes = dz.tune_to_noise(tuple((m.K, m.tau) for m in dz.PAPER_MOTORS), 10, DT, None, 0.01, p)
    assert tuned is p and notes == []


# the adaptive preset's range (docs/retarget.md "The range it serves"): its two worst corners at twice the noise
@pytest.mark.parametrize("ks, ts, delay, noise", [(0.3, 3.0, 0.040, 0.02), (3.0, 3.0, 0.040, 0.02)])
def test_adaptive_designs_over_the_range_do_not_diverge(ks, ts, delay, noise):
    from bilateral.retarget import design as dz
    from bilateral.retarget.plantfile import AxisPlant, PlantFile

    warnings.simplefilter("ignore")
    plant = PlantFile(axes={n: AxisPlant(MotorModel(m.K * ks, m.tau * ts)) for n, m in
                            zip(("scan_mirror", "detector"), dz.PAPER_MOTORS)}, dt=DT)
    res = dz.design(plant, "adaptive", delay=delay, noise=noise, bench=False)
    assert (res.params.robust.K_s, res.params.robust.tau_I) == (res.motors[0][0], res.motors[1][1])
    b = dz.make_bench(res.motors, res.delay, noise, None, DT, duration=3.0, t_ss=1.5)
    rec, _ = dz.run_bench(dz._controller("adaptive", res.params), b)
    shipped, _ = dz.run_bench(dz._shipped_controller("adaptive", res.delay, DT), b)
    assert not rec["diverged"] and rec["sync_rms"] < 0.05
    assert shipped["diverged"] or shipped["sync_rms"] > 2 * rec["sync_rms"]
