"""The paper's control system as plain Python, one module per topic.

Polynomial convention (used everywhere in this package): a polynomial in the
backward shift z^-1 is a 1-D sequence of coefficients in *ascending* powers of
z^-1, ``a = [a0, a1, a2]`` meaning ``a0 + a1 z^-1 + a2 z^-2``.  A transfer
function ``B(z^-1)/A(z^-1)`` is the pair ``(b, a)``.  (python-control and
scipy.signal use descending powers of z; for equal-length numerator and
denominator the arrays coincide -- see :func:`bilateral.control.polynomials.to_tf`.)

Modules:

- :mod:`~bilateral.control.polynomials`  z^-1 polynomial helpers
- :mod:`~bilateral.control.filters`      causal IIR filter stepped sample by sample
- :mod:`~bilateral.control.plant`        motor models, ZOH discretization, identification (eq. 1-4, 57, 62)
- :mod:`~bilateral.control.hinf`         H-infinity S/KS mixed-sensitivity design (eq. 5-16, 58-60); needs control+slycot
- :mod:`~bilateral.control.observers`    RDOB and traditional DOB
- :mod:`~bilateral.control.gpc`          CARIMA / Diophantine j-step predictor (eq. 17-25)
- :mod:`~bilateral.control.reaching`     switching functions and the NMRL reaching law (eq. 37, 56)
- :mod:`~bilateral.control.nsmp`         NSMP control law, bilateral structure, NMRL baseline (eq. 26-39, 61)
- :mod:`~bilateral.control.presets`      the printed parameter sets of the simulation section
- :mod:`~bilateral.control.interface`    the one controller interface (AxisController) every controller implements
- :mod:`~bilateral.control.smith`        integrator-exact nominal model, Smith predictor, reference model
- :mod:`~bilateral.control.robust`       the robust mode: Smith predictor, 2-step sliding-mode law, band-designed RDOB
- :mod:`~bilateral.control.pid_smith`    the industry baseline: PID + Smith predictor, cross-coupling
- :mod:`~bilateral.control.lqg`          the linear-optimal reference: Kalman filter + LQR per axis
- :mod:`~bilateral.control.adaptive`     the adaptive mode: the robust mode + a tracked internal model of the dominant line

The parameters' names, ranges, defaults and descriptions are declared once in
:mod:`bilateral.parameters`; the classes here validate by those declarations.
Only :mod:`hinf` (and the design-time functions of :mod:`robust`) import
python-control/slycot; everything a controller needs at run time imports
numpy only, so the FMUs need nothing else.  Nothing here knows FMI.
"""
