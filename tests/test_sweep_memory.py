"""A dask worker's memory over a long campaign (issue 15): flat once warm.

One embedded worker runs 1000 samples of the native archive; every journal record carries the
worker's RSS after the sample (``rss_mb``).  The same figure over 1000 samples of 0.2 s comes
from ``python benchmarks/bench_memory.py sweep --archives native`` (docs/sweep.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bilateral.sweep import load_campaign, run_campaign

pytestmark = pytest.mark.slow  # 1000 samples on a dask worker: about half a minute

ROOT = Path(__file__).resolve().parents[1]


def test_a_dask_worker_s_rss_is_flat_over_a_1000_sample_campaign(built_fmus):
    """After the first half (the worker's warm-up: allocator arenas, dask's bounded logs), the
    largest RSS of any later sample is at most 1 MB above the first half's largest.  With every
    FMU library loaded and unloaded per sample and dask's profiler on (before issue 15's last
    changes) 1000 samples of 0.2 s grew about 17 kB per sample (docs/sweep.md, "Memory of a
    worker")."""
    c = load_campaign(ROOT / "ssp" / "campaigns" / "plant-uncertainty.toml")
    c.stop_time, c.steady_state, c.samples = 0.05, None, 1000
    rep = run_campaign(c, None, workers=1, ssp=built_fmus / "bilateral-native.ssp", indices=range(1000))
    recs = sorted(rep.records, key=lambda r: r["index"])
    assert {r["status"] for r in recs} == {"ok"} and len({r["pid"] for r in recs}) == 1
    rss = [r["rss_mb"] for r in recs]
    warm, later = max(rss[:500]), max(rss[500:])
    assert later - warm <= 1.0, (warm, later, [max(rss[i:i + 100]) for i in range(0, 1000, 100)])
