"""The Gauss-Seidel stepping order of a system's components, and the algebraic loops that forbid one."""

from __future__ import annotations

from typing import Optional

from .errors import AlgebraicLoopError, CosimError
from .ssp import COUPLINGS

DP_LIMIT = 10  # exact minimum-backward-edge ordering up to this many components


def check_coupling(coupling: str) -> str:
    """``coupling`` if the master steps that scheme, else CosimError."""
    if coupling not in COUPLINGS:
        raise CosimError(f"coupling {coupling!r}: expected {' or '.join(COUPLINGS)}")
    return coupling


def _find_cycle(n: int, succ: list) -> Optional[list]:
    color = [0] * n
    stack: list = []

    def dfs(u):
        color[u] = 1
        stack.append(u)
        for v in sorted(succ[u]):
            if color[v] == 1:
                return stack[stack.index(v):] + [v]
            if color[v] == 0:
                r = dfs(v)
                if r:
                    return r
        stack.pop()
        color[u] = 2
        return None

    for u in range(n):
        if color[u] == 0:
            r = dfs(u)
            if r:
                return r
    return None


def gauss_seidel_order(components: list, connections: list) -> list:
    """The Gauss-Seidel stepping order.

    Constraint: a connection into an input with direct feedthrough (per the
    destination's ModelStructure/Outputs dependencies) must go forward (its
    source steps first).  Objective: the fewest backward connections (each
    adds one sample of delay); ties go to the SSD's component order (the
    lexicographically smallest order).  A cycle of feedthrough connections is
    a true algebraic loop: refused with AlgebraicLoopError.
    """
    n = len(components)
    index = {id(c): i for i, c in enumerate(components)}
    ft_pred = [0] * n  # bitmask of components that must step before
    ft_succ = [set() for _ in range(n)]
    into = [dict() for _ in range(n)]  # into[v][u] = number of connections u -> v (u != v)
    ft_conns: dict = {}
    for conn in connections:
        u, v = index[id(conn.src)], index[id(conn.dst)]
        if conn.feedthrough:
            ft_conns.setdefault((u, v), conn)
            if u == v:
                _algebraic_loop([u, u], components, ft_conns)
            ft_pred[v] |= 1 << u
            ft_succ[u].add(v)
        if u != v:
            into[v][u] = into[v].get(u, 0) + 1
    cycle = _find_cycle(n, ft_succ)
    if cycle:
        _algebraic_loop(cycle, components, ft_conns)

    def cost_of(v: int, placed: int) -> int:
        # connections into v from components not yet placed become backward edges
        return sum(k for u, k in into[v].items() if not (placed >> u) & 1)

    if n <= DP_LIMIT:
        best = {0: (0, ())}
        for mask in range(1 << n):
            cur = best.get(mask)
            if cur is None:
                continue
            cost, order = cur
            for v in range(n):
                if (mask >> v) & 1 or (ft_pred[v] & ~mask):
                    continue
                nm = mask | (1 << v)
                cand = (cost + cost_of(v, nm), order + (v,))
                old = best.get(nm)
                if old is None or cand < old:
                    best[nm] = cand
        order = best[(1 << n) - 1][1]
    else:
        placed, order = 0, []
        for _ in range(n):
            eligible = [v for v in range(n) if not (placed >> v) & 1 and not (ft_pred[v] & ~placed)]
            v = min(eligible, key=lambda v: (cost_of(v, placed | (1 << v)), v))
            placed |= 1 << v
            order.append(v)
    return [components[i] for i in order]


def _algebraic_loop(cycle: list, components: list, ft_conns: dict):
    names = [components[i].name for i in cycle[:-1]]
    hops = []
    for a, b in zip(cycle, cycle[1:]):
        c = ft_conns[(a, b)]
        hops.append(f"{c.src.name}.{c.src_var} -> {c.dst.name}.{c.dst_var}")
    undeclared = sorted({f"{components[i].name}.{o}" for i in cycle[:-1]
                         for o in components[i].undeclared_dependencies})
    why = (f"; outputs without declared dependencies (FMI: they depend on every input): "
           f"{', '.join(undeclared)}" if undeclared else "")
    raise AlgebraicLoopError(
        f"algebraic loop for gauss-seidel through {', '.join(names)} ({'; '.join(hops)}): every "
        f"component in it has direct feedthrough from that input to its outputs per its "
        f"modelDescription{why}. Gauss-Seidel needs a component without direct feedthrough in "
        f"every loop; declare the outputs' dependencies or use --coupling jacobi",
        names)
