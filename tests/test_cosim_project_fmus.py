"""The master with the project's own FMUs (built by build_fmu.py, conftest's ``built_fmus``):
the TransportDelay's delay as each coupling scheme and order delivers it."""

from __future__ import annotations

import numpy as np
import pytest

from bilateral.cosim import CosimError, load_system, loop_delay_samples, simulate_system
from cosim_fixtures import SSDBuilder

H, D = 0.002, 0.02
N = int(round(D / H))  # 10 samples


@pytest.fixture(scope="module")
def ssp_dir(built_fmus, tmp_path_factory):
    b = SSDBuilder("delay")
    b.component("src", "resources/SignalSource.fmu", [("y", "output", "Real")])
    b.component("delay", "resources/TransportDelay.fmu", [("u", "input", "Real"), ("y", "output", "Real")])
    b.connect("src", "y", "delay", "u")
    b.binding("src", [("kind", "Integer", 4), ("amplitude", "Real", 1.0)])  # ramp, slope 1
    b.binding("delay", [("D", "Real", D)])
    b.experiment(start=0.0, stop=0.1, step=H)
    return b.write_dir(tmp_path_factory.mktemp("p") / "ssp",
                       {f"resources/{n}.fmu": built_fmus / f"{n}.fmu" for n in ("SignalSource", "TransportDelay")})


@pytest.mark.parametrize("coupling, order, lag", [
    ("jacobi", None, N),               # connection 1 sample + the FMU's own n - 1: exactly D
    ("gauss-seidel", None, N - 1),     # forward connection (source first): D - h
    ("gauss-seidel", ["delay", "src"], N),  # delay first: backward connection, exactly D
])
def test_transport_delay_lag_per_scheme(ssp_dir, coupling, order, lag):
    with load_system(ssp_dir) as s:
        if order:
            s.set_order(order)
        master = loop_delay_samples(s, coupling, ["src", "delay"])
        r = simulate_system(s, coupling=coupling)
    assert master + (N - 1) == lag  # master's share + the TransportDelay's own n - 1
    t, y, u = r["time"], r["delay.y"], r["src.y"]
    np.testing.assert_allclose(u, t, atol=1e-12)
    np.testing.assert_allclose(y[lag:], u[:len(u) - lag], atol=1e-12)
    assert np.all(y[:lag] == 0.0)


def test_explicit_order_is_checked(ssp_dir):
    with load_system(ssp_dir) as s:
        with pytest.raises(CosimError, match="every component exactly once"):
            s.set_order(["src"])
        with pytest.raises(CosimError, match="unknown component"):
            s.set_order(["src", "dly"])
