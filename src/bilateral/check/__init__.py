"""``bilateral check``: co-simulation checks for CI (docs/check.md).

A checks file (TOML, :mod:`.checksfile`) lists cases: a system, a parameter set, overrides, the
run's times, coupling and engine, with **requirements** in a small parsed expression language
(:mod:`.expr`) and **references** (golden CSVs compared under fmpy's tube or abs/rel tolerances,
:mod:`.reference`).  :mod:`.run` runs and judges a case; :mod:`.outputs` writes the JUnit XML, the
Markdown summary and the HTML report; :mod:`.cli` is the command.
"""

from .checksfile import Case, ChecksFileError, load_checks
from .expr import ExprError, parse

__all__ = ["Case", "ChecksFileError", "load_checks", "ExprError", "parse"]
