"""Documentation generated from a built FMU, so that it never drifts from the FMU.

``python -m bilateral.build.docs dist/BilateralController.fmu docs/variables.md``
rewrites the variable table of docs/variables.md (between the markers
``<!-- variables:BilateralController:start -->`` and ``...:end -->``) from the
FMU's modelDescription.xml; a test fails when the committed table differs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path


_COEFFICIENT = re.compile(r"coefficient of z\^-(\d+)")


def _rows(md):
    """(name, causality, variability, unit, start, description), coefficient blocks collapsed.

    A coefficient block is a run of parameters ``<stem>_<k>`` whose description says "coefficient of
    z^-<k>"; its start column lists the values when they are short, else says how many there are.
    """
    units = {}
    for t in md.typeDefinitions:
        units[t.name] = getattr(t, "unit", None)
    rows = []
    blocks: dict = {}
    for v in md.modelVariables:
        unit = v.unit or (units.get(v.declaredType.name) if v.declaredType is not None else None) or ""
        start = "" if v.start is None else str(v.start)
        m = re.fullmatch(r"(.*_)(\d+)", v.name)
        c = _COEFFICIENT.search(v.description or "")
        if m and c and c.group(1) == m.group(2) and v.causality == "parameter":
            key = m.group(1)
            if key in blocks:
                blocks[key][1].append(int(m.group(2)))
                blocks[key][2].append(start)
                continue
            blocks[key] = [len(rows), [int(m.group(2))], [start]]
        rows.append([v.name, v.causality, v.variability, unit, start, (v.description or "").replace("|", "\\|")])
    for key, (i, idx, starts) in blocks.items():
        if len(idx) > 1:
            rows[i][0] = f"{key}{min(idx)} … {key}{max(idx)}"
            values = ", ".join(starts)
            rows[i][4] = values if len(values) <= 48 else f"({len(idx)} values in the modelDescription)"
            rows[i][5] = _COEFFICIENT.sub(f"coefficients of z^-{min(idx)} … z^-{max(idx)}", rows[i][5])
    return rows


def variables_table(fmu) -> str:
    """A Markdown table of the FMU's variables: name, causality, variability, unit, start, description."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    lines = ["| name | causality | variability | unit | start | description |", "|---|---|---|---|---|---|"]
    order = {"input": 0, "output": 1, "parameter": 2}
    for r in sorted(_rows(md), key=lambda r: order.get(r[1], 3)):
        lines.append("| " + " | ".join(f"`{r[0]}`" if i == 0 else r[i] for i in range(6)) + " |")
    return "\n".join(lines)


def markers(model: str) -> tuple[str, str]:
    return f"<!-- variables:{model}:start -->", f"<!-- variables:{model}:end -->"


def replace_between(text: str, start: str, end: str, body: str) -> str:
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"markers {start} / {end} not found")
    return text[: i + len(start)] + "\n" + body + "\n" + text[j:]


def update(fmu, page) -> bool:
    """Rewrite the table in the Markdown file ``page``; return True when it changed."""
    from fmpy import read_model_description

    model = read_model_description(str(fmu)).modelName
    text = Path(page).read_text()
    new = replace_between(text, *markers(model), variables_table(fmu))
    if new != text:
        Path(page).write_text(new)
        return True
    return False


if __name__ == "__main__":
    changed = update(sys.argv[1], sys.argv[2])
    print(f"{sys.argv[2]}: {'updated' if changed else 'up to date'}")
