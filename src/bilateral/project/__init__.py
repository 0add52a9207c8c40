"""bilateral.project: the application on top of the generic SSP engine (:mod:`bilateral.cosim`).

What is specific to this project's SSP lives here, not in the engine:

- :mod:`.parameter_sets` -- ``ssp/SystemStructure.ssd``'s parameter sets derived from the
  :class:`bilateral.sim.scenarios.RunSpec` that ``bilateral evaluate`` runs (``python -m bilateral.project``
  regenerates ``ssp/parameters/``);
- :mod:`.archive` -- ``dist/bilateral.ssp``: the SSDs, one SSP variant per set, the sets and the FMUs;
- :mod:`.records` -- a co-simulation result as a :class:`bilateral.sim.closed_loop.Trajectory`,
  and a RunSpec co-simulated on the SSP;
- :mod:`.layout` -- the paper's figure layout for ``bilateral simulate --plot``.
"""

import bilateral.fmi.preload  # noqa: F401  (this application runs slycot: loaded before any FMU's library)

from .archive import FMUS, archive_ssd_files, variant_ssd, write_archive
from .parameter_sets import (MOTOR_MODEL, PARAMETER_SETS, SSD_NAME, SSP_DIR, adaptive_controller, default_set,
                             parameter_set_files, parameter_set_parameters, parameters_for, robust_controller, shipped,
                             ssv_text, write_parameter_sets)

__all__ = [
    "FMUS", "MOTOR_MODEL", "PARAMETER_SETS", "SSD_NAME", "SSP_DIR", "adaptive_controller", "archive_ssd_files",
    "default_set", "parameter_set_files", "parameter_set_parameters", "parameters_for", "robust_controller",
    "shipped", "ssv_text", "variant_ssd", "write_archive", "write_parameter_sets",
]
