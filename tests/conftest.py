"""Shared fixtures: the FMUs are built once per test session."""

from __future__ import annotations

import os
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
    """A dist/ folder with every FMU, built by build_fmu.py exactly as a user builds it (the native
    edition in dist/native/ for linux64 only: the cross-compiled platforms have their own tests)."""
    import build_fmu

    out = tmp_path_factory.mktemp("dist")
    build_fmu.build_all(out, verbose=False, loop=False, native_platforms=("linux64",))  # the loop FMU: tests/test_loop_fmu.py
    return out


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """The plain C test host (tests/native/host.c), compiled with cc -Wall -Wextra -Werror."""
    from native_host import compile_host

    return compile_host(tmp_path_factory.mktemp("host") / "host")


# pythonfmu 0.7's library destructor reads freed memory at process exit (valgrind); a process
# that loaded FMUs aborts after all its work in about 1 run in 30.  The tests are over and
# reported by then: end the test process with its own exit status instead of that teardown.
_EXIT_STATUS = None


def pytest_sessionfinish(session, exitstatus):
    global _EXIT_STATUS
    _EXIT_STATUS = int(exitstatus)


def pytest_unconfigure(config):
    if _EXIT_STATUS is not None and os.environ.get("BILATERAL_TEST_HARD_EXIT", "1") == "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS)
