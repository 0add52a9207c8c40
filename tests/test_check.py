"""``bilateral check``: requirements that hold and fail (the JUnit carries the measured value), a
reference that matches and one perturbed past its tube (fail, PNG written), the JUnit read by
junitparser, the --update-references round trip, parallel = serial, every bad input exits 2 with
its line and writes nothing; the expression language on its own.  Short runs (1 s at 2 ms) of the
native archive."""

from __future__ import annotations

import re
import textwrap

import numpy as np
import pytest

from bilateral.check import expr as E
from bilateral.check.checksfile import ChecksFileError, load_checks
from bilateral.check.cli import EXIT_FAIL, EXIT_INPUT, EXIT_PASS
from bilateral.cli import main


@pytest.fixture(scope="module")
def native(request):
    """The session's native archive (``BILATERAL_TEST_DIST=folder``: one built before, for quick reruns)."""
    import os
    from pathlib import Path

    dist = os.environ.get("BILATERAL_TEST_DIST")
    return (Path(dist) if dist else request.getfixturevalue("built_fmus")) / "bilateral-native.ssp"


def checks(tmp_path, native, body: str, name: str = "checks.toml"):
    """A checks file in tmp_path: [defaults] on the native archive, 1 s at 2 ms, then ``body``."""
    path = tmp_path / name
    path.write_text(f'[defaults]\nsystem = "{native}"\nstop = 1.0\nstep = 0.002\n\n' + textwrap.dedent(body))
    return path


def run(capsys, *args):
    code = main(["check", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


NOISE_FREE = """
[[case]]
name = "nf"
parameter_set = "noise-free"
requirements = [
  "all(controller.status == 0)",
  "max(abs(controller.u_s), 0.5, 1) < 0.2",
]
"""

# --- the expression language ------------------------------------------------------------------


def ctx():
    t = np.linspace(0, 1, 501)
    return E.Context(t, {"a.x": np.sin(2 * np.pi * t), "c.status": np.zeros(501)}, {"a.x": "rad"})


@pytest.mark.parametrize("text, passed, measured", [
    ("rms(a.x, 0, 1) <= 0.8", True, np.sqrt(0.5)),
    ("max(abs(a.x)) < 0.9", False, 1.0),
    ("mean(a.x, 0, 0.5) > 0.6", True, 2 / np.pi),
    ("min(a.x) >= -1", True, -1.0),
    ("last(a.x) == 0", False, np.sin(2 * np.pi)),
    ("settling_time(a.x * 0, 0, 0.1) <= 0", True, 0.0),
    ("all(c.status == 0)", True, None),
    ("any(a.x > 0.99, 0.2, 0.3)", True, None),
    ("not all(abs(a.x) < 0.5) and 2 ** 2 == 4", True, None),
])
def test_expression_values(text, passed, measured):
    out = E.check(E.parse(text), ctx())
    assert out.passed is passed
    if measured is not None:
        assert out.measured == pytest.approx(measured, abs=5e-3)


def test_settling_time():
    t = np.arange(0, 1.001, 0.1)
    x = np.array([1, 1, 0.5, 0.2, 0.05, 0.01, 0.2, 0.02, 0.01, 0, 0])
    assert E.settling_time(t, x, 0.0, 0.05, 0.0) == pytest.approx(0.7)
    assert E.settling_time(t, x, 0.0, 1e-9, 0.0) == pytest.approx(0.9)
    assert E.settling_time(t, x + 1, 0.0, 0.05, 0.0) == np.inf


def test_a_failed_all_says_where():
    out = E.check(E.parse("all(abs(a.x) < 0.5, 0.2, 0.3)"), ctx())
    assert not out.passed and out.bound == 0.5 and out.window == (0.2, 0.3)
    assert "first at t = 0.2 s" in out.detail


@pytest.mark.parametrize("text, column", [
    ("rms(a.x", 8), ("foo(a.x) < 1", 1), ("a.x <", 6), ("x < 1", 1), ("1 < 2 < 3", 7), ("rms(a.x) $ 1", 10),
    ("", 1), ("__import__('os').system('true')", 12),
])
def test_expression_syntax_errors(text, column):
    with pytest.raises(E.ExprError) as exc:
        E.parse(text)
    assert exc.value.column == column


def test_expression_is_not_a_condition():
    with pytest.raises(E.ExprError, match="not a condition"):
        E.check(E.parse("rms(a.x)"), ctx())
    with pytest.raises(E.ExprError, match="no recorded signal 'a.y'"):
        E.check(E.parse("max(a.y) < 1"), ctx())


# --- the command --------------------------------------------------------------------------------


def test_requirement_holds_and_one_fails_junit_carries_measured(tmp_path, native, capsys):
    from junitparser import Failure, JUnitXml

    body = NOISE_FREE.replace('"max(abs(controller.u_s), 0.5, 1) < 0.2",',
                              '"max(abs(controller.u_s), 0.5, 1) < 0.2",\n  "rms(controller.u_s, 0.5, 1) <= 1e-6",')
    f = checks(tmp_path, native, body)
    junit, summary = tmp_path / "j.xml", tmp_path / "s.md"
    code, out, err = run(capsys, f, "--junit", junit, "--summary", summary)
    assert code == EXIT_FAIL, err
    assert "2 of 3 checks pass" in err
    xml = JUnitXml.fromfile(str(junit))
    cases = {c.name: c for suite in xml for c in suite}
    assert set(cases) == {"requirement: all(controller.status == 0)",
                          "requirement: max(abs(controller.u_s), 0.5, 1) < 0.2",
                          "requirement: rms(controller.u_s, 0.5, 1) <= 1e-6"}
    assert cases["requirement: all(controller.status == 0)"].is_passed
    failed = cases["requirement: rms(controller.u_s, 0.5, 1) <= 1e-6"]
    (fail,) = [r for r in failed.result if isinstance(r, Failure)]
    m = re.fullmatch(r"measured (\S+), bound <= 1e-06 over \[0.5, 1\] s: violated", fail.message)
    assert m and float(m.group(1)) > 1e-3, fail.message
    assert xml.tests == 3 and xml.failures == 1
    md = summary.read_text()
    assert md.startswith("### bilateral check: 1 of 3 checks fail") and "| ❌ | nf |" in md


def test_all_pass_exits_0(tmp_path, native, capsys):
    code, out, err = run(capsys, checks(tmp_path, native, NOISE_FREE))
    assert code == EXIT_PASS, err + out
    assert "2 of 2 checks pass" in err


REF = """
[[case]]
name = "ref"
parameter_set = "noise-free"
{extra}
requirements = ["all(controller.status == 0)"]
[[case.reference]]
file = "references/nf.csv"
signals = ["scan_mirror.theta", "detector.theta"]
tube = {{dx = 20, dy = 0.02}}
decimate = 2
"""


def test_reference_round_trip_and_a_perturbed_gain_fails_with_a_png(tmp_path, native, capsys):
    f = checks(tmp_path, native, REF.format(extra=""))
    code, out, err = run(capsys, f)
    assert code == EXIT_INPUT and re.search(r"checks.toml:\d+: case 'ref': no reference file", err)
    code, out, err = run(capsys, f, "--update-references")
    assert code == EXIT_PASS, err
    assert "ref: new reference" in out and "warning" not in out
    golden = (tmp_path / "references" / "nf.csv").read_text()
    assert golden.splitlines()[0] == "time,scan_mirror.theta,detector.theta" and len(golden.splitlines()) == 252
    code, out, err = run(capsys, f, "--update-references")  # the same run again: nothing moves
    assert code == EXIT_PASS
    assert re.search(r"scan_mirror.theta (unchanged|moved by at most \d.*e-1[0-9])", out), out
    assert (tmp_path / "references" / "nf.csv").read_text() == golden
    code, out, err = run(capsys, f, "--report", tmp_path / "ok")
    assert code == EXIT_PASS and not list((tmp_path / "ok").glob("*.png"))
    # a gain changed: the scan mirror leaves its tube, the report draws it
    f2 = checks(tmp_path, native, REF.format(extra='set = {"controller.c_s" = 3.0}'), "perturbed.toml")
    code, out, err = run(capsys, f2, "--report", tmp_path / "rep", "--junit", tmp_path / "j.xml")
    assert code == EXIT_FAIL, err
    assert re.search(r"FAIL  ref  reference: nf.csv:scan_mirror.theta  \d+ samples outside the tube dx=20 dy=0.02", out)
    pngs = sorted(p.name for p in (tmp_path / "rep").glob("*.png"))
    assert pngs and all(p.endswith(".png") for p in pngs) and any("scan_mirror.theta" in p for p in pngs)
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "checks fail" in html and pngs[0] in html
    # --update-references on the perturbed case says what moved, by how much
    code, out, err = run(capsys, f2, "--update-references")
    assert code == EXIT_PASS
    assert re.search(r"scan_mirror.theta moved by at most 0\.\d+", out), out


def test_parallel_equals_serial(tmp_path, native):
    from bilateral.check.cli import run_cases

    f = checks(tmp_path, native, """
    [[case]]
    name = "m"
    stop = 0.4
    requirements = ["rms(scan_mirror.theta - detector.theta, 0.2, 0.4) < 1", "all(controller.status == 0)"]
    matrix = {parameter_set = ["noise-free", "robust-bilateral"], "controller.beta" = [0.5, 1.0]}
    """)
    cases = load_checks(f)
    assert [c.name for c in cases] == [
        "m[parameter_set=noise-free,controller.beta=0.5]", "m[parameter_set=noise-free,controller.beta=1.0]",
        "m[parameter_set=robust-bilateral,controller.beta=0.5]", "m[parameter_set=robust-bilateral,controller.beta=1.0]"]
    serial = run_cases(cases, jobs=1)
    parallel = run_cases(list(reversed(cases)), jobs=2)[::-1]
    key = [[(v.case, v.name, v.passed, v.message) for v in r.verdicts] for r in serial]
    assert key == [[(v.case, v.name, v.passed, v.message) for v in r.verdicts] for r in parallel]
    assert len({r.verdicts[0].message for r in serial}) == 4  # the matrix values do reach the runs


BAD = [
    ("toml", '[[case]]\nname = "x"\nrequirements = ["a.b < 1"\n', r"checks.toml:\d+: not valid TOML"),
    ("key", '[[case]]\nname = "x"\nstop_time = 2\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:8: unknown key 'stop_time' in a case"),
    ("syntax", '[[case]]\nname = "x"\nrequirements = [\n  "all(controller.status == 0)",\n  "rms(scan_mirror.theta <= 1",\n]\n',
     r"checks.toml:10: requirement 'rms\(scan_mirror.theta <= 1': expected '\)'"),
    ("function", '[[case]]\nname = "x"\nrequirements = ["rmse(scan_mirror.theta) < 1"]\n',
     r"checks.toml:8: requirement .*unknown function 'rmse'"),
    ("signal", '[[case]]\nname = "x"\nparameter_set = "noise-free"\nrequirements = ["max(scan_mirror.thetta) < 1"]\n',
     r"checks.toml:9: case 'x', requirement .*no recorded signal 'scan_mirror.thetta'"),
    ("system", '[[case]]\nname = "x"\nsystem = "missing.ssp"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:8: case 'x': the system 'missing.ssp' does not exist"),
    ("set", '[[case]]\nname = "x"\nparameter_set = "no-such-set"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:6: case 'x': .*no-such-set"),
    ("override", '[[case]]\nname = "x"\nset = {"controller.nope" = 1}\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:6: case 'x': .*nope"),
    ("engine", '[[case]]\nname = "x"\nengine = "ecos"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:8: engine 'ecos'"),
    ("twice", '[[case]]\nname = "x"\nrequirements = ["all(controller.status == 0)"]\n'
              '[[case]]\nname = "x"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:9: case name 'x' is used twice \(also line 6\)"),
    ("empty", '[[case]]\nname = "x"\n', r"checks.toml:6: case 'x' has neither requirements nor a reference"),
    ("matrix", '[[case]]\nname = "x"\nrequirements = ["all(controller.status == 0)"]\nmatrix = {engine = "master"}\n',
     r"checks.toml:9: matrix 'engine' must be a non-empty list"),
    ("tube", '[[case]]\nname = "x"\nrequirements = ["all(controller.status == 0)"]\n[[case.reference]]\n'
             'file = "r.csv"\nsignals = ["scan_mirror.theta"]\ntube = {dx = 2}\nabs_tol = 1\n',
     r"checks.toml:9: a reference has a tube or abs_tol/rel_tol, not both"),
    ("number", '[[case]]\nname = "x"\nstep = "fast"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:8: step must be a number"),
    ("var", '[[case]]\nname = "x"\nsystem = "${nowhere}/a.ssp"\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:8: unknown variable \$\{nowhere\}"),
    ("placeholder", '[[case]]\nname = "x"\nrequirements = ["all(controller.status == 0)"]\n[[case.reference]]\n'
                    'file = "r-{set}.csv"\nsignals = ["scan_mirror.theta"]\n',
     r"checks.toml:9: reference file name: placeholder 'set' is none of \{name\}"),
    ("steps", '[[case]]\nname = "x"\nstep = 0.003\nrequirements = ["all(controller.status == 0)"]\n',
     r"checks.toml:6: case 'x': .*whole number of steps"),
]


@pytest.mark.parametrize("what, body, message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_exits_2_with_its_line_and_writes_nothing(tmp_path, native, capsys, what, body, message):
    f = checks(tmp_path, native, body)
    code, out, err = run(capsys, f, "--junit", tmp_path / "j.xml", "--summary", tmp_path / "s.md",
                         "--report", tmp_path / "rep")
    assert code == EXIT_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bilateral: error: "), err
    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "j.xml").exists() and not (tmp_path / "s.md").exists() and not (tmp_path / "rep").exists()


def test_a_bad_default_names_its_line_in_defaults(tmp_path, capsys):
    f = tmp_path / "checks.toml"
    f.write_text('[defaults]\nstop = 1.0\nsystem = "nowhere.ssp"\n\n[[case]]\nname = "x"\n'
                 'requirements = ["all(controller.status == 0)"]\n')
    code, _, err = run(capsys, f)
    assert code == EXIT_INPUT and "checks.toml:3: case 'x': the system 'nowhere.ssp' does not exist" in err


def test_case_selection(tmp_path, native, capsys):
    f = checks(tmp_path, native, NOISE_FREE + NOISE_FREE.replace('name = "nf"', 'name = "other"'))
    code, out, err = run(capsys, f, "--case", "oth*", "-q")
    assert code == EXIT_PASS and "2 of 2 checks pass in 1 cases" in err and out == ""
    code, out, err = run(capsys, f, "--case", "none")
    assert code == EXIT_INPUT and "no case matches --case none" in err


def test_missing_checks_file_and_bad_options(tmp_path, capsys):
    code, _, err = run(capsys, tmp_path / "none.toml")
    assert code == EXIT_INPUT and "none.toml: cannot read the checks file" in err
    code, _, err = run(capsys, tmp_path / "none.toml", "--jobs", "0")
    assert code == EXIT_INPUT and "--jobs 0" in err


def test_vars_resolve_paths(tmp_path, native):
    f = tmp_path / "c.toml"
    f.write_text(f'[vars]\ndist = "/nowhere"\n[[case]]\nname = "x"\nsystem = "${{dist}}/{native.name}"\n'
                 'requirements = ["all(controller.status == 0)"]\n')
    with pytest.raises(ChecksFileError, match="does not exist"):
        load_checks(f)
    assert load_checks(f, {"dist": str(native.parent)})[0].system == native


@pytest.mark.slow
def test_the_project_checks_itself(native, tmp_path, capsys):
    """ssp/checks.toml: the published figures and the golden results of every shipped set on the
    native archive (benchmarks/bench_check.py times it)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code, out, err = run(capsys, root / "ssp" / "checks.toml", "--var", f"dist={native.parent}", "--jobs", "2",
                         "--junit", tmp_path / "j.xml")
    assert code == EXIT_PASS, out + err
    assert re.search(r"(\d+) of \1 checks pass in 18 cases", err), err
    for name in ("robust-bilateral", "adaptive-bilateral", "paper-bilateral", "nmrl-delay"):
        assert f"pass  {name}  requirement:" in out


def test_libcosim_engine_equals_the_masters_jacobi(tmp_path, native, capsys):
    f = checks(tmp_path, native, """
    [[case]]
    name = "lc"
    parameter_set = "robust-bilateral"
    coupling = "jacobi"
    requirements = ["rms(scan_mirror.theta - detector.theta, 0.5, 1) < 1", "all(controller.status == 0)"]
    matrix = {engine = ["master", "libcosim"]}
    """)
    code, out, err = run(capsys, f)
    assert code == EXIT_PASS, out + err
    measured = re.findall(r"lc\[engine=(\w+)\]  requirement: rms.*  measured ([-+.\deE]+)", out)
    assert [e for e, _ in measured] == ["master", "libcosim"]
    assert float(measured[0][1]) == pytest.approx(float(measured[1][1]), rel=1e-9)
    bad = checks(tmp_path, native, '[[case]]\nname = "x"\nengine = "libcosim"\nset = ["controller.beta=1"]\n'
                 'requirements = ["all(controller.status == 0)"]\n', "bad.toml")
    code, out, err = run(capsys, bad)
    assert code == EXIT_INPUT and re.search(r"bad.toml:6: case 'x': libcosim runs the archive as shipped", err)


def test_the_exit_code_table_in_the_readme_is_the_commands_own():
    from pathlib import Path

    from bilateral.check.exit_codes import markdown_table
    from bilateral.build.docs import replace_between

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    markers = ("<!-- exit-codes:start -->", "<!-- exit-codes:end -->")
    assert readme == replace_between(readme, *markers, markdown_table().rstrip("\n")), \
        "run python -m bilateral.check.exit_codes and put its table into the README"


def test_dask_scheduler_equals_serial(tmp_path, native, capsys):
    import logging

    from distributed import LocalCluster

    from bilateral.check.cli import run_cases

    f = checks(tmp_path, native, """
    [[case]]
    name = "d"
    stop = 0.2
    requirements = ["rms(scan_mirror.theta - detector.theta) < 1"]
    matrix = {parameter_set = ["noise-free", "robust-bilateral"]}
    """)
    cases = load_checks(f)
    serial = [[v.message for v in r.verdicts] for r in run_cases(cases)]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster:
        on_dask = [[v.message for v in r.verdicts] for r in run_cases(cases, scheduler=cluster.scheduler_address)]
        code, out, err = run(capsys, f, "--scheduler", cluster.scheduler_address)
    assert on_dask == serial and code == EXIT_PASS, err


def test_one_fmu_with_an_input_file(tmp_path, native, capsys):
    fmu = native.parent / "native" / "BilateralController.fmu"
    inp = native.parent / "BilateralController_in.csv"
    f = tmp_path / "fmu.toml"
    f.write_text(f'[[case]]\nname = "c"\nsystem = "{fmu}"\ninput = "{inp}"\nstop = 1.0\nstep = 0.002\n'
                 'set = {"BilateralController.beta" = 1.0}\n'
                 'requirements = ["all(BilateralController.status == 0)", "max(abs(BilateralController.u_s)) < 1"]\n')
    code, out, err = run(capsys, f)
    assert code == EXIT_FAIL, err
    assert "pass  c  requirement: all(BilateralController.status == 0)" in out
    assert re.search(r"FAIL  c  requirement: max\(abs\(BilateralController.u_s\)\) < 1  measured \d", out)
    bad = checks(tmp_path, native, f'[[case]]\nname = "x"\ninput = "{inp}"\n'
                 'requirements = ["all(controller.status == 0)"]\n', "bad.toml")
    code, out, err = run(capsys, bad)
    assert code == EXIT_INPUT and "bad.toml:8: case 'x': an input file goes with one FMU" in err


def test_parquet_reference_round_trip(tmp_path, native, capsys):
    import pyarrow.parquet as pq

    f = checks(tmp_path, native, REF.format(extra="stop = 0.2").replace("references/nf.csv", "references/nf.parquet")
               .replace("tube = {dx = 20, dy = 0.02}", "abs_tol = 1e-12"))
    code, out, err = run(capsys, f, "--update-references")
    assert code == EXIT_PASS and "new reference" in out, out + err
    table = pq.read_table(tmp_path / "references" / "nf.parquet")
    assert table.column_names == ["time", "scan_mirror.theta", "detector.theta"] and table.num_rows == 51
    code, out, err = run(capsys, f)
    assert code == EXIT_PASS, out + err


def test_ctrl_c_exits_130_and_writes_nothing(tmp_path, native):
    import signal
    import subprocess
    import sys
    from cosim_fixtures import default_stop_signals, wait_until_it_maps

    f = checks(tmp_path, native, '[[case]]\nname = "long"\nparameter_set = "noise-free"\nstop = 1000.0\n'
               'requirements = ["all(controller.status == 0)"]\n')
    proc = subprocess.Popen([sys.executable, "-m", "bilateral", "check", str(f), "--junit", str(tmp_path / "j.xml")],
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_stop_signals)  # not an ignored SIGINT inherited from a background run
    wait_until_it_maps(proc, "/binaries/linux64/")  # an FMU is loaded: the check is running
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "bilateral: interrupted; nothing written"
    assert not (tmp_path / "j.xml").exists()


def test_the_loop_fmu_gives_the_masters_figure(tmp_path, native, loop_fmu, capsys):
    """The loop FMU (one FMU, its parameter set a start-values file dist/BilateralLoop/<set>.txt,
    its columns the SSP's names) against the master on the SSP: the same sync rms."""
    loop = loop_fmu
    f = tmp_path / "loop.toml"
    req = '["rms(scan_mirror.theta - detector.theta, 0.5, 1) < 0"]'
    f.write_text(f'[defaults]\nparameter_set = "robust-bilateral"\nstop = 1.0\n'
                 f'[[case]]\nname = "ssp"\nsystem = "{native}"\nrequirements = {req}\n'
                 f'[[case]]\nname = "loop"\nsystem = "{loop}"\nrequirements = {req}\n')
    code, out, err = run(capsys, f)
    assert code == EXIT_FAIL, err
    (a,), (b,) = (re.findall(rf"FAIL  {n}  requirement: .*  measured ([-+.\deE]+)", out) for n in ("ssp", "loop"))
    assert float(a) == float(b) > 0
