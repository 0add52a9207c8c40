"""The step loops a run can take (``simulate_system(..., loop=...)``, ``bilateral simulate --loop``).

- ``compiled``: chunks of steps in the C engine (:mod:`.compiled`): FMI 2.0 co-simulation FMUs,
  no String values;
- ``generated``: Python source generated for the run (:mod:`.codegen`): every system;
- ``reference``: the step written plainly through fmpy (:mod:`.reference`).

All three give the same bits (tested).  Without a choice the compiled loop runs where it can,
the generated one elsewhere (a String connection or recorded String, no engine library and no
compiler to build it); a system with an FMI 3.0 FMU runs the reference loop (the others call FMI 2.0
entry points).  Light on purpose: the CLI's parser imports it.
"""

from __future__ import annotations

from typing import Optional

from .errors import CosimError

LOOPS = ("compiled", "generated", "reference")
#: the loop of a run that names none (None: the compiled one where it runs; a benchmark sets
#: "generated" for its baseline of the campaigns, which call the master without a loop)
DEFAULT = None


def choose_loop(plan, loop: Optional[str] = None) -> str:
    """The step loop a run takes: ``loop`` if given (CosimError if ``"compiled"`` cannot run the
    plan, naming why), else ``"compiled"`` where it can run the plan and ``"generated"`` where not."""
    loop = DEFAULT if loop is None else loop
    if loop is not None and loop not in LOOPS:
        raise CosimError(f"loop {loop!r}: expected one of {', '.join(LOOPS)}")
    if plan.system.fmi3:  # the compiled and generated loops call FMI 2.0 entry points
        if loop in ("compiled", "generated"):
            raise CosimError(f"--loop {loop} cannot run this system: it has FMI 3.0 FMUs (the reference loop runs them)")
        return "reference"
    if loop in ("generated", "reference"):
        return loop
    from . import compiled

    why = compiled.unsupported(plan) or compiled.available()
    if why is None:
        return "compiled"
    if loop == "compiled":
        raise CosimError(f"--loop compiled cannot run this system: {why}")
    return "generated"
