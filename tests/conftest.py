"""Shared fixtures: the FMUs are built once per test session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from bilateral.fmi.preload import before_fmu

# fmpy.simulate_fmu and other direct FMU loads in the tests: slycot first (see bilateral/fmi/preload.py)
before_fmu()

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> Path:
    """A dist/ folder with every FMU, built by build_fmu.py exactly as a user builds it."""
    import build_fmu

    out = tmp_path_factory.mktemp("dist")
    build_fmu.build_all(out, verbose=False)
    return out
