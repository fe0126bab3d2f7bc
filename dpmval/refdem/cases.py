"""The paper's 37 collision cases (Tables 1-2) as plain dicts for the reference DEM.

The same cases as the collision suite's, from the one loader
(:func:`dpmval.scenes.paper_cases.load_cases`, the packaged tables of :mod:`dpmval.paper`):
the same inferred set-up and the same default approach speed, so refdem and DPMFoam run
identical impacts.
"""

from __future__ import annotations

from typing import Any

from dpmval.scenes.paper_cases import PAPER_FIT_SPEED, load_cases


def paper_cases(approach_speed: float = PAPER_FIT_SPEED) -> dict[int, dict[str, Any]]:
    """case number -> ``{"params": scene parameters, "paper": the paper's values}``."""
    return {n: {"params": dict(c.params), "paper": dict(c.paper)}
            for n, c in load_cases(approach_speed).items()}
