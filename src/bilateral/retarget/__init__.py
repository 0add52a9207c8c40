"""Retargeting the controller to an integrator's own motors (docs/retarget.md).

- :mod:`bilateral.retarget.plantfile`: the plant file (TOML) ``bilateral identify`` writes and ``bilateral design``
  reads: per axis the fitted K/(s(tau s+1)), delay, offset, friction, their standard errors and the residual.
- :mod:`bilateral.retarget.experiment`: the identification experiment run through any FMI 2.0/3.0 plant FMU (fmpy)
  or read from a CSV/Parquet file.
- :mod:`bilateral.retarget.design`: every observer and derived parameter of a preset for that plant, through the
  project's design functions and parameter-set writer (:mod:`bilateral.project.parameter_sets`).
- :mod:`bilateral.retarget.report`: the design report (Bode plots of S, KS, Q; gamma; margins; tolerated mismatch;
  predicted bench errors).
- :mod:`bilateral.retarget.cli`: ``bilateral identify`` and ``bilateral design``.

The algorithms are :mod:`bilateral.control.identification` and the design functions; nothing here knows FMI but
the experiment runner.
"""
