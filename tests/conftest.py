"""Shared fixtures: the FMUs are built once per test run (once in all, under pytest-xdist too)."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import sys
from pathlib import Path

import pytest

from bilateral.fmi.preload import before_fmu

# fmpy.simulate_fmu and other direct FMU loads in the tests: slycot first (see bilateral/fmi/preload.py)
before_fmu()

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def built_once(tmp_path_factory, name: str, build) -> Path:
    """The folder ``name`` filled by ``build(folder)`` once per test run.  Under pytest-xdist
    (`make test`) the workers of one run share the parent of their base temporary directories: the
    first worker builds under a file lock, the others wait and use its folder."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        out = tmp_path_factory.mktemp(name)
        build(out)
        return out
    root = tmp_path_factory.getbasetemp().parent
    out, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not done.exists():
            shutil.rmtree(out, ignore_errors=True)  # what a failed build left
            out.mkdir()
            build(out)
            done.touch()
    return out


def file_digests(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file under ``folder``."""
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def _manifest(dist: Path) -> Path:
    return dist.with_name(f"{dist.name}.manifest.json")


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory) -> Path:
    """The runs' cache of extracted FMUs (bilateral.cosim.fmucache) in this test run's temporary
    folder, not the user's (the processes the tests start inherit it); an explicit
    ``BILATERAL_FMU_CACHE`` is kept."""
    if "BILATERAL_FMU_CACHE" not in os.environ:
        os.environ["BILATERAL_FMU_CACHE"] = str(tmp_path_factory.mktemp("fmu-cache"))
    return Path(os.environ["BILATERAL_FMU_CACHE"])


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> Path:
    """A dist/ folder with every FMU, built by build_fmu.py exactly as a user builds it (the native
    edition in dist/native/ for linux64 only, the shipped kind of binary: zig against glibc 2.17;
    the other platforms have their own tests).  What the build wrote is recorded beside it
    (:func:`built_manifest`): tests add files to the folder (the loop FMU, archives of their own)."""
    from bilateral.build import dist

    def build(out: Path) -> None:
        dist.build_all(out, verbose=False, loop=False, native_platforms=("linux64",))
        _manifest(out).write_text(json.dumps(file_digests(out), indent=1))

    # the loop FMU: loop_fmu below
    return built_once(tmp_path_factory, "dist", build)


@pytest.fixture(scope="session")
def built_manifest(built_fmus) -> dict[str, str]:
    """``{relative path: sha256}`` of what the build of :func:`built_fmus` wrote, as it wrote it."""
    return json.loads(_manifest(built_fmus).read_text())


@pytest.fixture(scope="session")
def loop_fmu(built_fmus, tmp_path_factory) -> Path:
    """dist/BilateralLoop.fmu (and dist/BilateralLoop/<set>.txt) beside the session's FMUs, built once
    from ``built_fmus/native`` for linux64, as build_fmu.py builds it: every test that needs the loop FMU
    finds it there, whichever worker runs it."""
    from bilateral.build import dist

    built_once(tmp_path_factory, "loop", lambda _: dist.build_loop_fmu(
        built_fmus, verbose=False, platforms=("linux64",)))
    return built_fmus / "BilateralLoop.fmu"


@pytest.fixture(scope="session")
def face_module():
    """The controller's pythonfmu face script (fmu_src/bilateral_controller.py) as a module."""
    sys.path.insert(0, str(ROOT / "fmu_src"))
    try:
        import bilateral_controller
    finally:
        sys.path.remove(str(ROOT / "fmu_src"))
    return bilateral_controller


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """The plain C test host (tests/native/host.c), compiled with cc -Wall -Wextra -Werror."""
    from native_host import compile_host

    return built_once(tmp_path_factory, "host", lambda out: compile_host(out / "host")) / "host"


@pytest.fixture(scope="session")
def asan_host(tmp_path_factory) -> Path:
    """The same host built with -fsanitize=address,undefined (native_host.SANITIZE), once for every
    sanitizer test."""
    from native_host import SANITIZE, compile_host

    return built_once(tmp_path_factory, "host-asan", lambda out: compile_host(out / "host-asan", SANITIZE)) / "host-asan"


def pytest_addoption(parser):
    parser.addoption("--quick", action="store_true",
                     help="the quick tier (make check): no slow test and no test that needs a fixture "
                          "built once per file or per run (they build FMUs or run co-simulations), "
                          "plus the tests marked smoke")


#: conftest's session fixtures that build something (its other fixtures and pytest's are cheap)
_BUILDS = {"built_fmus", "loop_fmu", "c_host", "asan_host"}
#: conftest's session fixtures that every test takes and that build nothing (autouse)
_CHEAP = {"fmu_cache"}


def _quick(item) -> bool:
    if item.get_closest_marker("smoke"):
        return True
    if item.get_closest_marker("slow"):
        return False
    info = getattr(item, "_fixtureinfo", None)
    defs = [d for ds in (info.name2fixturedefs.values() if info else ()) for d in ds]
    return not any(d.argname in _BUILDS or (d.scope != "function" and "tests" in str(d.baseid)
                                            and d.argname not in _CHEAP) for d in defs)


def pytest_collection_modifyitems(session, config, items):
    """``--quick``: keep the quick tier.  Under pytest-xdist (`make test`, one file per worker): the
    files with a slow test first, so that no long file starts last while the other workers have run
    out of work.  Stable: the order inside a file is kept."""
    if config.getoption("--quick"):
        config.hook.pytest_deselected(items=[item for item in items if not _quick(item)])
        items[:] = [item for item in items if _quick(item)]
    if "PYTEST_XDIST_WORKER" in os.environ:
        slow = {item.path for item in items if item.get_closest_marker("slow")}
        items.sort(key=lambda item: item.path not in slow)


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
