"""The requirement language of ``bilateral check``: parsed by a small recursive-descent parser,
never ``eval``ed.

Grammar (lowest precedence first)::

    requirement := disjunction
    disjunction := conjunction ("or" conjunction)*
    conjunction := negation ("and" negation)*
    negation    := "not" negation | comparison
    comparison  := sum (("<" | "<=" | ">" | ">=" | "==" | "!=") sum)?
    sum         := product (("+" | "-") product)*
    product     := unary (("*" | "/") unary)*
    unary       := "-" unary | power
    power       := atom ("**" unary)?
    atom        := NUMBER | "t" | NAME ("." NAME)+ | FUNCTION "(" [sum_or_req ("," sum_or_req)*] ")"
                 | "(" requirement ")"

A signal is ``component.variable`` (a recorded column of the run; ``t`` is time).  Arithmetic
and comparisons act sample by sample on signals, and broadcast numbers.  Functions:

- ``rms(x, t0, t1)``, ``mean``, ``max``, ``min`` of a signal over the window ``t0 <= t <= t1``
  (both optional: the whole run; ``max(x, t0)``: from t0 to the end);
- ``last(x)``: the final sample; ``abs(x)``: sample by sample;
- ``all(cond, t0, t1)``, ``any(cond, t0, t1)``: a condition over the window;
- ``settling_time(x, target, tol, t0)``: the time from ``t0`` (default: the start) after which
  ``|x - target| <= tol`` holds to the end of the run (``inf`` if it never settles).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


class ExprError(ValueError):
    """A requirement that does not parse, or names a signal or function that does not exist;
    ``column`` is the 1-based position in the expression."""

    def __init__(self, message: str, column: int = 0):
        super().__init__(message)
        self.column = column


COMPARISONS = ("<=", ">=", "==", "!=", "<", ">")
REDUCTIONS = ("rms", "mean", "max", "min")
FUNCTIONS = REDUCTIONS + ("abs", "last", "all", "any", "settling_time")
KEYWORDS = ("and", "or", "not")
_TOKEN = re.compile(r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z_0-9]*)"
                    r"|(?P<op>\*\*|<=|>=|==|!=|[-+*/<>(),.]))")


@dataclass(frozen=True)
class Token:
    kind: str  # "num" | "name" | "op" | "end"
    text: str
    column: int


def tokenize(text: str) -> list:
    """The tokens of ``text`` (ExprError at the first character that is none)."""
    tokens, pos = [], 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if not m:
            rest = text[pos:].lstrip()
            raise ExprError(f"unexpected character {rest[0]!r}", len(text) - len(rest) + 1)
        kind = m.lastgroup
        tokens.append(Token(kind, m.group(kind), m.start(kind) + 1))
        pos = m.end()
    tokens.append(Token("end", "", len(text) + 1))
    return tokens


# --- the tree -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class Signal:
    name: str  # "t" or "component.variable"
    column: int


@dataclass(frozen=True)
class Unary:
    op: str  # "-" | "not"
    arg: object


@dataclass(frozen=True)
class Binary:
    op: str
    left: object
    right: object


@dataclass(frozen=True)
class Call:
    name: str
    args: tuple
    column: int


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.tokens = tokenize(text)
        self.i = 0

    @property
    def tok(self) -> Token:
        return self.tokens[self.i]

    def take(self, text: Optional[str] = None) -> Token:
        tok = self.tok
        if text is not None and tok.text != text:
            raise ExprError(f"expected {text!r}, found {tok.text or 'the end'!r}", tok.column)
        self.i += 1
        return tok

    def at(self, *texts: str) -> bool:
        return self.tok.kind in ("op", "name") and self.tok.text in texts

    def parse(self):
        node = self.disjunction()
        if self.tok.kind != "end":
            raise ExprError(f"unexpected {self.tok.text!r}", self.tok.column)
        return node

    def disjunction(self):
        node = self.conjunction()
        while self.at("or"):
            self.take()
            node = Binary("or", node, self.conjunction())
        return node

    def conjunction(self):
        node = self.negation()
        while self.at("and"):
            self.take()
            node = Binary("and", node, self.negation())
        return node

    def negation(self):
        if self.at("not"):
            self.take()
            return Unary("not", self.negation())
        return self.comparison()

    def comparison(self):
        node = self.sum()
        if self.at(*COMPARISONS):
            op = self.take().text
            node = Binary(op, node, self.sum())
            if self.at(*COMPARISONS):
                raise ExprError("chained comparison: write a < b and b < c", self.tok.column)
        return node

    def sum(self):
        node = self.product()
        while self.at("+", "-"):
            op = self.take().text
            node = Binary(op, node, self.product())
        return node

    def product(self):
        node = self.unary()
        while self.at("*", "/"):
            op = self.take().text
            node = Binary(op, node, self.unary())
        return node

    def unary(self):
        if self.at("-"):
            self.take()
            return Unary("-", self.unary())
        if self.at("+"):
            self.take()
            return self.unary()
        return self.power()

    def power(self):
        node = self.atom()
        if self.at("**"):
            self.take()
            node = Binary("**", node, self.unary())
        return node

    def atom(self):
        tok = self.tok
        if tok.kind == "num":
            self.take()
            return Num(float(tok.text))
        if tok.kind == "op" and tok.text == "(":
            self.take()
            node = self.disjunction()
            self.take(")")
            return node
        if tok.kind == "name" and tok.text not in KEYWORDS:
            self.take()
            if self.at("("):
                if tok.text not in FUNCTIONS:
                    raise ExprError(f"unknown function {tok.text!r} (known: {', '.join(FUNCTIONS)})", tok.column)
                self.take("(")
                args = []
                if not self.at(")"):
                    args.append(self.disjunction())
                    while self.at(","):
                        self.take()
                        args.append(self.disjunction())
                self.take(")")
                return Call(tok.text, tuple(args), tok.column)
            parts = [tok.text]
            while self.at("."):
                self.take()
                nxt = self.tok
                if nxt.kind not in ("name", "num"):
                    raise ExprError(f"expected a variable name after '.', found {nxt.text or 'the end'!r}",
                                    nxt.column)
                self.take()
                parts.append(nxt.text)
            if len(parts) == 1 and tok.text != "t":
                raise ExprError(f"{tok.text!r} is neither a function nor a signal (component.variable)",
                                tok.column)
            return Signal(".".join(parts), tok.column)
        raise ExprError(f"unexpected {tok.text or 'end of the requirement'!r}", tok.column)


def parse(text: str):
    """The tree of a requirement (ExprError with the column on a syntax error)."""
    if not text.strip():
        raise ExprError("empty requirement", 1)
    return _Parser(text).parse()


def signals_of(node) -> list:
    """Every signal name a tree reads (without ``t``), in first-use order."""
    out: list = []

    def walk(n):
        if isinstance(n, Signal) and n.name != "t" and n.name not in out:
            out.append(n.name)
        for child in (getattr(n, "arg", None), getattr(n, "left", None), getattr(n, "right", None)):
            if child is not None:
                walk(child)
        for a in getattr(n, "args", ()):
            walk(a)

    walk(node)
    return out


def render(node) -> str:
    """The tree written back as text (for labels)."""
    if isinstance(node, Num):
        return f"{node.value:g}"
    if isinstance(node, Signal):
        return node.name
    if isinstance(node, Unary):
        return f"not {render(node.arg)}" if node.op == "not" else f"-{render(node.arg)}"
    if isinstance(node, Binary):
        return f"{render(node.left)} {node.op} {render(node.right)}"
    return f"{node.name}({', '.join(render(a) for a in node.args)})"


# --- evaluation ---------------------------------------------------------------------------------

@dataclass
class Series:
    """A signal's samples (aligned with the run's time axis) and its unit (None: unknown or none)."""

    values: np.ndarray
    unit: Optional[str] = None
    label: str = ""


@dataclass
class Outcome:
    """What a requirement measured: ``passed``; ``measured`` and ``bound`` (the two sides of the
    top comparison, when they are numbers); the ``window`` in s; the signal drawn in a report
    (``series``, its ``label`` and ``unit``); ``detail`` for a failed condition (where it failed)."""

    passed: bool
    measured: Optional[float] = None
    bound: Optional[float] = None
    op: Optional[str] = None
    window: Optional[tuple] = None
    series: Optional[np.ndarray] = None
    label: str = ""
    unit: Optional[str] = None
    detail: str = ""
    bound_series: Optional[np.ndarray] = field(default=None, repr=False)


class Context:
    """The recorded run a requirement is evaluated on: ``time`` and the columns, with units."""

    def __init__(self, time: np.ndarray, columns: dict, units: Optional[dict] = None):
        self.time = np.asarray(time, dtype=float)
        self.columns = columns
        self.units = units or {}
        self.windows: list = []  # (t0, t1, Series) of every windowed function, in evaluation order

    def signal(self, node: Signal) -> Series:
        if node.name == "t":
            return Series(self.time, "s", "t")
        if node.name not in self.columns:
            raise ExprError(f"no recorded signal {node.name!r} in this run", node.column)
        return Series(np.asarray(self.columns[node.name], dtype=float), self.units.get(node.name), node.name)


def _scalar(value, what: str, column: int = 0) -> float:
    if isinstance(value, Series):
        raise ExprError(f"{what} must be a number, not a signal", column)
    return float(value)


def _window(ctx: Context, args: tuple, call: Call, first: int) -> tuple:
    """The (t0, t1) window from a call's optional trailing arguments, and the boolean mask."""
    extra = [_scalar(evaluate(a, ctx), f"{call.name}(): a window bound", call.column) for a in args[first:]]
    if len(extra) > 2:
        raise ExprError(f"{call.name}() takes at most {first + 2} arguments", call.column)
    t = ctx.time
    t0 = extra[0] if extra else float(t[0])
    t1 = extra[1] if len(extra) > 1 else float(t[-1])
    mask = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if not mask.any():
        raise ExprError(f"{call.name}(): the window [{t0:g}, {t1:g}] s holds no sample of the run "
                        f"({t[0]:g} .. {t[-1]:g} s)", call.column)
    return t0, t1, mask


def _series_arg(ctx: Context, call: Call, i: int = 0) -> Series:
    if len(call.args) <= i:
        raise ExprError(f"{call.name}() needs a signal argument", call.column)
    v = evaluate(call.args[i], ctx)
    if not isinstance(v, Series):
        v = Series(np.full(len(ctx.time), float(v)), None, render(call.args[i]))
    if not v.label:
        v.label = render(call.args[i])
    return v


def _call(node: Call, ctx: Context):
    name = node.name
    if name == "abs":
        if len(node.args) != 1:
            raise ExprError("abs() takes one argument", node.column)
        v = evaluate(node.args[0], ctx)
        return Series(np.abs(v.values), v.unit, f"|{v.label}|") if isinstance(v, Series) else abs(float(v))
    if name == "last":
        if len(node.args) != 1:
            raise ExprError("last() takes one argument", node.column)
        s = _series_arg(ctx, node)
        ctx.windows.append((float(ctx.time[-1]), float(ctx.time[-1]), s))
        return float(s.values[-1])
    if name in REDUCTIONS or name in ("all", "any"):
        s = _series_arg(ctx, node)
        t0, t1, mask = _window(ctx, node.args, node, 1)
        ctx.windows.append((t0, t1, s))
        x = s.values[mask]
        if name == "rms":
            return float(np.sqrt(np.mean(x * x)))
        if name == "mean":
            return float(np.mean(x))
        if name == "max":
            return float(np.max(x))
        if name == "min":
            return float(np.min(x))
        ok = x != 0
        return bool(ok.all()) if name == "all" else bool(ok.any())
    # settling_time(x, target, tol, t0)
    if not 3 <= len(node.args) <= 4:
        raise ExprError("settling_time(x, target, tol[, t0]) takes 3 or 4 arguments", node.column)
    s = _series_arg(ctx, node)
    target = _scalar(evaluate(node.args[1], ctx), "settling_time(): the target", node.column)
    tol = _scalar(evaluate(node.args[2], ctx), "settling_time(): the tolerance", node.column)
    t = ctx.time
    t0 = (_scalar(evaluate(node.args[3], ctx), "settling_time(): t0", node.column) if len(node.args) == 4
          else float(t[0]))
    ctx.windows.append((t0, float(t[-1]), s))
    return settling_time(t, s.values, target, tol, t0)


def settling_time(t: np.ndarray, x: np.ndarray, target: float, tol: float, t0: float) -> float:
    """Time from ``t0`` after which ``|x - target| <= tol`` holds to the end (inf if the last
    sample is outside; 0 if it holds from t0 on)."""
    after = t >= t0 - 1e-9
    outside = np.flatnonzero(after & (np.abs(x - target) > tol))
    if not len(outside):
        return 0.0
    k = outside[-1]
    if k == len(t) - 1:
        return math.inf
    return float(t[k + 1] - t0)


_OPS = {
    "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "**": np.power,
    "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
    "==": np.equal, "!=": np.not_equal, "and": np.logical_and, "or": np.logical_or,
}


def _unit(op: str, a, b) -> Optional[str]:
    ua = a.unit if isinstance(a, Series) else None
    ub = b.unit if isinstance(b, Series) else None
    if op in ("+", "-"):
        if isinstance(a, Series) and isinstance(b, Series):
            return ua if ua == ub else None
        return ua or ub
    return None


def evaluate(node, ctx: Context):
    """A tree's value on a run: a float, a bool, or a :class:`Series`."""
    if isinstance(node, Num):
        return node.value
    if isinstance(node, Signal):
        return ctx.signal(node)
    if isinstance(node, Unary):
        v = evaluate(node.arg, ctx)
        if node.op == "-":
            return Series(-v.values, v.unit, f"-{v.label}") if isinstance(v, Series) else -float(v)
        return Series(np.logical_not(v.values).astype(float), None, f"not {v.label}") \
            if isinstance(v, Series) else not bool(v)
    if isinstance(node, Binary):
        a, b = evaluate(node.left, ctx), evaluate(node.right, ctx)
        if isinstance(a, Series) or isinstance(b, Series):
            x = a.values if isinstance(a, Series) else a
            y = b.values if isinstance(b, Series) else b
            with np.errstate(all="ignore"):
                out = _OPS[node.op](x, y)
            return Series(np.asarray(out, dtype=float), _unit(node.op, a, b), render(node))
        with np.errstate(all="ignore"):
            out = _OPS[node.op](float(a), float(b))
        return bool(out) if node.op in COMPARISONS + ("and", "or") else float(out)
    return _call(node, ctx)


def _first_violation(ctx: Context, node) -> str:
    """Where a failed all()/series condition first fails: 'first at t = 0.314 s'."""
    if isinstance(node, Call) and node.name == "all" and node.args:
        cond = evaluate(node.args[0], Context(ctx.time, ctx.columns, ctx.units))
        if isinstance(cond, Series):
            t0, t1, mask = _window(ctx, node.args, node, 1)
            bad = np.flatnonzero(mask & (cond.values == 0))
            if len(bad):
                return f"false at {len(bad)} of {int(mask.sum())} samples, first at t = {ctx.time[bad[0]]:.6g} s"
    return ""


def check(node, ctx: Context) -> Outcome:
    """Evaluate a requirement; its :class:`Outcome` (ExprError if it is not a condition)."""
    ctx.windows = []
    value = evaluate(node, ctx)
    if isinstance(value, Series):
        raise ExprError("the requirement is a signal, not a condition: wrap it in all(...) or any(...)", 1)
    if not isinstance(value, bool):
        raise ExprError("the requirement is a number, not a condition: compare it (<=, <, ...)", 1)
    out = Outcome(passed=value)
    if ctx.windows:
        t0, t1, s = ctx.windows[0]
        out.window, out.series, out.label, out.unit = (t0, t1), s.values, s.label, s.unit
    if isinstance(node, Binary) and node.op in COMPARISONS:
        inner = Context(ctx.time, ctx.columns, ctx.units)
        a, b = evaluate(node.left, inner), evaluate(node.right, inner)
        if not isinstance(a, Series) and not isinstance(b, Series):
            out.measured, out.bound, out.op = float(a), float(b), node.op
    elif not value:
        out.detail = _first_violation(ctx, node)
        if isinstance(node, Call) and node.name == "all" and node.args and isinstance(node.args[0], Binary):
            inner = Context(ctx.time, ctx.columns, ctx.units)
            b = evaluate(node.args[0].right, inner)
            a = evaluate(node.args[0].left, inner)
            if isinstance(a, Series) and not isinstance(b, Series):
                out.series, out.label, out.unit = a.values, a.label, a.unit
                out.bound, out.op = float(b), node.args[0].op
    return out
