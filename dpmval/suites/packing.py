"""A refdem packing of the bed scene's bed, as ``dpmval refdem pack`` settles it.

The keyword arguments are built from the bed scene's own defaults (:data:`BED_DEFAULTS`:
walls, restitution, gravity) exactly as its ``packing=settled`` builds them
(:func:`dpmval.scenes.bed.scene.settled_packing`), so the default bed reuses this entry of the
packing cache; :data:`GOLDSCHMIDT` is that bed's box (paper Table 3).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from dpmval.physics import alpha_from_restitution
from dpmval.refdem.packing_store import cached_settle_packing
from dpmval.scenes.bed.scene import BED_SPEC

BED_DEFAULTS = BED_SPEC.defaults()
GOLDSCHMIDT = {"n": BED_DEFAULTS["n_particles"],
               "box_min": (-BED_DEFAULTS["depth"] / 2, -BED_DEFAULTS["width"] / 2, 0.0),
               "box_max": (BED_DEFAULTS["depth"] / 2, BED_DEFAULTS["width"] / 2,
                           BED_DEFAULTS["height"])}


def settle_bed_packing(*, n: int, d: float, rho: float, box_min: Sequence[float],
                       box_max: Sequence[float], E: float, nu: float, mu: float,
                       alpha: float | None = None, wall_alpha: float | None = None,
                       seed: int = 0, log: Callable[[str], None] | None = None
                       ) -> tuple[np.ndarray, dict[str, Any]]:
    """Settle (or fetch from the packing cache) ``n`` spheres in the box; ``alpha`` /
    ``wall_alpha`` default to the bed scene's restitutions (only the cache key sees the
    pair one: settling damps harder anyway). Returns the positions and the record of
    :func:`dpmval.refdem.packing_store.cached_settle_packing`."""
    bed = BED_DEFAULTS
    kwargs: dict[str, Any] = {
        "n": n, "d": d, "rho": rho, "box_min": tuple(box_min), "box_max": tuple(box_max),
        "E": E, "nu": nu,
        "alpha": alpha_from_restitution(bed["restitution"]) if alpha is None else alpha,
        "mu": mu, "wall_E": bed["wall_youngs_modulus"], "wall_nu": bed["wall_poisson_ratio"],
        "wall_alpha": (alpha_from_restitution(bed["wall_restitution"]) if wall_alpha is None
                       else wall_alpha),
        "wall_mu": bed["wall_friction"], "g": bed["gravity"]}
    if seed:
        kwargs["seed"] = seed
    return cached_settle_packing(log=log, **kwargs)
