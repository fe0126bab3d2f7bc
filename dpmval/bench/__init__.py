"""Benchmarks: commands that print measured ratios, never timed assertions."""
