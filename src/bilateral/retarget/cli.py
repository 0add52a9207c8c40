"""``bilateral identify`` and ``bilateral design``: retarget the controller to another motor (docs/retarget.md).

Both end with one plain line and exit code 2 on bad input (:func:`bilateral.cli.main`), and write each
file whole or not at all (a temporary beside it, then a rename)."""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

IDENTIFY_DOC = """Fit K/(s(tau s+1)) with input delay (optional Coulomb friction, input offset) per axis, from a plant
FMU driven by a designed excitation or from measured data; print the fit with standard errors and the residual,
write the plant file (TOML) that `bilateral design` reads."""

DESIGN_DOC = """Synthesise every observer and derived parameter of a controller preset for the plant of a plant file,
write the controller parameter set (.ssv, every edition takes it) and a design report (markdown + figures)."""


def _start_value(text: str):
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: the value is not a number") from None


def _band(text: str):
    lo, sep, hi = text.partition("-")
    try:
        band = (float(lo), float(hi))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a band f1-f2 in Hz (e.g. 1-8)") from None
    if not (sep and 0 < band[0] < band[1]):
        raise argparse.ArgumentTypeError(f"{text!r}: the band needs 0 < f1 < f2 (Hz)")
    return band


def add_identify_parser(sub) -> None:
    from bilateral.control.identification import EXCITATIONS, EXCURSION
    from bilateral.parameters.axes import NAMES
    from bilateral.retarget.plantfile import BOTH

    p = sub.add_parser("identify", description=IDENTIFY_DOC)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--fmu", metavar="PLANT.fmu", help="a co-simulation plant FMU (FMI 2.0 or 3.0) to excite")
    src.add_argument("--data", metavar="FILE", help="measured data: a CSV or Parquet table with columns u and theta")
    p.add_argument("--input", default="u", help="the FMU's torque input (default: u)")
    p.add_argument("--output", default="theta_meas", help="the FMU's position output (default: theta_meas)")
    p.add_argument("--start", action="append", type=_start_value, default=[], metavar="NAME=VALUE",
                   help="a start value of the FMU (repeatable), e.g. --start K=350")
    p.add_argument("--excitation", choices=EXCITATIONS, default="prbs", help="excitation signal (default: prbs)")
    p.add_argument("--amplitude", type=float, default=None,
                   help="|u| of the excitation (default: sized to the plant by a 1 s pilot experiment, for an angle "
                        "std of --excursion within --max-amplitude)")
    p.add_argument("--max-amplitude", type=float, default=0.25,
                   help="the largest |u| a sized excitation may use (default: 0.25)")
    p.add_argument("--excursion", type=float, default=EXCURSION,
                   help="the angle std (rad) a sized excitation aims at (default: %(default)g)")
    p.add_argument("--duration", type=float, default=5.0, help="experiment length in s (default: 5)")
    p.add_argument("--seed", type=int, default=1, help="seed of the excitation (default: 1)")
    p.add_argument("--dt", type=float, default=None,
                   help="sample time in s (FMU: the communication step, default 0.002; data: required without a "
                        "time column)")
    p.add_argument("--u-column", default="u", help="data column of the input (default: u)")
    p.add_argument("--theta-column", default="theta", help="data column of the angle (default: theta)")
    p.add_argument("--time-column", default=None,
                   help="data column of the time (default: time or t if present; then dt comes from it and "
                        "uneven rows are refused)")
    p.add_argument("--coulomb", action="store_true", help="also fit a Coulomb friction torque")
    p.add_argument("--offset", action="store_true", help="also fit a constant input torque")
    p.add_argument("--max-delay", type=float, default=0.1, help="largest delay searched, s (default: 0.1)")
    p.add_argument("--axis", choices=(BOTH, *NAMES), default=BOTH,
                   help=f"the plant file's table: {BOTH} (both axes, default) or one axis")
    p.add_argument("--out", metavar="PLANT.toml", help="write (or update the --axis table of) this plant file")
    p.add_argument("--plot", metavar="FIG.png", help="draw measured vs model into this figure")
    p.set_defaults(func=identify_main)


def add_design_parser(sub) -> None:
    from bilateral.retarget.design import PRESETS

    d = sub.add_parser("design", description=DESIGN_DOC)
    d.add_argument("plant", metavar="PLANT.toml", help="the plant file of bilateral identify")
    d.add_argument("--preset", choices=PRESETS, default="robust", help="controller preset (default: robust)")
    d.add_argument("--delay", type=float, default=None,
                   help="the measurement delay in s (default: the plant file's fitted delay)")
    d.add_argument("--noise", type=float, default=None,
                   help="the position noise std in rad (default: the plant file's residual rms)")
    d.add_argument("--band", type=_band, default=None, metavar="F1-F2",
                   help="the disturbance band in Hz (default: the preset's own weights)")
    d.add_argument("--dt", type=float, default=0.002, help="the controller's sample time in s (default: 0.002)")
    d.add_argument("--out", required=True, metavar="SET.ssv", help="the controller parameter set to write")
    d.add_argument("--report", metavar="DIR", default=None,
                   help="the design report's folder (default: SET.report/ beside the set)")
    d.add_argument("--no-report", action="store_true", help="write the set only")
    d.add_argument("--ssp-set", metavar="BENCH.ssv", default=None,
                   help="also write a parameter set of the project's SSP: the retargeted controller on its predicting "
                        "bench (the identified motors), for bilateral simulate dist/bilateral-native.ssp -p BENCH.ssv")
    d.add_argument("--loop-start-values", metavar="FILE.txt", default=None,
                   help="also write the loop FMU's start-values file of that bench (fmpy simulate BilateralLoop.fmu "
                        "--start-values $(cat FILE.txt))")
    d.add_argument("--loop-fmu", metavar="LOOP.fmu", default="dist/BilateralLoop.fmu",
                   help="the loop FMU whose parameters --loop-start-values names (default: dist/BilateralLoop.fmu)")
    d.set_defaults(func=design_main)


def _write(path: Path, data) -> None:
    from bilateral.check.reference import write_atomic

    write_atomic(Path(path), data)


def _figure_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def plot_fit(t, u, theta, fit, title: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, ar, a1) = plt.subplots(3, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": (3, 1, 1)})
    a0.plot(t, theta, ".", ms=1.5, color="0.55", label="measured")
    a0.plot(t, fit.theta_model, lw=0.9, color="C0", label="model")
    a0.set_ylabel("theta (rad)")
    a0.set_title(title, fontsize=9)
    a0.legend(loc="best", fontsize=8)
    ar.plot(t, theta - fit.theta_model, lw=0.5, color="C3")
    ar.set_ylabel("residual (rad)")
    a1.plot(t, u, lw=0.6, color="C1")
    a1.set_ylabel("u")
    a1.set_xlabel("t (s)")
    fig.tight_layout()
    data = _figure_bytes(fig)
    plt.close(fig)
    return data


def identify_main(args) -> int:
    import numpy as np

    from bilateral.control import identification as idf
    from bilateral.retarget import experiment, plantfile

    if args.fmu:
        dt = 0.002 if args.dt is None else args.dt
        if not (dt > 0 and args.duration > 0 and (args.amplitude is None or args.amplitude > 0)
                and args.max_amplitude > 0 and args.excursion > 0):
            raise ValueError("--dt, --duration, --amplitude, --max-amplitude and --excursion must be positive")

        def run(u):
            return experiment.run_fmu(args.fmu, args.input, args.output, u, dt, dict(args.start))

        sized = ""
        if args.amplitude is None:
            u, theta, amplitude, pilot = idf.sized_experiment(run, args.excitation, args.duration, dt, args.seed,
                                                              args.excursion, args.max_amplitude)
            sized = (f" (sized by a pilot: K ~ {pilot.model.K:.4g}, tau ~ {pilot.model.tau:.3g} s; angle std "
                     f"{args.excursion:g} rad" + (f", at the limit --max-amplitude" if amplitude >= args.max_amplitude
                                                  else "") + ")")
        else:
            amplitude = args.amplitude
            u = idf.excitation(args.excitation, args.duration, dt, amplitude, seed=args.seed)
            theta = run(u)
        source = (f"fmu {Path(args.fmu).name}: {args.input} -> {args.output}, {args.excitation} {args.duration:g} s, "
                  f"|u| <= {amplitude:.4g}{sized}, seed {args.seed}")
    else:
        u, theta, dt = experiment.read_data(args.data, args.u_column, args.theta_column, args.time_column, args.dt)
        source = f"data {Path(args.data).name}: {args.u_column} -> {args.theta_column}"
    fit = idf.fit(u, theta, dt, coulomb=args.coulomb, offset=args.offset, max_delay=args.max_delay)
    print(f"identified {args.axis} from {source}")
    print(fit.summary())
    if args.plot:
        t = np.arange(len(u)) * dt
        m = fit.model
        title = (f"{source}\nK = {m.K:.4g}, tau = {m.tau:.4g} s, delay = {m.delay:.3g} s, "
                 f"residual rms {fit.rms:.3g} rad")
        _write(Path(args.plot), plot_fit(t, u, theta, fit, title))
        print(f"wrote {args.plot}")
    if args.out:
        out = Path(args.out)
        axes = {}
        if out.is_file():
            old = plantfile.read(out)
            if abs(old.dt - dt) > 1e-12 * dt:
                raise ValueError(f"{out} was identified at dt = {old.dt:g} s, this experiment at {dt:g} s")
            axes = {k: v for k, v in old.axes.items() if k != args.axis and args.axis != plantfile.BOTH}
        axes[args.axis] = plantfile.from_fit(fit)
        _write(out, plantfile.to_toml(plantfile.PlantFile(axes=axes, dt=dt, source=source)))
        print(f"wrote {out}")
    return 0


def design_main(args) -> int:
    from bilateral.retarget import design, plantfile

    plant = plantfile.read(args.plant)
    out = Path(args.out)
    loop_parameters = None
    if args.loop_start_values:  # the loop FMU checked before the design is computed
        from bilateral.build import loop

        loop_parameters = loop.loop_parameters(args.loop_fmu)
    result = design.design(plant, args.preset, delay=args.delay, noise=args.noise, band=args.band, dt=args.dt)
    text = design.set_text(result, out.stem)
    extra = {}
    if args.ssp_set:
        extra[Path(args.ssp_set)] = design.ssp_set_text(result, Path(args.ssp_set).stem)
    if args.loop_start_values:
        extra[Path(args.loop_start_values)] = loop.set_start_values(design.ssp_parameters(result), loop_parameters,
                                                                    out.stem)
    report_dir = None if args.no_report else Path(args.report) if args.report else out.with_suffix(".report")
    files = {}
    if report_dir is not None:
        from bilateral.retarget import report

        files = report.report_files(result, plant, out.name)
    # everything computed: now write, the set last (a set on disk means its report is complete)
    for rel, data in files.items():
        _write(report_dir / rel, data)
    for path, data in extra.items():
        _write(path, data)
    _write(out, text)
    print(design.summary(result))
    if report_dir is not None:
        print(f"wrote {report_dir / 'report.md'}")
    for path in extra:
        print(f"wrote {path}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit("run it as: bilateral identify|design ...")
