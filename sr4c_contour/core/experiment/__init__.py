"""Experiments: scenario schema, the closed loop run in one process, run records and metrics."""
