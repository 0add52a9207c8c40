"""Every exit code of every ``bilateral`` command, from the constants the commands return.

    python -m bilateral.check.exit_codes      # the Markdown table of the README's "Exit codes"

tests/test_check.py holds the README's table equal to :func:`markdown_table`.
"""

from __future__ import annotations

from bilateral.check import cli as _check
from bilateral.cosim import cli as _simulate
from bilateral.sweep import cli as _sweep

#: any command: argparse's usage error, and a user error caught by bilateral.cli.main
USAGE = 2
SIGNALS = "128 + N"


def table() -> list:
    """[(command, code, meaning)] in command order."""
    rows = [(cmd, str(USAGE), "a bad option or argument (argparse's usage message), or a missing or bad "
             "input file: one line `bilateral: error: …`") for cmd in ("evaluate", "report")]
    rows += [("evaluate", "0", "the table (or `--json`) is printed"),
             ("report", "0", "the report, metrics and figures are written")]
    rows += [
        ("simulate", "0", "done"),
        ("simulate", str(_simulate.EXIT_INPUT), "bad input: SSP, SSV, names, values, options, an output that must "
         "not be written or that another run holds"),
        ("simulate", str(_simulate.EXIT_FMU), "an FMU returned fmi2Discard, fmi2Error or fmi2Fatal"),
        ("simulate", str(_simulate.EXIT_DIVERGED), "diverged: a `status` output became non-zero"),
        ("simulate", SIGNALS, f"stopped by signal N (SIGINT {_simulate.EXIT_INTERRUPTED}, SIGTERM 143, SIGHUP 129); "
         "the rows so far are written, marked truncated"),
        ("sweep", "0", "the campaign finished (diverged or failed samples are rows of the table)"),
        ("sweep", str(_sweep.EXIT_INPUT), "bad input: campaign file, SSP, names, options"),
        ("sweep", SIGNALS, f"stopped by signal N (SIGINT {_sweep.EXIT_INTERRUPTED}); the journal keeps every "
         "finished sample: the same command resumes"),
    ]
    rows += [("check", str(code), meaning) for code, meaning in _check.EXIT_CODES.items()]
    rows += [("identify", "0", "the fit is printed (and the plant file, the figure written)"),
             ("identify", str(USAGE), "bad input, one line: an FMU without the named variables, data with gaps, "
              "too short or constant, a fit that is not a motor (unstable, no integrator, buried in noise); "
              "nothing is written"),
             ("design", "0", "the set and its report are written"),
             ("design", str(USAGE), "bad input or a spec that cannot be met, one line saying what to change "
              "(a corner of the range no design serves, a band too high for dt, a delay too long); nothing is "
              "written")]
    order = ["evaluate", "simulate", "sweep", "report", "check", "identify", "design"]
    return sorted(rows, key=lambda r: (order.index(r[0]), r[1] == SIGNALS, int(r[1]) if r[1].isdigit() else 999))


def markdown_table() -> str:
    lines = ["| command | exit code | meaning |", "|---|---|---|"]
    lines += [f"| `bilateral {cmd}` | {code} | {meaning} |" for cmd, code, meaning in table()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(markdown_table(), end="")
