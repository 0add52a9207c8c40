"""Pure-Python plant-side models (no FMI): motor, transport delay, signal
sources and measurement noise.  The plant FMUs in ``plants/`` are thin faces
over these classes and the scenario simulator uses the very same classes."""
