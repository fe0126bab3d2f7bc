"""OpenFOAM v1912's collision sub-cycle rule, as one plain-Python function.

``PairSpringSliderDashpot::nSubCycles`` and ``WallSpringSliderDashpot::nSubCycles``,
maximised as ``PairCollision::nSubCycles`` does. Plain Python (math only) so that the
collision scene's geometry (:func:`dpmval.scenes.collision_params.initial_geometry`,
which places first contact mid-sub-cycle) can use it without importing numba, while
:mod:`dpmval.refdem.integrate` compiles the very same function with ``njit``: one
formula, two callers.
"""

from __future__ import annotations

import math

VSMALL = 1.0e-300  # OpenFOAM's VSMALL for double precision


def sub_cycle_count(dmin: float, rhomax: float, umax: float, pair_estar: float,
                    pair_crs: float, wall_estar: float, wall_crs: float, dt: float) -> int:
    """Sub-cycles per fluid step ``dt`` for the cloud's smallest d, densest rho and
    fastest surface speed ``umax = max(|U| + |omega| d/2)``.

    Pair: R = dmin/4, U = 2 umax; wall: R = dmin/2, U = umax; each
    ``ceil(dt / (5.429675 R (rho/(E* sqrt U))^0.4 / collisionResolutionSteps))``.
    """
    rpair = dmin / 4.0
    upair = 2 * umax
    tpair = (5.429675 * rpair * math.pow(rhomax / (pair_estar * math.sqrt(upair) + VSMALL),
                                         0.4)
             / pair_crs)
    rwall = dmin / 2.0
    twall = (5.429675 * rwall * math.pow(rhomax / (wall_estar * math.sqrt(umax) + VSMALL),
                                         0.4)
             / wall_crs)
    return max(1, int(math.ceil(dt / tpair)), int(math.ceil(dt / twall)))
