"""One declaration per model's parameters: the single source every other layer is generated from.

Modules (plain Python data: no numpy, no FMI):

- :mod:`~bilateral.parameters.declaration`  :class:`Param`, :class:`Range`, :class:`Parameters`
- :mod:`~bilateral.parameters.axes`         the axis table: index, suffix (_s, _I), name, label, result-key letter
- :mod:`~bilateral.parameters.sampled`      what every sampled controller reads (dt, delay, beta, ...)
- :mod:`~bilateral.parameters.paper`        the paper's NSMP + RDOB controller: per-axis gains, options, printed Q_S
- :mod:`~bilateral.parameters.robust`       the robust mode (docs/robust-mode.md)
- :mod:`~bilateral.parameters.adaptive`     the adaptive mode's own parameters (docs/adaptive.md)
- :mod:`~bilateral.parameters.baselines`    the PID + Smith and LQG baselines (on the robust mode's shared blocks)
- :mod:`~bilateral.parameters.motor`        the servo motor, its printed models (eq. 57, 62) and noise
- :mod:`~bilateral.parameters.delay`        the transport delay
- :mod:`~bilateral.parameters.signal`       the reference / disturbance signal source

From these come the core's validation (``bilateral.control``, ``bilateral.plants``), the
FMU variables (``fmu_src/``, ``plants/`` through :func:`bilateral.fmi.variables.from_param`),
hence the ``.ssv`` sets and the variable tables of docs/variables.md, and the native edition's tables and range checks
(``<Model>_ranges.h``, :func:`bilateral.build.cgen.ranges_header`).
"""

from bilateral.parameters.declaration import (  # noqa: F401
    BOOLEAN, ENUMERATION, INTEGER, REAL, Param, Parameters, Range, dataclass_fields, declared_dataclass,
)
