"""The per-step record of a two-body impact, produced identically by every backend.

DPMFoam and the reference DEM both hand the collision metrics a :class:`CollisionTrace`,
so "same numbers from both backends" is a comparison of two instances of this class.
Samples are taken where DPMFoam's output takes them: at the end of each fluid time step
(after all move-collide subcycles). Index 0 is the initial state at t = start.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np


@dataclass
class CollisionTrace:
    """Arrays over samples k = 0..K-1; per-particle arrays have shape (K, 3).

    ``f1``/``f2`` are the contact forces on each particle as the solver reports them at the
    sample (OpenFOAM's parcel ``f``); ``torque1``/``torque2`` likewise. For a wall impact
    the ``*2`` arrays hold NaN and ``wall_x`` the wall's plane position.
    """

    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    omega1: np.ndarray
    omega2: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    torque1: np.ndarray
    torque2: np.ndarray
    d1: float
    d2: float
    m1: float
    m2: float
    wall_x: float = float("nan")

    @property
    def is_wall(self) -> bool:
        """A particle-wall impact (``wall_x`` set), as opposed to a particle pair."""
        return bool(np.isfinite(self.wall_x))

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """Flatten into a dict of arrays (for the result cache's npz)."""
        return {prefix + f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "") -> CollisionTrace:
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            value = arrays[prefix + f.name]
            kwargs[f.name] = float(value) if np.ndim(value) == 0 else np.asarray(value)
        return cls(**kwargs)
