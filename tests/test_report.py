import json

from bilateral.cli import main


def test_report_writes_everything_and_fmu_equals_core(built_fmus, tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["report", "--ssp", str(built_fmus / "bilateral.ssp"), "--out", str(out), "--no-progress"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"dob-low", "dob-high", "gamma", "nsmp-delay", "bilateral-step", "bilateral-sine"}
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
    for png in ("fig4_disturbance_estimation", "fig5_gamma", "fig6_8_prediction", "fig9_10_structure"):
        assert (out / f"{png}.png").stat().st_size > 10_000


def test_report_without_the_ssp_is_one_plain_line(tmp_path, capsys):
    assert main(["report", "--ssp", str(tmp_path / "missing.ssp"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.ssp not found" in err[0]
