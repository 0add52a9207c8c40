"""Designs are data: the committed results of the project's kernel-dependent design computations.

An H-infinity synthesis (SB10DD and a gamma bisection), a Riccati solve (``dlqe``/``dlqr``) or a
minimal realisation runs on the linear-algebra kernel the machine's OpenBLAS picks at run time
(``OPENBLAS_CORETYPE``): the same inputs give other last bits on another CPU, and where a bisection
step flips, other coefficients by ~1 %.  So a design the project ships -- in a parameter set, an
FMU's start values, a README figure -- is not recomputed where it is used.  It is computed once by
``python -m bilateral.designs write``, committed in ``data/<kind>.json`` (its inputs, its result,
its figures of merit), and read from there; ``python -m bilateral.designs verify`` re-synthesises
every committed design on this machine and checks that it still means what it says (docs/designs.md).

This module is the store only and knows nothing of control (which designs ship and how they are verified is
:mod:`bilateral.shipped_designs`, a design-time tool above the project): each design function
(:func:`bilateral.sim.scenarios.rdob_design`, :func:`bilateral.control.robust.axis_rdob`,
:func:`bilateral.control.lqg.lqg_design`) asks :func:`design` with its kind, its inputs and how to
synthesise, encode and decode its result.  Inputs that match a committed record give the committed
result; other inputs (an integrator's own motor, a campaign's design parameter) are synthesised on
the spot, as a design tool would.  :func:`committed_only` turns that fallback into an error, which
the build and the tests of the shipped artefacts use.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any, Callable, Iterator, TypeVar

DATA = Path(__file__).resolve().parent / "data"
"""One ``<kind>.json`` per kind of design: ``{"kind", "records": [{"inputs", "result", "merit", "provenance"}]}``."""

T = TypeVar("T")


class DesignMissing(LookupError):
    """A design was asked for that is not committed, while only committed designs are allowed."""


def key(inputs: dict) -> str:
    """The canonical text of a design's inputs: sorted keys, floats as ``repr`` (exact)."""
    return json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)


class _State:
    """The process's view of the store: loaded kinds, the committed-only switch, the recorder."""

    def __init__(self):
        self.loaded: dict[str, dict[str, dict]] = {}
        self.committed_only = 0
        self.recorder: list | None = None
        self.fresh = False
        self.memo: dict[tuple[str, str], Any] = {}  # (kind, key) -> the design object already made


_STATE = _State()  # one store per process, like an import cache


def records(kind: str, data: Path = DATA) -> dict[str, dict]:
    """``{key(inputs): record}`` of one kind, as committed (empty if none is)."""
    if data != DATA:
        return _read(kind, data)
    if kind not in _STATE.loaded:
        _STATE.loaded[kind] = _read(kind, data)
    return _STATE.loaded[kind]


def _read(kind: str, data: Path) -> dict[str, dict]:
    path = Path(data) / f"{kind}.json"
    if not path.is_file():
        return {}
    doc = json.loads(path.read_text())
    if doc.get("kind") != kind:
        raise ValueError(f"{path}: kind {doc.get('kind')!r}, expected {kind!r}")
    return {key(r["inputs"]): r for r in doc["records"]}


def write(kind: str, recs: list[dict], data: Path = DATA) -> Path:
    """Write one kind's records (sorted by their inputs' key, one float per JSON number, exact)."""
    path = Path(data) / f"{kind}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    ordered = sorted(recs, key=lambda r: key(r["inputs"]))
    path.write_text(json.dumps({"kind": kind, "records": ordered}, indent=1, allow_nan=False) + "\n")
    _STATE.loaded.pop(kind, None)
    _STATE.memo = {mk: v for mk, v in _STATE.memo.items() if mk[0] != kind}
    return path


def design(kind: str, inputs: dict, synthesise: Callable[[], T], encode: Callable[[T], dict],
           decode: Callable[[dict], T]) -> T:
    """The design of ``kind`` for ``inputs``: the committed one if there is one, else ``synthesise()``.

    ``encode(result)`` gives the JSON-able result a record keeps; ``decode(record["result"])`` rebuilds it.
    """
    k = key(inputs)
    if _STATE.recorder is not None:
        rec = None if _STATE.fresh else records(kind).get(k)
        result = decode(rec["result"]) if rec is not None else synthesise()
        _STATE.recorder.append((kind, inputs, rec if rec is not None else encode(result)))
        return result
    rec = records(kind).get(k)
    if rec is None and _STATE.committed_only:
        raise DesignMissing(f"no committed {kind} design for {k}: run `python -m bilateral.designs write` "
                            f"after an intentional change of a design's inputs (docs/designs.md)")
    if (kind, k) in _STATE.memo:
        return _STATE.memo[kind, k]
    result = decode(rec["result"]) if rec is not None else synthesise()
    _STATE.memo[kind, k] = result
    return result


@contextlib.contextmanager
def committed_only() -> Iterator[None]:
    """Within: a design that is not committed raises :class:`DesignMissing` instead of being synthesised."""
    _STATE.committed_only += 1
    try:
        yield
    finally:
        _STATE.committed_only -= 1


@contextlib.contextmanager
def recording(fresh: bool = False) -> Iterator[list]:
    """Within: every design asked for is appended to the list as ``(kind, inputs, committed record or encoded
    result)`` -- how ``python -m bilateral.designs write`` finds the designs the project ships.  A committed
    design is taken as it is, any other synthesised; ``fresh``: every one synthesised afresh."""
    before = _STATE.recorder, _STATE.fresh
    _STATE.recorder, _STATE.fresh = [], fresh
    try:
        yield _STATE.recorder
    finally:
        _STATE.recorder, _STATE.fresh = before


def floats(xs: Any) -> list:
    """A nested sequence of numbers as plain lists of floats (JSON-able, exact)."""
    if isinstance(xs, (list, tuple)) or hasattr(xs, "tolist"):
        return [floats(x) for x in (xs.tolist() if hasattr(xs, "tolist") else xs)]
    return float(xs)
