"""The plant file: what ``bilateral identify`` found, what ``bilateral design`` designs for (TOML).

::

    dt = 0.002                      # sample time of the experiment (s)
    source = "fmu plant.fmu: u -> theta_meas, prbs 5 s, |u| <= 0.02"

    [motor]                         # one table per axis (scan_mirror, detector) or "motor" for both
    K = 350.1                       # K/(s(tau s + 1)), rad/s per unit torque
    tau = 0.01201                   # s
    delay = 0.0240                  # input delay, s
    offset = 0.0                    # constant input torque (fitted with --offset)
    coulomb = 0.0                   # Coulomb friction torque (fitted with --coulomb)
    theta0 = 0.1                    # initial angle, rad
    residual_rms = 0.0100           # rad: the measurement noise when the model fits
    samples = 2500
    [motor.stderr]
    K = 1.2
    ...
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bilateral.control.identification import Fit, MotorModel
from bilateral.parameters.axes import NAMES

BOTH = "motor"
"""The table name of a motor that serves both axes."""

_FIELDS = ("K", "tau", "delay", "offset", "coulomb", "theta0")


@dataclass(frozen=True)
class AxisPlant:
    model: MotorModel
    stderr: dict = field(default_factory=dict)
    residual_rms: float = 0.0
    samples: int = 0


@dataclass(frozen=True)
class PlantFile:
    axes: dict  # table name (scan_mirror, detector or motor) -> AxisPlant
    dt: float
    source: str = ""

    def axis(self, name: str) -> AxisPlant:
        """The plant of axis ``name`` (its own table, else the shared ``motor``)."""
        if name in self.axes:
            return self.axes[name]
        if BOTH in self.axes:
            return self.axes[BOTH]
        raise ValueError(f"the plant file has no [{name}] and no [{BOTH}] table")


def from_fit(fit: Fit) -> AxisPlant:
    return AxisPlant(model=fit.model, stderr={k: v for k, v in fit.stderr.items() if k in fit.fitted},
                     residual_rms=fit.rms, samples=fit.n)


def to_toml(plant: PlantFile) -> str:
    import tomli_w

    doc = {"dt": plant.dt, "source": plant.source}
    for name, ax in plant.axes.items():
        table = {k: float(getattr(ax.model, k)) for k in _FIELDS}
        table["residual_rms"] = float(ax.residual_rms)
        table["samples"] = int(ax.samples)
        table["stderr"] = {k: float(v) for k, v in ax.stderr.items()}
        doc[name] = table
    head = "# a motor K/(s(tau s+1)) per axis, written by bilateral identify (docs/retarget.md)\n"
    return head + tomli_w.dumps(doc)


def read(path) -> PlantFile:
    """The plant file at ``path``; ValueError (one line) when it is not one."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not a TOML plant file ({exc})") from None
    dt = doc.get("dt")
    if not isinstance(dt, (int, float)) or not dt > 0:
        raise ValueError(f"{path}: needs a positive sample time dt")
    axes = {}
    for name in (*NAMES, BOTH):
        if name not in doc:
            continue
        t = doc[name]
        try:
            model = MotorModel(K=float(t["K"]), tau=float(t["tau"]), **{k: float(t.get(k, 0.0)) for k in _FIELDS[2:]})
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{path}: [{name}] needs numbers K and tau") from None
        for k in ("K", "tau"):
            v = getattr(model, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{path}: [{name}] {k} = {v!r} is not a motor's (must be positive)")
        if not model.delay >= 0:
            raise ValueError(f"{path}: [{name}] delay = {model.delay!r} must be >= 0")
        axes[name] = AxisPlant(model=model, stderr=dict(t.get("stderr", {})),
                               residual_rms=float(t.get("residual_rms", 0.0)), samples=int(t.get("samples", 0)))
    if not axes:
        raise ValueError(f"{path}: no axis table ([{BOTH}], [{NAMES[0]}] or [{NAMES[1]}])")
    return PlantFile(axes=axes, dt=float(dt), source=str(doc.get("source", "")))
