"""Sweeps of many small cases that make one validation (``oblique``)."""
