"""Not part of `make test` (`make test-foreign`): the native FMUs' C code on another architecture.

aarch64: the controller's sources/ and the C host linked into one static aarch64-linux-musl
executable (zig cc), run under qemu-user (qemu-aarch64), replaying the recorded closed loop: the
outputs equal the x86-64 host's, bit for bit (no FMA contraction, the same IEEE arithmetic; libm
differs: musl's pow/exp against glibc's, so a difference would show there first).
The win64 DLL is not run here (no Windows build of the C host yet; wine64 is not installed).  The
file is not named test_*.py on purpose: `make test` does not collect it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from native_host import FMI_HEADERS, HOST_SRC, Fmu, replay_lines, replay_results, run_host
from test_native_controller import OUTPUTS, recorded


@pytest.fixture(scope="module")
def cfmu(built_fmus, tmp_path_factory):
    return Fmu.open(built_fmus / "native" / "BilateralController.fmu", tmp_path_factory.mktemp("c"))


@pytest.mark.skipif(shutil.which("qemu-aarch64") is None, reason="qemu-user is not installed")
@pytest.mark.parametrize("params", [{}, {"preset": 2}], ids=["paper", "robust"])
def test_aarch64_under_qemu_equals_x86_64(cfmu, c_host, tmp_path, params):
    src = cfmu.unzipdir / "sources"
    exe = tmp_path / "host-aarch64"
    cmd = [sys.executable, "-m", "ziglang", "cc", "-target", "aarch64-linux-musl", "-static", "-std=c99", "-O2",
           "-ffp-contract=off", "-DBL_STATIC_FMU", "-D_POSIX_C_SOURCE=200809L", "-I", str(src), "-I",
           str(FMI_HEADERS), str(HOST_SRC), *map(str, sorted(src.glob("*.c"))), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    rows = recorded(True)
    lines = replay_lines(cfmu, params, rows, OUTPUTS)
    wrapper = tmp_path / "run-arm"
    wrapper.write_text(f"#!/bin/sh\nexec qemu-aarch64 {exe} \"$@\"\n")
    wrapper.chmod(0o755)
    arm = run_host(wrapper, lines, timeout=600)
    x86 = run_host(c_host, lines)
    assert arm.returncode == 0, arm.stderr
    a, b = np.array(replay_results(arm, OUTPUTS, cfmu)), np.array(replay_results(x86, OUTPUTS, cfmu))
    assert a.shape == b.shape and len(a) > 20
    print(f"\naarch64 (qemu) vs x86-64: {len(a)} samples, max |diff| = {np.abs(a - b).max():.3g}")
    assert np.array_equal(a, b), np.abs(a - b).max()

