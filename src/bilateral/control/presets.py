"""The printed parameter sets of the paper's simulation section, as named presets.

- ``NSMP_SCAN_MIRROR``, ``NSMP_DETECTOR``: the proposed NSMP (section "Comparative
  analysis of predictive control schemes" for the scan mirror; "Comparative
  study of image rotation" for the detector).
- ``NMRL``: the no-prediction baseline of eq. (61).
- ``TRADITIONAL_SCAN_MIRROR``, ``TRADITIONAL_DETECTOR``: the "traditional
  tracking mode" (unilateral) comparison.  The text does not print rho for
  its scan mirror; 0.2 (the NSMP scan-mirror value) is used.
"""

from __future__ import annotations

from bilateral.control.nsmp import AxisConfig, AxisGains, ControllerConfig
from bilateral.parameters.axes import NAMES
from bilateral.control.plant import DETECTOR, SCAN_MIRROR
from bilateral.control.reaching import theorem1_check

NSMP_SCAN_MIRROR = AxisGains(alpha=0.01, c=1.0, k1=1.0, k2=10.0, k3=10.0, alpha1=0.4, alpha2=1.6, rho=0.2)
NSMP_DETECTOR = AxisGains(alpha=0.0001, c=1.7, k1=26.4, k2=10.0, k3=15.0, alpha1=0.8, alpha2=1.2, rho=0.25)
NMRL = AxisGains(alpha=0.09, c=0.09, k1=0.9, k2=2.0, k3=0.01, alpha1=0.3, alpha2=1.7, rho=0.1)
TRADITIONAL_SCAN_MIRROR = AxisGains(alpha=0.5, c=900.0, k1=900.0, k2=150.0, k3=700.0, alpha1=0.9, alpha2=1.1, rho=0.2)
TRADITIONAL_DETECTOR = AxisGains(alpha=0.01, c=2.0, k1=700.0, k2=100.0, k3=15.0, alpha1=0.8, alpha2=1.2, rho=0.3)

GAIN_PRESETS = {
    "nsmp-scan-mirror": (NSMP_SCAN_MIRROR, SCAN_MIRROR),
    "nsmp-detector": (NSMP_DETECTOR, DETECTOR),
    "nmrl": (NMRL, SCAN_MIRROR),
    "traditional-scan-mirror": (TRADITIONAL_SCAN_MIRROR, SCAN_MIRROR),
    "traditional-detector": (TRADITIONAL_DETECTOR, DETECTOR),
}


def paper_bilateral(**overrides) -> ControllerConfig:
    """The paper's bilateral NSMP: both axes, GPC prediction over the 10-sample delay, literal fal."""
    cfg = ControllerConfig(
        axes=(
            AxisConfig(NAMES[0], SCAN_MIRROR, NSMP_SCAN_MIRROR),
            AxisConfig(NAMES[1], DETECTOR, NSMP_DETECTOR),
        ),
        structure="bilateral",
        beta=1.0,
        predictor="gpc",
        switching="fal",
        delay=10,
    )
    from dataclasses import replace

    return replace(cfg, **overrides)


def theorem1_table(dt: float = 0.002) -> dict:
    """Theorem 1 (eq. 40) checked for every preset, with g0 = b0 of its axis model."""
    return {name: theorem1_check(g.k1, model.b[0], dt) for name, (g, model) in GAIN_PRESETS.items()}
