"""The compiled step loop's C engine: its sources (cosim_engine.c, .h) and how it is built (build.py)."""
