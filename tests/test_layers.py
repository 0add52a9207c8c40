"""One direction everywhere (issue 26): the import graph of src/bilateral, read from its source.

Every import of a bilateral module is an edge -- at the top of a module or inside a function (a
function-level import is still a dependency; it only defers it).  The parts of bilateral (its
subpackages and top-level modules) sit in :data:`LAYERS`, lowest first: a part imports only from the
layers below its own, so no two parts import each other and nothing climbs back up.  A
``python -m`` entry module (``__main__.py``) is a command, not part of its package's layer: it may
import any part, and no module may import it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

LAYERS = (
    ("cosim", "parameters"),  # the generic SSP engine (it imports nothing of bilateral); the declarations
    ("plants",),  # the plant models
    ("designs",),  # the committed design store: data that control reads
    ("control",),  # the paper's math and the presets' designs
    ("sim",),  # the plain-Python closed loop, scenarios, benches, metrics
    ("fmi",),  # the FMU faces' layer and the controller presets' FMU mapping
    ("project",),  # the project's SSP: parameter sets, the archive, records
    ("sweep", "shipped_designs", "build"),  # campaigns over the SSP; which designs ship and their
    # verification; the artefact builders (FMUs, the loop FMU, the archives)
    ("check",),  # `bilateral check`
    ("retarget",),  # `bilateral identify`, `bilateral design`
    ("report",),  # `bilateral report`
    ("cli",),  # `bilateral`
)
"""Lowest first; the parts of one layer do not import each other."""

PENDING: dict = {}
"""Modules whose imports are not checked yet, each with why: a stopgap that fails once the module is gone."""


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / "bilateral").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _known(name: str) -> str:
    """The module ``name`` is, or the one that defines it: ``bilateral.sim.bench.run`` -> ``bilateral.sim.bench``."""
    while name not in MODULES:
        name = name.rpartition(".")[0]
    return name


def imports(module: str) -> list[tuple[int, str]]:
    """``[(line, bilateral module)]`` that ``module`` imports, anywhere in it.  ``from P import n`` counts
    as an import of ``P.n`` where that is a module, else of ``P``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        out += [(node.lineno, _known(n)) for n in names if n == "bilateral" or n.startswith("bilateral.")]
    return [(line, n) for line, n in out if n not in ("bilateral", module)]


def part(module: str) -> str:
    """The part of bilateral a module belongs to: ``bilateral.sim.bench`` -> ``sim``."""
    return module.split(".")[1]


def _is_entry(module: str) -> bool:
    return module.rpartition(".")[2] == "__main__"


def _layer(p: str) -> int:
    return next(i for i, names in enumerate(LAYERS) if p in names)


def _edges() -> list[tuple[str, int, str]]:
    return [(m, line, t) for m in MODULES if m != "bilateral" and m not in PENDING for line, t in imports(m)]


def test_the_reader_sees_what_the_source_imports():
    """The graph is read the way Python resolves the imports: absolute, relative, ``from`` a package."""
    got = {t for _, t in imports("bilateral.project.records")}
    assert {"bilateral.sim.closed_loop", "bilateral.project.parameter_sets"} <= got  # absolute, relative
    assert "bilateral.cosim" in got  # a function-level ``from bilateral.cosim import ...``
    assert "bilateral.sim.bench" in {t for _, t in imports("bilateral.shipped_designs")}  # from a package
    assert "bilateral.check.expr" in {t for _, t in imports("bilateral.check.checksfile")}  # from . import expr


def test_every_part_is_in_one_layer():
    declared = [p for names in LAYERS for p in names]
    assert len(declared) == len(set(declared))
    parts = {part(m) for m in MODULES if m != "bilateral" and not _is_entry(m)}
    assert sorted(parts - set(declared)) == [], "place every new part of bilateral in LAYERS"
    assert sorted(set(declared) - parts) == [], "LAYERS names a part that does not exist"
    gone = [m for m in PENDING if m not in MODULES]
    assert gone == [], f"remove {gone} from PENDING: gone, so checked like any other module"


def test_every_import_goes_down_a_layer():
    """No part imports from its own layer's other parts or from a layer above (its own modules aside)."""
    up = [f"{m}:{line} imports {t}" for m, line, t in _edges()
          if not _is_entry(m) and part(m) != part(t) and _layer(part(t)) >= _layer(part(m))]
    assert up == []


def test_no_module_imports_a_command():
    assert [f"{m}:{line} imports {t}" for m, line, t in _edges() if _is_entry(t)] == []


def _cycles(graph: dict[str, set]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    out = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                out.append(sorted(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_between_modules_or_between_packages():
    """Also inside a part (sweep's runner and summary once imported each other), commands aside."""
    edges = [(m, t) for m, _, t in _edges() if not _is_entry(m)]
    modules: dict[str, set] = {}
    packages: dict[str, set] = {}
    for m, t in edges:
        modules.setdefault(m, set()).add(t)
        if part(m) != part(t):
            packages.setdefault(part(m), set()).add(part(t))
    assert _cycles(modules) == []
    assert _cycles(packages) == []


@pytest.mark.parametrize("planted", [("bilateral.control.hinf", "bilateral.sim.bench"),
                                     ("bilateral.sim.metrics", "bilateral.sweep.campaign")])
def test_an_upward_import_is_caught(planted, monkeypatch):
    """The check fails on an edge that climbs (as control -> designs' catalogue and sim -> sweep once did)."""
    source, target = planted
    real = imports
    monkeypatch.setitem(globals(), "imports", lambda m: real(m) + ([(1, target)] if m == source else []))
    with pytest.raises(AssertionError):
        test_every_import_goes_down_a_layer()
