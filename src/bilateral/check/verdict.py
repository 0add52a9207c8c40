"""The verdict of one testcase of a check (a requirement or a reference of a case): plain data that
pickles, shared by the runner (:mod:`bilateral.check.run`) and the reference comparison
(:mod:`bilateral.check.reference`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class Verdict:
    """One testcase: a requirement or a reference of a case."""

    case: str
    kind: str  # "requirement" | "reference" | "run"
    name: str
    passed: bool
    message: str  # one line: measured value, bound, window (or what moved)
    measured: Optional[float] = None
    bound: Optional[float] = None
    window: Optional[tuple] = None
    unit: Optional[str] = None
    plot: Optional[dict] = field(default=None, repr=False)  # what the report draws (failed ones)
