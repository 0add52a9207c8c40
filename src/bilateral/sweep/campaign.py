"""Campaign files: what to vary, how, and how often (TOML, read with :mod:`tomllib`).

A campaign is a set of co-simulations of one SSP.  Every sample is the SSP
with a base parameter set, the campaign's fixed values (``[set]``) and the
sample's values of the varied variables (``[vary]``)::

    [campaign]
    name = "plant-uncertainty"
    ssp = "dist/bilateral.ssp"          # default; relative: to the cwd, else to this file
    parameter_set = "noise-free"        # a name inside the SSP, or an .ssv path
    samples = 50                        # Monte-Carlo draws (per grid point)
    seed = 2023                         # the whole campaign is a function of this seed
    stop_time = 10.0                    # optional: default the SSD's DefaultExperiment
    step = 0.002                        # optional
    coupling = "gauss-seidel"           # optional
    steady_state = 5.0                  # metrics over [steady_state, stop]; default stop / 2
    metrics = ["sync_rms", "sync_max", "track_s_rms", "diverged"]

    [set]                               # the same for every sample
    "scan_mirror.model" = 1

    [vary."scan_mirror.K"]
    distribution = "normal"             # mean (default: nominal) and std or relative_std
    relative_std = 0.1
    [vary."detector.tau"]
    distribution = "uniform"            # low and high, or relative (nominal * (1 +- r))
    relative = 0.2
    [vary."scan_mirror.meas_noise_seed"]
    distribution = "sequence"           # start + step * draw: 0, 1, ..., samples - 1
    [vary."controller.beta"]
    distribution = "grid"               # values = [...], or start, stop, num (inclusive)
    start = 0.0
    stop = 2.0
    num = 21

Samples.  The grid variables span a Cartesian product of G points (the first
grid variable varies slowest); at every grid point the campaign makes
``samples`` = M draws, so there are G * M samples, numbered
``index = g * M + k``.  Draw k of a random variable comes from its own
generator ``numpy.random.default_rng([seed, k, crc32(name)])``: it depends only
on the seed, the draw number and the variable's name -- every grid point sees
the same draws (common random numbers), and adding a variable or more samples
leaves the existing draws alone.  "Nominal" is the variable's start value in
the loaded system (FMU start, SSD bindings, parameter set, ``[set]``).

The campaign hash (:attr:`Campaign.digest`) covers the SSP's bytes, the
parameter set, every run setting and every sample's values: a journal written
for another hash is never mixed in (see :mod:`bilateral.sweep.runner`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

#: the SSP a campaign runs when its file names none: the native edition's archive when it is there
#: (the same SSD and parameter sets, every output equal to the pythonfmu edition's -- campaign
#: tables bit for bit, tests/test_sweep_native.py -- several times faster a sample and with flat
#: worker memory), else the pythonfmu edition's (docs/sweep.md, "Which archive")
DEFAULT_SSPS = ("dist/bilateral-native.ssp", "dist/bilateral.ssp")
DEFAULT_SSP = DEFAULT_SSPS[-1]
DISTRIBUTIONS = ("normal", "uniform", "choice", "sequence", "grid")
RANDOM = ("normal", "uniform", "choice")
#: the fields of the evaluate record (bilateral.sim.metrics.closed_loop_record)
METRICS = ("sync_rms", "sync_max", "sync_max_all", "track_s_rms", "track_s_max", "track_i_rms",
           "track_i_max", "u_s_rms", "u_i_rms", "diverged", "t_diverged")
DEFAULT_METRICS = ("sync_rms", "sync_max", "track_s_rms", "track_s_max", "track_i_rms", "track_i_max",
                   "u_s_rms", "u_i_rms", "diverged", "t_diverged")
FORMAT = "bilateral-sweep/1"

_CAMPAIGN_KEYS = {"name", "description", "ssp", "parameter_set", "samples", "seed", "stop_time", "step",
                  "coupling", "steady_state", "metrics", "summary_metric"}
_VAR_KEYS = {
    "normal": {"mean", "std", "relative_std"},
    "uniform": {"low", "high", "relative", "center"},
    "choice": {"values"},
    "sequence": {"start", "step"},
    "grid": {"values", "start", "stop", "num"},
}


class CampaignError(ValueError):
    """A missing or malformed campaign file (one-line message)."""


@dataclass
class Variable:
    name: str
    distribution: str
    spec: dict
    #: filled by Campaign.resolve: the nominal value and the variable's FMI type
    nominal: Any = None
    type: Optional[str] = None
    grid_values: list = field(default_factory=list)

    @property
    def random(self) -> bool:
        return self.distribution in RANDOM

    def describe(self) -> str:
        s = self.spec
        d = self.distribution
        if d == "normal":
            std = s.get("std", f"{s.get('relative_std')!r} x nominal")
            return f"normal(mean {s.get('mean', self.nominal)!r}, std {std})"
        if d == "uniform":
            lo, hi = self._uniform_bounds()
            return f"uniform[{lo!r}, {hi!r}]"
        if d == "choice":
            return f"choice of {s['values']!r}"
        if d == "sequence":
            return f"{s.get('start', 0)!r} + {s.get('step', 1)!r} x draw"
        return f"grid of {len(self.grid_values)}: {self.grid_values[0]!r} .. {self.grid_values[-1]!r}"

    # ---------------------------------------------------------------- values
    def _uniform_bounds(self) -> tuple:
        s = self.spec
        if "relative" in s:
            c = s.get("center", self.nominal)
            r = s["relative"]
            return (c * (1 - r), c * (1 + r)) if c >= 0 else (c * (1 + r), c * (1 - r))
        return s["low"], s["high"]

    def draw(self, seed: int, k: int) -> Any:
        """Value of draw k (random and sequence variables)."""
        s = self.spec
        if self.distribution == "sequence":
            return self._cast(s.get("start", 0) + s.get("step", 1) * k)
        rng = np.random.default_rng([seed, k, zlib.crc32(self.name.encode())])
        if self.distribution == "normal":
            mean = s.get("mean", self.nominal)
            std = s["std"] if "std" in s else abs(mean) * s["relative_std"]
            return self._cast(float(mean + std * rng.standard_normal()))
        if self.distribution == "uniform":
            lo, hi = self._uniform_bounds()
            return self._cast(float(lo + (hi - lo) * rng.random()))
        values = s["values"]
        return self._cast(values[int(rng.integers(len(values)))])

    def _cast(self, v):
        if self.type in ("Integer", "Enumeration"):
            return int(v)
        if self.type == "Real" and isinstance(v, int) and not isinstance(v, bool):
            return float(v)
        return v


@dataclass
class Campaign:
    """A parsed campaign file.  :meth:`resolve` checks it against the SSP (names, nominal values)."""

    path: Optional[Path]
    name: str
    description: str
    ssp: str
    parameter_set: Optional[str]
    samples: int
    seed: int
    stop_time: Optional[float]
    step: Optional[float]
    coupling: Optional[str]
    steady_state: Optional[float]
    metrics: tuple
    summary_metric: str
    fixed: dict
    variables: list
    resolved: bool = False
    ssp_digest: Optional[str] = None
    start_time: float = 0.0
    _samples: Optional[list] = None

    # ------------------------------------------------------------ geometry
    @property
    def grid(self) -> list:
        return [v for v in self.variables if v.distribution == "grid"]

    @property
    def draws(self) -> list:
        return [v for v in self.variables if v.distribution != "grid"]

    @property
    def n_grid(self) -> int:
        return math.prod(len(v.grid_values) for v in self.grid) if self.grid else 1

    @property
    def n_samples(self) -> int:
        return self.n_grid * self.samples

    @property
    def t_ss(self) -> float:
        if self.steady_state is not None:
            return self.steady_state
        return self.start_time + (self.stop_time - self.start_time) / 2

    def sample_values(self) -> list:
        """``[{variable: value}]`` for every sample index (resolve first)."""
        if not self.resolved:
            raise RuntimeError("Campaign.resolve() first")
        if self._samples is None:
            points = list(itertools.product(*(v.grid_values for v in self.grid))) or [()]
            draws = [{v.name: v.draw(self.seed, k) for v in self.draws} for k in range(self.samples)]
            out = []
            for point in points:
                g = {v.name: x for v, x in zip(self.grid, point)}
                for k in range(self.samples):
                    row = {}
                    for v in self.variables:  # file order
                        row[v.name] = g[v.name] if v.name in g else draws[k][v.name]
                    out.append(row)
            self._samples = out
        return self._samples

    # ---------------------------------------------------------- resolution
    def ssp_path(self) -> Path:
        return resolve_ssp(self.ssp, self.path)

    def resolve(self, system) -> "Campaign":
        """Check every name against a loaded system (base parameter set + ``[set]``), record the
        nominal values and types, fix the stop time.  Raises CampaignError."""
        from bilateral.cosim.values import parse_value, settable

        starts = system.start_values(self.coupling)
        for v in self.variables:
            where = f"{self._where}: [vary.\"{v.name}\"]"
            try:
                comp, var = system.resolve(v.name, where)
            except ValueError as exc:
                raise CampaignError(str(exc))
            mv = comp.variables[var]
            why = settable(mv)
            if why:
                raise CampaignError(f"{where}: cannot be varied ({why})")
            conn = system.connection_into(comp, var)
            if conn is not None:
                raise CampaignError(f"{where}: {v.name} is connected ({conn.name}); vary the source instead")
            v.type = "Integer" if mv.type == "Enumeration" else mv.type
            if var in starts[comp.name]:
                v.nominal = starts[comp.name][var][0]
            else:
                v.nominal = parse_value(mv, mv.start, where) if mv.start is not None else None
            if v.type not in ("Real", "Integer"):
                if v.distribution not in ("choice", "grid"):
                    raise CampaignError(f"{where}: a {v.type} variable takes only 'choice' or 'grid'")
            if v.distribution in ("normal", "uniform"):
                if v.type != "Real":
                    raise CampaignError(f"{where}: distribution {v.distribution} on an {v.type} "
                                        "variable (use sequence, choice or grid)")
                needs_nominal = (v.distribution == "normal" and "mean" not in v.spec) or (
                    v.distribution == "uniform" and "relative" in v.spec and "center" not in v.spec)
                if needs_nominal and not isinstance(v.nominal, (int, float)):
                    raise CampaignError(f"{where}: no nominal value; give "
                                        f"{'mean' if v.distribution == 'normal' else 'center'}")
            if v.distribution in ("grid", "choice"):
                vals = v.grid_values if v.distribution == "grid" else v.spec["values"]
                parsed = []
                for x in vals:
                    if isinstance(x, (dict, list)):
                        raise CampaignError(f"{where}: {x!r} is not a value")
                    try:
                        parsed.append(parse_value(mv, x, where))
                    except ValueError as exc:
                        raise CampaignError(str(exc))
                if v.distribution == "grid":
                    v.grid_values = parsed
                else:
                    v.spec["values"] = parsed
            if v.distribution == "sequence" and v.type == "Integer":
                bad = [x for x in (v.spec.get("start", 0), v.spec.get("step", 1)) if not float(x).is_integer()]
                if bad:
                    raise CampaignError(f"{where}: {bad[0]!r} is not an integer ({v.name} is {mv.type})")
                # its first and last draws (the others are between): Int32 and the declared range
                for k in (0, self.samples - 1):
                    try:
                        parse_value(mv, v.draw(self.seed, k), f"{where}: draw {k}")
                    except ValueError as exc:
                        raise CampaignError(str(exc))
        if self.stop_time is None:
            if system.stop_time is None:
                raise CampaignError(f"{self._where}: no stop_time and the SSD has no DefaultExperiment stopTime")
            self.stop_time = float(system.stop_time)
        self.start_time = float(system.start_time)
        if self.steady_state is not None and not (self.start_time <= self.steady_state < self.stop_time):
            raise CampaignError(f"{self._where}: steady_state = {self.steady_state!r} is not within "
                                f"[start, stop) = [{self.start_time!r}, {self.stop_time!r})")
        self.resolved = True
        self._samples = None
        return self

    @property
    def _where(self) -> str:
        return str(self.path) if self.path else "campaign"

    def definition(self) -> dict:
        """Everything that determines the results (for the hash and the table's metadata)."""
        return {
            "format": FORMAT,
            "ssp_digest": self.ssp_digest,
            "parameter_set": self.parameter_set,
            "parameter_set_digest": _file_digest(self.parameter_set),
            "fixed": self.fixed,
            "stop_time": self.stop_time,
            "step": self.step,
            "coupling": self.coupling,
            "t_ss": self.t_ss if self.resolved else self.steady_state,
            "seed": self.seed,
            "samples": self.samples,
            "variables": [{"name": v.name, "distribution": v.distribution, **v.spec} for v in self.variables],
            "values": self.sample_values() if self.resolved else None,
        }

    @property
    def digest(self) -> str:
        text = json.dumps(self.definition(), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------- parsing
def _file_digest(ps: Optional[str]) -> Optional[str]:
    if ps and Path(ps).is_file():
        return hashlib.sha256(Path(ps).read_bytes()).hexdigest()
    return None


def default_ssp(campaign_path: Optional[Path]) -> str:
    """The first of :data:`DEFAULT_SSPS` that exists (from the cwd, else the campaign's folder);
    the last one if none does (the error then says how to build it)."""
    for ssp in DEFAULT_SSPS:
        if resolve_ssp(ssp, campaign_path).exists():
            return ssp
    return DEFAULT_SSP


def resolve_ssp(ssp: str, campaign_path: Optional[Path]) -> Path:
    p = Path(ssp).expanduser()
    if p.is_absolute() or p.exists() or campaign_path is None:
        return p
    alt = Path(campaign_path).parent / p
    return alt if alt.exists() else p


def ssp_digest(path: Path) -> str:
    """sha256 of an .ssp archive's bytes, or of an SSP folder's files (names and bytes)."""
    h = hashlib.sha256()
    path = Path(path)
    if path.is_dir():
        for f in sorted(q for q in path.rglob("*") if q.is_file()):
            h.update(str(f.relative_to(path)).encode() + b"\0")
            h.update(f.read_bytes())
    else:
        h.update(path.read_bytes())
    return h.hexdigest()


def _number(where: str, key: str, x, integer: bool = False, positive: bool = False):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or (integer and not isinstance(x, int)):
        raise CampaignError(f"{where}: {key} must be {'an integer' if integer else 'a number'}, not {x!r}")
    if isinstance(x, float) and not math.isfinite(x):
        raise CampaignError(f"{where}: {key} must be finite, not {x!r}")
    if positive and x <= 0:
        raise CampaignError(f"{where}: {key} must be > 0, not {x!r}")
    return x


def _finite_values(where: str, values: list) -> list:
    """Refuse NaN and infinities in a list of values, in any spelling (TOML nan/inf, "NaN", ...)."""
    for i, x in enumerate(values):
        if isinstance(x, bool):
            continue
        try:
            f = float(x) if isinstance(x, (int, float, str)) else 0.0
        except ValueError:
            continue  # not a number: the variable's type decides later
        if not math.isfinite(f):
            raise CampaignError(f"{where}: values[{i}] = {x!r} is not a finite number (NaN and infinities "
                                "are refused)")
    return values


def _variable(where: str, name: str, t: Any) -> Variable:
    if not isinstance(t, dict):
        raise CampaignError(f"{where}: expected a table like {{ distribution = \"uniform\", relative = 0.2 }}")
    spec = dict(t)
    d = spec.pop("distribution", None)
    if d not in DISTRIBUTIONS:
        raise CampaignError(f"{where}: distribution must be one of {', '.join(DISTRIBUTIONS)} (got {d!r})")
    unknown = sorted(set(spec) - _VAR_KEYS[d])
    if unknown:
        raise CampaignError(f"{where}: unknown key(s) {', '.join(unknown)} for distribution {d!r} "
                            f"(allowed: {', '.join(sorted(_VAR_KEYS[d]))})")
    var = Variable(name, d, spec)
    if d == "normal":
        if ("std" in spec) == ("relative_std" in spec):
            raise CampaignError(f"{where}: give exactly one of std, relative_std")
        for k in ("mean", "std", "relative_std"):
            if k in spec:
                _number(where, k, spec[k])
        if spec.get("std", 0) < 0 or spec.get("relative_std", 0) < 0:
            raise CampaignError(f"{where}: std must be >= 0")
    elif d == "uniform":
        if "relative" in spec:
            if "low" in spec or "high" in spec:
                raise CampaignError(f"{where}: give either relative (and center) or low and high")
            _number(where, "relative", spec["relative"])
            if not 0 <= spec["relative"]:
                raise CampaignError(f"{where}: relative must be >= 0")
            if "center" in spec:
                _number(where, "center", spec["center"])
        else:
            if "low" not in spec or "high" not in spec:
                raise CampaignError(f"{where}: give low and high, or relative")
            _number(where, "low", spec["low"])
            _number(where, "high", spec["high"])
            if spec["high"] < spec["low"]:
                raise CampaignError(f"{where}: high < low")
            if "center" in spec:
                raise CampaignError(f"{where}: center goes with relative")
    elif d == "choice":
        if not isinstance(spec.get("values"), list) or not spec["values"]:
            raise CampaignError(f"{where}: values must be a non-empty list")
        _finite_values(where, spec["values"])
    elif d == "sequence":
        for k in ("start", "step"):
            if k in spec:
                _number(where, k, spec[k])
    else:  # grid
        if "values" in spec:
            if set(spec) != {"values"}:
                raise CampaignError(f"{where}: give values, or start, stop and num")
            if not isinstance(spec["values"], list) or not spec["values"]:
                raise CampaignError(f"{where}: values must be a non-empty list")
            var.grid_values = list(_finite_values(where, spec["values"]))
        else:
            if set(spec) != {"start", "stop", "num"}:
                raise CampaignError(f"{where}: give values, or start, stop and num")
            a, b = _number(where, "start", spec["start"]), _number(where, "stop", spec["stop"])
            n = _number(where, "num", spec["num"], integer=True, positive=True)
            var.grid_values = [float(x) for x in np.linspace(a, b, n)] if n > 1 else [float(a)]
            # exact decimal grid points where the spacing allows it (0.1, not 0.30000000000000004)
            var.grid_values = [round(x, 12) for x in var.grid_values]
    return var


def parse_campaign(data: dict, path: Optional[Path] = None) -> Campaign:
    where = str(path) if path else "campaign"
    unknown_top = sorted(set(data) - {"campaign", "set", "vary"})
    if unknown_top:
        raise CampaignError(f"{where}: unknown section(s) {', '.join(unknown_top)} "
                            "(expected [campaign], [set], [vary.\"component.variable\"])")
    c = data.get("campaign")
    if not isinstance(c, dict):
        raise CampaignError(f"{where}: no [campaign] table")
    unknown = sorted(set(c) - _CAMPAIGN_KEYS)
    if unknown:
        raise CampaignError(f"{where}: [campaign]: unknown key(s) {', '.join(unknown)} "
                            f"(allowed: {', '.join(sorted(_CAMPAIGN_KEYS))})")
    w = f"{where}: [campaign]"
    seed = c.get("seed")
    if seed is None:
        raise CampaignError(f"{w}: seed is required (it makes the campaign reproducible)")
    _number(w, "seed", seed, integer=True)
    if seed < 0:
        raise CampaignError(f"{w}: seed must be >= 0")
    samples = c.get("samples", 1)
    _number(w, "samples", samples, integer=True, positive=True)
    for k in ("stop_time", "step", "steady_state"):
        if k in c:
            _number(w, k, c[k], positive=(k != "steady_state"))
    coupling = c.get("coupling")
    if coupling is not None and coupling not in ("gauss-seidel", "jacobi"):
        raise CampaignError(f"{w}: coupling must be 'gauss-seidel' or 'jacobi', not {coupling!r}")
    metrics = c.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise CampaignError(f"{w}: metrics must be a non-empty list of names")
    bad = [m for m in metrics if m not in METRICS]
    if bad:
        raise CampaignError(f"{w}: unknown metric(s) {', '.join(bad)} (known: {', '.join(METRICS)})")
    metrics = tuple(dict.fromkeys(metrics))
    numeric = [m for m in metrics if m not in ("diverged", "t_diverged")]
    summary_metric = c.get("summary_metric", numeric[0] if numeric else "sync_rms")
    if summary_metric not in METRICS or summary_metric in ("diverged",):
        raise CampaignError(f"{w}: summary_metric {summary_metric!r} is not a numeric metric")
    for k in ("name", "description", "ssp", "parameter_set"):
        if k in c and not isinstance(c[k], str):
            raise CampaignError(f"{w}: {k} must be a string")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise CampaignError(f"{where}: [set] must be a table of \"component.variable\" = value")
    for k, v in fixed.items():
        if isinstance(v, (dict, list)):
            raise CampaignError(f"{where}: [set] \"{k}\": a value, not a {type(v).__name__}")
    vary = data.get("vary", {})
    if not isinstance(vary, dict):
        raise CampaignError(f"{where}: [vary] must hold tables [vary.\"component.variable\"]")
    variables = [_variable(f"{where}: [vary.\"{name}\"]", name, t) for name, t in vary.items()]
    both = sorted(set(fixed) & set(vary))
    if both:
        raise CampaignError(f"{where}: {', '.join(both)} both in [set] and in [vary]")
    name = c.get("name") or (Path(path).stem if path else "campaign")
    return Campaign(path=Path(path) if path else None, name=name, description=c.get("description", ""),
                    ssp=c["ssp"] if "ssp" in c else default_ssp(path), parameter_set=c.get("parameter_set"), samples=samples,
                    seed=seed, stop_time=c.get("stop_time"), step=c.get("step"), coupling=coupling,
                    steady_state=c.get("steady_state"), metrics=metrics, summary_metric=summary_metric,
                    fixed=dict(fixed), variables=variables)


def load_campaign(path) -> Campaign:
    """Read and check a campaign file (CampaignError with a one-line message)."""
    p = Path(path)
    if not p.is_file():
        raise CampaignError(f"campaign file {p} not found" if not p.exists() else f"{p} is not a file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{p}: not valid TOML: {exc}")
    except UnicodeDecodeError as exc:
        raise CampaignError(f"{p}: not UTF-8 text ({exc.reason})")
    return parse_campaign(data, p)
