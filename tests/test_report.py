import json
from pathlib import Path

import pytest

from bilateral.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report_dir(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["report", "--ssp", str(built_fmus / "bilateral.ssp"), "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.mark.slow
def test_report_writes_everything_and_fmu_equals_core(report_dir):
    out = report_dir
    metrics = json.loads((out / "metrics.json").read_text())
    comparison = metrics.pop("controller-comparison")
    assert set(metrics) == {"dob-low", "dob-high", "gamma", "nsmp-delay", "bilateral-step", "bilateral-sine"}
    assert set(comparison) == {"bench-A", "bench-B", "bench-C"}
    assert set(comparison["bench-B"]) == {"paper", "paper-sat", "robust", "pid-smith", "lqg", "adaptive", "lqg-oracle"}
    for preset in ("robust", "adaptive"):  # through the FMUs: robust-bilateral, adaptive-bilateral
        rec = comparison["bench-B"][preset]["noise-0.01"]["printed"]
        assert abs(rec["fmu"]["sync_rms"] - rec["core"]["sync_rms"]) <= 1e-9
    assert comparison["bench-B"]["paper"]["noise-0.01"]["printed"]["core"]["diverged"]
    rec = metrics["bilateral-sine"]["bilateral"]["noise-0"]
    assert set(rec) == {"printed", "continuous"} and set(rec["printed"]) == {"fmu", "core"}
    for scen, variants in metrics.items():
        for var, levels in variants.items():
            for level in levels.values():
                for plant in level.values():
                    fmu, core = plant["fmu"], plant["core"]
                    if (scen, var) == ("nsmp-delay", "nmrl"):
                        assert fmu["diverged"] and core["diverged"]  # the SSP's detector axis diverges first
                        continue
                    for k, v in fmu.items():
                        if isinstance(v, float) and isinstance(core[k], float):
                            assert abs(v - core[k]) <= 1e-9, (scen, var, k)
                        else:
                            assert v == core[k] or abs(v - core[k]) <= 1e-9, (scen, var, k)
    text = (out / "report.md").read_text()
    assert "Fig. 4" in text and "| 0.1 sin(5πt) | RDOB | 0.0004 |" in text
    for png in ("fig4_disturbance_estimation", "fig5_gamma", "fig6_8_prediction", "fig9_10_structure",
                "comparison_bench-A", "comparison_bench-B", "comparison_bench-C"):
        assert (out / f"{png}.png").stat().st_size > 10_000


@pytest.mark.slow
def test_the_results_page_and_the_readme_table_are_the_report(report_dir):
    """docs/results.md and the README's short table come from `bilateral report --results docs/results.md
    --readme README.md`: compare both with a fresh report."""
    from bilateral.build.docs import replace_between
    from bilateral.report import README_MARKERS, results_page, summary_markdown

    command = "run `bilateral report --results docs/results.md --readme README.md --figures docs/figures`"
    assert (ROOT / "docs" / "results.md").read_text() == results_page((report_dir / "report.md").read_text()), command
    readme = (ROOT / "README.md").read_text()
    metrics = json.loads((report_dir / "metrics.json").read_text())
    assert readme == replace_between(readme, *README_MARKERS, summary_markdown(metrics)), command


def test_the_variable_table_is_the_built_fmu(built_fmus):
    from bilateral.build.docs import markers, replace_between, variables_table

    page = (ROOT / "docs" / "variables.md").read_text()
    expected = replace_between(page, *markers("BilateralController"),
                               variables_table(built_fmus / "BilateralController.fmu"))
    assert page == expected, "run `python -m bilateral.build.docs dist/BilateralController.fmu docs/variables.md`"


def test_report_without_the_ssp_is_one_plain_line(tmp_path, capsys):
    assert main(["report", "--ssp", str(tmp_path / "missing.ssp"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.ssp not found" in err[0]
