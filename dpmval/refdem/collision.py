"""Alias module: the collision scene imports ``simulate_collision`` from here."""

from __future__ import annotations

from dpmval.refdem.backend import run_collision as simulate_collision

__all__ = ["simulate_collision"]
