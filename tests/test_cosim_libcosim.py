"""Cross-check: our ``jacobi`` coupling against libcosim's fixed-step algorithm.

libcosimpy is in the test extra (pyproject.toml): a missing one fails the
import.  libcosim runs in a subprocess (its worker threads and debug log stay
out of the test process).
"""

from __future__ import annotations

import json
import subprocess
import sys

import libcosimpy  # noqa: F401  (the test extra: a missing one must fail)
import numpy as np

from bilateral.cosim import load_system, simulate_system
from cosim_fixtures import SSDBuilder, build_test_fmus

R = "Real"

SCRIPT = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
log_output_level(CosimLogLevel.ERROR)
path, n = sys.argv[1], int(sys.argv[2])
ex = CosimExecution.from_ssp_file(path)          # step size from the OSP annotation
obs = CosimObserver.create_time_series(buffer_size=n + 10)
ex.add_observer(obs)
refs = {}
for info in ex.slave_infos():
    for v in ex.slave_variables(info.index):
        if v.name.decode() == "y":
            refs[info.name.decode()] = (info.index, v.reference)
            obs.start_time_series(info.index, v.reference, CosimVariableType.REAL)
assert ex.simulate_until(int(n * 1e9))           # h = 1 s
out = {}
for name, (i, vr) in refs.items():
    # libcosimpy drops the last sample when from_step=0 (it counts step number 0 as empty)
    t0, s0, v0 = obs.time_series_real_samples(i, vr, from_step=0, sample_count=2)
    t, s, v = obs.time_series_real_samples(i, vr, from_step=1, sample_count=n)
    out[name] = {"time": [x / 1e9 for x in t0 + t], "step": s0 + s, "y": v0 + v}
print(json.dumps(out))
"""


def test_jacobi_matches_libcosim(tmp_path_factory):
    fmus = build_test_fmus(tmp_path_factory.mktemp("fmus"), ["Source", "Gain", "Filter"])
    b = SSDBuilder("xcheck")
    io = [("u", "input", R), ("y", "output", R)]
    b.component("G", "resources/Gain.fmu", io)
    b.component("A", "resources/Filter.fmu", io)
    b.component("src", "resources/Source.fmu", [("y", "output", R)])
    b.component("H", "resources/Filter.fmu", io)
    b.connect("A", "y", "G", "u").connect("G", "y", "A", "u").connect("src", "y", "H", "u")
    b.binding("G", [("k", R, -0.5)]).binding("A", [("y0", R, 1.0)]).binding("H", [("a", R, 0.25)])
    b.experiment(start=0.0, stop=10.0, step=1.0, osp_step=1.0)
    d = b.write_dir(tmp_path_factory.mktemp("x") / "ssp",
                    {f"resources/{n}.fmu": p for n, p in fmus.items()})
    n = 10
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(d), str(n)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    theirs = json.loads(p.stdout.strip().splitlines()[-1])
    with load_system(d) as s:
        ours = simulate_system(s, coupling="jacobi")
    for name in ("G", "A", "src", "H"):
        assert theirs[name]["step"] == list(range(n + 1))
        np.testing.assert_allclose(theirs[name]["time"], ours["time"])  # same time stamps
        np.testing.assert_allclose(theirs[name]["y"], ours[f"{name}.y"], rtol=0, atol=1e-12, err_msg=name)
    assert np.ptp(ours["A.y"]) > 0.5
