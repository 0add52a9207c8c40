"""The BilateralController FMU's three presets (``fmu_src/bilateral_controller.py`` is the face), one module
per job:

- :mod:`.names` -- the presets, the filter blocks' lengths, the FMU name of every field and coefficient;
- :mod:`.declarations` -- the FMU's variables in value-reference order (``io_variables()``,
  ``parameter_variables()``): the list the face declares and the native build generates its C from;
- :mod:`.from_fmu` -- RUN TIME: the controllers' configurations from the FMU's values, validated;
- :mod:`.to_fmu` -- DESIGN TIME: the FMU's values of a designed configuration;
- :mod:`.fingerprints` -- what each observer block was designed for, checked at set-up (no silent
  mismatch, docs/designs.md).
"""
