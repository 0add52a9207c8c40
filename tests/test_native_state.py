"""A saved FMU state is validated whole before it is taken (issue 28, item 1): the plain C host
(tests/native/host.c, `flip`) damages every byte of every native model's serialized state in turn,
deserializes it, sets it and steps.  With the checksum as saved every damaged block is refused by
fmi2DeSerializeFMUstate (fmi2Error, a reason) and the instance keeps its own state; with the
checksum made right again (a consistent but altered block) the models' validate hooks refuse
every index, offset and length out of range, and what is taken runs without a crash (under
AddressSanitizer and UBSan for a subset).  The loop FMU's sweep is in tests/test_loop_fmu.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from native_host import SANITIZER_ENV, Fmu, init_lines, run_host, sanitized_copy

H = 0.002
#: offsetof(SavedState, checksum) in native/core/bl_core.c; the header is 112 bytes
CHECKSUM_AT = 96
HEADER = 112
#: model, parameters: every native model, the controller's three presets (with an encoder FIFO)
CASES = {
    "MotorPlant": ("MotorPlant", {"coulomb": 0.05, "enc_noise_std": 1e-4, "meas_noise_std": 1e-3}),
    "TransportDelay": ("TransportDelay", {"D": 0.006}),
    "SignalSource": ("SignalSource", {"kind": 3, "amplitude": 0.5, "frequency": 2.0}),
    "paper": ("BilateralController", {"preset": 1, "encoder_delay": 1}),
    "robust": ("BilateralController", {"preset": 2, "encoder_delay": 1}),
    "adaptive": ("BilateralController", {"preset": 3, "encoder_delay": 2}),
}


@pytest.fixture(scope="module")
def fmus(built_fmus, tmp_path_factory):
    return {m: Fmu.open(built_fmus / "native" / f"{m}.fmu", tmp_path_factory.mktemp(m))
            for m in sorted({m for m, _ in CASES.values()})}


def sweep_lines(fmu: Fmu, params: dict, flips: list, steps: int = 10) -> list:
    """A run of `steps` steps, its state saved, then each `flip` line (mask, checksum offset, "stride [from [to]]")."""
    lines = init_lines(fmu, params, {}) + ["exit 0"] + [f"step 0 {k * H!r} {H!r}" for k in range(steps)]
    t = steps * H
    return lines + ["save 0 0"] + [f"flip 0 0 {mask} 3 {t!r} {H!r} {at} {stride}" for mask, at, stride in flips] + [
        "free 0"]


def sweep(host: Path, fmu: Fmu, params: dict, flips: list, env=None, timeout=120):
    ans = run_host(host, sweep_lines(fmu, params, flips), env=env, timeout=timeout)
    assert ans.returncode == 0, ans.stderr[-3000:]
    counts = [list(map(int, r.split())) for r in ans.results if len(r.split()) == 5]
    accepted = [int(line.split()[1]) for line in ans.stdout.splitlines() if line.startswith("accepted ")]
    return ans, counts, accepted


def state_block_at(fmu: Fmu) -> int:
    nv = len(fmu.vars)
    return HEADER + 8 * nv + ((nv + 7) & ~7)


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_flipped_bit_of_a_serialized_state_is_refused(c_host, fmus, case):
    """One bit flipped in each byte of the block (XOR 0x40, as the fuzzer did): deserialize refuses
    every one with fmi2Error and names the checksum; setting the original state again and stepping
    works (the instance kept its own state)."""
    model, params = CASES[case]
    ans, counts, accepted = sweep(c_host, fmus[model], params, [("0x40", -1, 1)])
    (size, refused_de, refused_set, taken, final), = counts
    assert size > HEADER and refused_de == size and refused_set == taken == 0 and accepted == [], ans.stdout[-2000:]
    assert final == 0
    assert any("deSerializeFMUstate: state refused" in m and "checksum" in m for s, _, m in ans.logs if s == 3)


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_consistent_but_altered_state_is_range_checked(c_host, fmus, case):
    """The same flips with the checksum made right again: no crash, the instance still works after,
    and every byte of the layer's header fields that matter (magic, sizes, mode, flags, times) is
    refused (sizes, mode, flags); for TransportDelay also its sample count and ring-buffer head."""
    model, params = CASES[case]
    # the controllers: every byte of the headers and the first 8 kB (the algorithm's header: its offsets, orders, sizes),
    # every 7th of the rest (histories, filter states: doubles)
    if model == "BilateralController":
        flips = [("0x40", CHECKSUM_AT, "1 0 8192"), ("0x40", CHECKSUM_AT, "7 8192")]
    else:
        flips = [("0x40", CHECKSUM_AT, 1), ("0x01", CHECKSUM_AT, 1)]
    ans, counts, accepted = sweep(c_host, fmus[model], params, flips)
    assert all(c[4] == 0 for c in counts)
    # magic, GUID hash, sizes, mode; first-step, built and dirty flags; padding and reserved fields
    # (a stop time defined, a retune flag with nothing to retune, a time moved are harmless)
    header = set(range(0, 36)) | set(range(40, 52)) | set(range(56, 64)) | set(range(CHECKSUM_AT + 8, HEADER))
    assert not header & set(accepted), sorted(header & set(accepted))
    if model == "TransportDelay":
        at = state_block_at(fmus[model])
        # DelayHeader: cfg (D, h, initial), n, head: every flip of n, every flip of head but its lowest
        # bits (head 0 -> 1 of n = 3 is in range: harmless) is refused
        index_bytes = set(range(at + 24, at + 32)) | set(range(at + 33, at + 40))
        assert not index_bytes & set(accepted), sorted(index_bytes & set(accepted))
        assert any("ring-buffer head is out of range" in m for _, _, m in ans.logs)


@pytest.mark.parametrize("case", ["TransportDelay"])
def test_altered_states_run_clean_under_address_and_undefined_sanitizers(asan_host, fmus, case, tmp_path):
    """The altered-state sweep (checksum made right) with the FMU's sources and the host built with
    -fsanitize=address,undefined, the fast subset: every byte of TransportDelay (the fuzzer's crash
    site, its ring buffer), two bits each; no report.  (The other models and the loop are swept in the
    plain host above, where an access out of the block crashes; building the controller with the
    sanitizers takes half a minute: its every byte was swept so by hand, see the issue's report.)"""
    model, params = CASES[case]
    fmu = sanitized_copy(fmus[model], tmp_path)
    ans, counts, _ = sweep(asan_host, fmu, params, [("0x40", CHECKSUM_AT, 1), ("0x80", CHECKSUM_AT, 1)],
                           env=SANITIZER_ENV, timeout=300)
    assert "runtime error" not in ans.stderr and "AddressSanitizer" not in ans.stderr, ans.stderr[-3000:]
    assert len(counts) == 2 and all(c[4] == 0 for c in counts) and ans.allocs == 0


def test_a_refused_state_leaves_the_instance_as_it_was(c_host, fmus):
    """After the whole sweep of refused blocks the instance steps on from its own state: its next
    outputs equal those of the same run without the sweep, bit for bit."""
    fmu = fmus["TransportDelay"]
    base = init_lines(fmu, {"D": 0.006}, {"u": 1.0}) + ["exit 0"] + [f"step 0 {k * H!r} {H!r}" for k in range(4)]
    plain = run_host(c_host, base + [f"step 0 {4 * H!r} {H!r}", f"getr 0 {fmu.vr('y')}", "free 0"])
    swept = run_host(c_host, base + ["save 0 0", f"flip 0 0 0x40 0 {4 * H!r} {H!r} -1", f"getr 0 {fmu.vr('y')}",
                                     "free 0"])
    size, refused, _, taken, final = map(int, swept.results[-3].split())
    assert refused == size and taken == 0 and final == 0
    assert plain.results[-2] == swept.results[-2]


def test_a_state_damaged_in_memory_is_refused_by_set(c_host, fmus):
    """setFMUstate checks the whole block too (a host may write into getFMUstate's block): a value
    byte changed in memory is refused with fmi2Error and the reason; the instance steps on from its
    own state (the same outputs as without the attempt)."""
    fmu = fmus["BilateralController"]
    at = HEADER + 8 * fmu.vr("u_s") + 3
    base = init_lines(fmu, {}, {"y_s": 0.1}) + ["exit 0", f"step 0 0.0 {H!r}", "save 0 0"]
    tail = [f"step 0 {H!r} {H!r}", f"getr 0 {fmu.vr('u_s')} {fmu.vr('u_I')}", "free 0"]
    plain = run_host(c_host, base + tail)
    poked = run_host(c_host, base + [f"poke 0 0 {at} 0x40", "restore 0 0"] + tail)
    assert poked.results[-5:-3] == ["poked", "3"], poked.results
    assert any(m.startswith("setFMUstate: state refused") and "checksum" in m for _, _, m in poked.logs), poked.logs
    assert plain.results[-2] == poked.results[-2]


def test_delay_bounds_are_declared_once_and_set_up_fast(c_host, fmus, built_fmus):
    """Issue 28, item 9: the paper preset's set-up is quadratic in `delay` (38.6 s at 1e5 samples)
    and TransportDelay took D = 1e6 s (3.9 GB).  Both are bounded in their parameter declarations
    (bilateral.parameters.sampled.MAX_DELAY_SAMPLES, bilateral.parameters.delay.MAX_D), which give the
    modelDescription's max (both editions) and the native range check: one past the bound is refused
    at the set with the bound, and the paper preset at the bound initializes in well under a second."""
    import time
    import zipfile

    from bilateral.parameters.delay import MAX_D
    from bilateral.parameters.sampled import MAX_DELAY_SAMPLES

    for edition in (built_fmus, built_fmus / "native"):
        with zipfile.ZipFile(edition / "BilateralController.fmu") as z:
            assert f'name="delay"' in (md := z.read("modelDescription.xml").decode())
            assert f'max="{MAX_DELAY_SAMPLES}"' in md.split('name="delay"', 1)[1].split("/>", 1)[0]
        with zipfile.ZipFile(edition / "TransportDelay.fmu") as z:
            md = z.read("modelDescription.xml").decode()
            assert f'max="{MAX_D}"' in md.split('name="D"', 1)[1].split("/>", 1)[0]
    ctl, td = fmus["BilateralController"], fmus["TransportDelay"]
    ans = run_host(c_host, init_lines(ctl, {}, {}) + [f"seti 0 {ctl.vr('delay')} {MAX_DELAY_SAMPLES + 1}",
                                                      f"seti 0 {ctl.vr('encoder_delay')} {MAX_DELAY_SAMPLES + 1}",
                                                      "free 0", *init_lines(td, {}, {}, 1),
                                                      f"setr 1 {td.vr('D')} {MAX_D * 2}", "free 1"])
    assert [r for r in ans.results if r in ("0", "3")] == ["0", "0", "3", "3", "0", "0", "3"], ans.results
    msgs = [m for s, _, m in ans.logs if s == 3]
    assert msgs == [f"delay = {MAX_DELAY_SAMPLES + 1} refused: must be <= {MAX_DELAY_SAMPLES}",
                    f"encoder_delay = {MAX_DELAY_SAMPLES + 1} refused: must be <= {MAX_DELAY_SAMPLES}",
                    f"D = {MAX_D * 2!r} refused: must be <= {MAX_D!r}"], msgs
    t0 = time.perf_counter()
    ans = run_host(c_host, init_lines(ctl, {"preset": 1, "delay": MAX_DELAY_SAMPLES}, {}) + ["exit 0", "free 0"])
    took = time.perf_counter() - t0
    assert ans.results[-2] == "0" and took < 1.0, (ans.results, took)
