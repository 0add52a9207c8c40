import math

import pytest

from bilateral.control.presets import theorem1_table
from bilateral.control.reaching import ReachingLaw, fal, saturation, sgn, theorem1_check


def test_fal_is_literal_eq56():
    rho = 0.2
    assert fal(0.1, rho) == pytest.approx(math.atan(0.1))
    assert fal(-0.3, rho) == pytest.approx(-0.3 / rho)
    # discontinuous at the boundary layer and unbounded, as printed
    assert fal(rho, rho) == pytest.approx(math.atan(rho))
    assert fal(rho + 1e-9, rho) == pytest.approx(1.0, abs=1e-6)
    assert fal(100.0, rho) == pytest.approx(500.0)


def test_saturation_is_continuous_and_bounded():
    rho = 0.25
    assert saturation(rho, rho) == 1.0 and saturation(10.0, rho) == 1.0 and saturation(-10.0, rho) == -1.0
    assert saturation(0.1, rho) == pytest.approx(0.4)
    assert sgn(-3.0) == -1.0 and sgn(0.0) == 0.0


def test_reaching_law_moves_towards_the_surface_with_corrected_sign():
    law = ReachingLaw(k1=1.0, k2=10.0, k3=10.0, alpha1=0.4, alpha2=1.6, rho=0.2, switching="saturation")
    for s in (-3.0, -0.5, 0.05, 0.5, 3.0):
        nxt = law.next_surface(s)
        assert abs(nxt) < abs(s)
        # with "+" on the k3 term (eq. 39/41), the decrement grows with |s|^alpha2 for |s| > 1
    assert law.decrement(3.0) > law.decrement(2.0) > law.decrement(1.0)
    expected = 0.002 * (1.0 * 3.0 + (10.0 * 3.0**0.4 + 10.0 * 3.0**1.6) * 1.0)
    assert law.decrement(3.0) == pytest.approx(expected)


def test_unknown_switching_is_refused():
    with pytest.raises(ValueError, match="switching"):
        ReachingLaw(1, 1, 1, 0.5, 1.5, 0.2, switching="tanh")


def test_theorem1_for_every_preset():
    table = theorem1_table()
    assert set(table) == {"nsmp-scan-mirror", "nsmp-detector", "nmrl", "traditional-scan-mirror", "traditional-detector"}
    for name in ("nsmp-scan-mirror", "nsmp-detector", "nmrl"):
        assert table[name]["paper_ok"] and table[name]["scaled_ok"], name
    # the paper's "traditional" gains violate its own Theorem 1 condition
    for name in ("traditional-scan-mirror", "traditional-detector"):
        assert not table[name]["paper_ok"] and not table[name]["scaled_ok"], name
    assert theorem1_check(1.0, 0.2983)["paper_factor"] == pytest.approx(1 - 0.002 / 0.2983)
