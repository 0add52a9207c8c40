"""Designs are data (docs/designs.md): committed, read by everything that ships, verified by meaning.

The kernel-dependent tests run subprocesses with ``OPENBLAS_CORETYPE`` set to other x86-64 kernels
than this machine's (Prescott = SSE3, Nehalem = SSE4.2, Sandybridge = AVX), the way a developer on
another CPU would run them."""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from bilateral import designs
from bilateral import shipped_designs

ROOT = Path(__file__).resolve().parents[1]
x86_64_only = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                                 reason="OPENBLAS_CORETYPE names x86-64 kernels")
KERNELS = ("Prescott", "Nehalem", "Sandybridge")


def _run(args, kernel=None, **kw):
    env = {**os.environ, **({"OPENBLAS_CORETYPE": kernel} if kernel else {})}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=ROOT, **kw)


@pytest.mark.slow
@x86_64_only
@pytest.mark.parametrize("kernel", KERNELS)
def test_every_committed_design_verifies_under_another_kernel(kernel):
    ans = _run(["-m", "bilateral.designs", "verify"], kernel, timeout=600)
    n = sum(len(designs.records(k)) for k in shipped_designs.KINDS)
    assert ans.returncode == 0, ans.stdout + ans.stderr
    assert f"{n} of {n} committed designs verified here" in ans.stdout
    assert kernel in ans.stdout or kernel == "Prescott"  # threadpoolctl names Prescott's kernel Katmai


def test_everything_that_ships_reads_committed_designs_only():
    """The parameter sets, the controller FMU's defaults, every benchmark variant and every scenario: no
    design is synthesised (a missing or stale one raises DesignMissing)."""
    with designs.committed_only():
        shipped_designs.build_everything_that_ships()


def test_the_committed_designs_are_exactly_those_that_ship():
    """No committed design is missing, none is left over, and ``write`` keeps every committed one as it is."""
    shipped = shipped_designs.shipped()
    for kind in shipped_designs.KINDS:
        committed = designs.records(kind)
        got = {designs.key(r["inputs"]): r for r in shipped.get(kind, [])}
        assert set(got) == set(committed), kind
        assert all(got[k] == committed[k] for k in got), kind


def test_a_missing_design_is_refused_where_only_committed_ones_are_allowed():
    from bilateral.control import hinf

    with designs.committed_only(), pytest.raises(designs.DesignMissing, match="paper-rdob"):
        hinf.rdob_design([1.0, -1.5, 0.5], [0.3, 0.2], gamma=0.98)


def _mutated(tmp_path, kind, change):
    data = tmp_path / "data"
    shutil.copytree(designs.DATA, data)
    path = data / f"{kind}.json"
    doc = json.loads(path.read_text())
    change(doc["records"])
    path.write_text(json.dumps(doc))
    return data


def _failures(data, kind):
    return [(n, f) for n, f in shipped_designs.verify(data, kinds=[kind]) if not f.ok]


@pytest.mark.slow
def test_verification_catches_a_design_for_another_motor(tmp_path):
    """A committed band design whose filters belong to another motor (K 30 % higher) fails: its tolerances
    are far below what a wrong design differs by."""
    def other_motor(recs):
        rec = next(r for r in recs if r["inputs"]["order"] == 6 and r["inputs"]["K"] == 700.0)
        rec["inputs"]["K"] = 910.0
    fails = _failures(_mutated(tmp_path, "band-rdob", other_motor), "band-rdob")
    assert fails and all('"K":910.0' in n for n, _ in fails)
    assert any("S, KS" in f.text for _, f in fails)


@pytest.mark.parametrize("kind, change, what", [
    ("paper-rdob", lambda recs: recs[0]["result"]["q_num"].__setitem__(1, recs[0]["result"]["q_num"][1] * 1.001),
     "S, KS"),
    ("paper-rdob", lambda recs: recs[0]["result"].__setitem__("gamma_opt", recs[0]["result"]["gamma_opt"] * 1.01),
     "gamma_opt"),
    ("lqg", lambda recs: recs[0]["result"]["K_lqr"][0].__setitem__(0, recs[0]["result"]["K_lqr"][0][0] * 1.01),
     "gains"),
], ids=["paper-filter-1e-3", "paper-gamma-1%", "lqg-gain-1%"])
def test_verification_catches_a_changed_coefficient(tmp_path, kind, change, what):
    fails = _failures(_mutated(tmp_path, kind, change), kind)
    assert len({n for n, _ in fails}) == 1 and what in fails[0][1].text


def test_the_band_synthesis_is_well_conditioned():
    """W_S = (section)^6 as a cascade realises the weight to round-off, where its multiplied-out polynomials
    are off by ~1e-5 at low frequency; the band design's gamma_opt is the optimum (SB10DD's true 'not
    admissible' boundary), far below what the companion-form realisation reached (0.99-3.99 depending on the
    kernel; docs/designs.md)."""
    import numpy as np

    from bilateral.control import hinf, robust

    w = robust.ws_weight(6, 8.0, 1e-5, 4.0, 0.002)
    A, B, C, D = hinf._weight_ss(w, 0.002)
    num, den = w.polynomials()
    worst_poly = 0.0
    for f in (0.1, 1.0, 8.0, 100.0):
        z = np.exp(2j * np.pi * f * 0.002)
        exact = (np.polyval(w.num[::-1], 1 / z) / np.polyval(w.den[::-1], 1 / z)) ** 6
        ss = (C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D)[0, 0]
        assert abs(ss / exact - 1) < 1e-10
        worst_poly = max(worst_poly, abs(np.polyval(num[::-1], 1 / z) / np.polyval(den[::-1], 1 / z) / exact - 1))
    assert worst_poly > 1e-7  # what the polynomial form loses (why the synthesis keeps the cascade)
    rec = next(r for r in designs.records("band-rdob").values() if r["inputs"]["order"] == 6
               and r["inputs"]["K"] == 700.0)
    assert rec["result"]["gamma_opt"] < 0.53


def test_variant_ssds_carry_exactly_the_values_of_their_parameter_sets(built_fmus):
    """Inside one archive, each ``<set>.ssd`` binds inline exactly the values of ``parameters/<set>.ssv``."""
    from lxml import etree

    for archive in ("bilateral.ssp", "bilateral-native.ssp"):
        with zipfile.ZipFile(built_fmus / archive) as zf:
            sets = [n[len("parameters/"):-4] for n in zf.namelist() if n.startswith("parameters/")]
            assert len(sets) == 10
            for name in sets:
                ssv = etree.fromstring(zf.read(f"parameters/{name}.ssv"))
                want = {p.get("name"): (etree.QName(p[0]).localname, p[0].get("value")) for p in ssv.iter("{*}Parameter")}
                ssd = etree.fromstring(zf.read(f"{name}.ssd"))
                got = {}
                for comp in ssd.iter("{*}Component"):
                    for p in comp.iter("{*}Parameter"):
                        got[f"{comp.get('name')}.{p.get('name')}"] = (etree.QName(p[0]).localname, p[0].get("value"))
                assert got == want, (archive, name)


@pytest.mark.slow
@x86_64_only
def test_build_is_byte_identical_under_another_kernel(built_manifest, tmp_path):
    """The build (bilateral.build.dist) as the session's fixture runs it (linux64 native, no loop), run under
    another kernel: the same files, the same bytes (against what the session's build wrote, as it wrote it)."""
    from conftest import file_digests

    out = tmp_path / "dist"
    code = ("import sys; from pathlib import Path; from bilateral.build import dist; "
            "dist.build_all(Path(sys.argv[1]), verbose=False, loop=False, native_platforms=('linux64',))")
    ans = _run(["-c", code, str(out)], "Sandybridge", timeout=900)
    assert ans.returncode == 0, ans.stderr[-3000:]
    theirs = file_digests(out)
    assert sorted(built_manifest) == sorted(theirs)
    differ = [p for p in theirs if built_manifest[p] != theirs[p]]
    assert not differ, differ
