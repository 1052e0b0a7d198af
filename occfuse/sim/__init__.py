"""Simulation: logs a robot would write, with their ground truth."""
