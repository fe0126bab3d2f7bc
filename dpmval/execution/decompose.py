"""Choose and report the ``simple`` decomposition of a box bed for ``np`` ranks.

The bed's particles sit in the bottom of the column, so cutting the height leaves most
ranks with gas only: cut the width first, and only when the width has too few cells per
rank add cuts in the height. The report counts the initial particles per subdomain so
a poor choice is visible before a cluster hour is spent on it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpmval.scenes.bed import initial_positions

MIN_CELLS_PER_CUT = 3  # a subdomain thinner than this is mostly processor boundary


def choose_decomposition(params: dict[str, Any], n: int | None = None) -> tuple[int, int, int]:
    """(x, y, z) split for ``n`` ranks (default ``params["np"]``): width first, then height."""
    n = int(n if n is not None else params.get("np", 1))
    ny_max = max(params["cells_width"] // MIN_CELLS_PER_CUT, 1)
    best = None
    for ny in range(min(n, ny_max), 0, -1):
        if n % ny == 0:
            nz = n // ny
            if nz <= max(params["cells_height"] // MIN_CELLS_PER_CUT, 1):
                best = (1, ny, nz)
                break
    return best or (1, min(n, params["cells_width"]), max(n // params["cells_width"], 1))


def decomposition_report(params: dict[str, Any], split: tuple[int, int, int] | None = None,
                         positions: np.ndarray | None = None) -> dict[str, Any]:
    """Cells and initial particles per subdomain of a ``simple`` split, and the imbalance."""
    split = split or choose_decomposition(params)
    nx, ny, nz = split
    pos = initial_positions(params) if positions is None else positions
    lo = np.array([-params["depth"] / 2, -params["width"] / 2, 0.0])
    size = np.array([params["depth"], params["width"], params["height"]])
    rel = np.clip((pos - lo) / size, 0, 1 - 1e-12)
    ijk = (rel * np.array(split)).astype(int)
    sub = ijk[:, 0] + nx * (ijk[:, 1] + ny * ijk[:, 2])
    counts = np.bincount(sub, minlength=nx * ny * nz)
    cells = params["cells_depth"] * params["cells_width"] * params["cells_height"]
    mean = counts.mean() if counts.size else 0.0
    return {
        "split": split, "ranks": nx * ny * nz, "cells_per_rank": cells / (nx * ny * nz),
        "particles_per_rank": counts.tolist(),
        "particle_imbalance": float(counts.max() / mean) if mean else 1.0,
    }
