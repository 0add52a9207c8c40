"""The full damaged-state sweep under AddressSanitizer + UBSan (issue 28, item 1): every byte of every
native model's serialized state (MotorPlant, TransportDelay, SignalSource, BilateralController with
presets 1/2/3, BilateralLoop), three single-bit masks, the checksum made right again (a consistent but
altered block) -- the models' validate hooks must refuse what the steps cannot run.  The tests run a
fast subset (tests/test_native_state.py); this is the whole of it, a few minutes.

    python benchmarks/fuzz_states.py dist        # after `python build_fmu.py --out dist`

Prints per case the state size, the blocks refused by deserialize, by setFMUstate, taken, and any
sanitizer report; exit 1 on a report or a crash."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from native_host import SANITIZE, SANITIZER_ENV, Fmu, compile_host, init_lines, run_host, sanitized_copy  # noqa: E402
from test_native_state import CASES, CHECKSUM_AT, H  # noqa: E402


def main(dist: Path) -> int:
    tmp = Path(tempfile.mkdtemp(prefix="bl_fuzz_states_"))
    host = compile_host(tmp / "host-asan", SANITIZE)
    cases = [(f"native/{m}.fmu", p, name) for name, (m, p) in CASES.items()] + [("BilateralLoop.fmu", {}, "loop")]
    bad = 0
    for path, params, name in cases:
        folder = tmp / name
        fmu = sanitized_copy(Fmu.open(dist / path, folder), folder)
        lines = init_lines(fmu, params, {}) + ["exit 0"] + [f"step 0 {k * H!r} {H!r}" for k in range(10)]
        lines += ["save 0 0"] + [f"flip 0 0 {m} 3 {10 * H!r} {H!r} {CHECKSUM_AT}" for m in ("0x40", "0x01", "0x80")]
        ans = run_host(host, lines + ["free 0"], env=SANITIZER_ENV, timeout=3600)
        report = "AddressSanitizer" in ans.stderr or "runtime error" in ans.stderr or ans.returncode != 0
        bad += report
        print(name, [r for r in ans.results if len(r.split()) == 5], "REPORT" if report else "clean", flush=True)
        if report:
            print(ans.stderr[-3000:])
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "dist")))
