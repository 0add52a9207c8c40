"""``make check``'s tier (tests/conftest.py ``--quick``) keeps the unit tests: an autouse session fixture
(the FMU cache's) once made it deselect every test, and ``make test`` runs everything, so only this test
would notice."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_quick_tier_keeps_the_unit_tests_and_drops_the_builds():
    files = ["tests/test_parameters.py", "tests/test_native_state.py"]  # unit tests; a file of FMU builds
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "--quick", "-p", "no:xdist",
                          "-p", "no:cacheprovider", *files], capture_output=True, text=True, cwd=ROOT)
    kept = {line.split("::")[0] for line in out.stdout.splitlines() if "::" in line}
    assert "tests/test_parameters.py" in kept, out.stdout[-2000:]
    counts = re.search(r"(\d+)/(\d+) tests collected \((\d+) deselected\)", out.stdout)
    assert counts, out.stdout[-2000:]
    kept_n, total, deselected = map(int, counts.groups())
    assert 0 < kept_n < total and deselected > 0
