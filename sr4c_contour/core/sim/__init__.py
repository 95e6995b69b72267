"""The simulated plant: rigid-body dynamics, friction, encoders, delay, safe-state brake."""
