"""The FMI 2.0 co-simulation calling-sequence modes of a pythonfmu face, and each type's neutral value."""

INSTANTIATED = "instantiated"
INIT_MODE = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
TERMINATED = "terminated"
ERROR = "error"

DEFAULT = {"Real": 0.0, "Integer": 0, "Enumeration": 1, "Boolean": False, "String": ""}
"""A variable's value when its declaration has no start value."""
