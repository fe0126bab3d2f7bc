"""The two-body impact scene (COLLISION_SPEC) on the reference DEM.

Positions come from :func:`dpmval.scenes.collision_params.initial_geometry` and the run
length from ``CollisionScene.n_steps``, the same functions the DPMFoam scene renders its
case from, so both backends start from the same state and sample the same steps.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material
from dpmval.scenes.collision_params import (
    COLLISION_SPEC,
    check_collision_params,
    initial_geometry,
    pair_alpha,
    wall_alpha,
)


def resolve(params: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and check, accepting an already resolved dict as well."""
    full = COLLISION_SPEC.resolve(params)
    check_collision_params(full)
    return full


def materials(p: dict[str, Any], keep_history: bool = False) -> Material:
    """OpenFOAM's pair and wall coefficients for the scene parameters (``keep_history``:
    the A/B switch of :mod:`dpmval.refdem.contact`, not an OpenFOAM option)."""
    crs = float(p["collision_resolution_steps"])
    wcrs = p["wall_collision_resolution_steps"]
    wcrs = crs if wcrs is None else float(wcrs)
    pair = pair_material(p["youngs_modulus"], p["poisson_ratio"], pair_alpha(p), p["b"],
                         p["friction"], p["cohesion_energy_density"], crs, keep_history)
    wall = wall_material(p["youngs_modulus"], p["poisson_ratio"], p["wall_youngs_modulus"],
                         p["wall_poisson_ratio"], wall_alpha(p), p["b"], p["wall_friction"],
                         p["wall_cohesion_energy_density"], wcrs, keep_history)
    return Material(np.array(pair), np.array(wall))


def hertz_contact(m_eff: float, r_eff: float, estar: float, speed: float
                  ) -> tuple[float, float, float]:
    """Elastic Hertz impact with kN = 4/3 sqrt(R) E*: (max overlap, peak force, duration)."""
    kn = 4.0 / 3.0 * math.sqrt(r_eff) * estar
    dmax = (1.25 * m_eff * speed**2 / kn) ** 0.4
    fmax = kn * dmax**1.5
    # t = 2 dmax/v * int_0^1 dx/sqrt(1-x^(5/2)) = 2.9432 dmax/v
    return dmax, fmax, 2.943193 * dmax / speed


def n_steps(p: dict[str, Any]) -> int:
    """Fluid steps to run: the DPMFoam scene's rule (end_time, or Hertz-sized)."""
    from dpmval.scenes.collision import CollisionScene

    return int(CollisionScene().n_steps(p))


def build_system(params: dict[str, Any], keep_history: bool = False
                 ) -> tuple[DemSystem, dict[str, Any]]:
    """The DemSystem of the impact scene at t = 0, and the scene geometry."""
    p = resolve(params)
    geo = initial_geometry(p)
    mat = materials(p, keep_history)
    if p["target"] == "wall":
        wall_x = float(geo["wall_x"])
        sysm = DemSystem(x=np.array([geo["x1"]], float), v=np.array([p["u1"]], float),
                         omega=np.array([p["omega1"]], float), d=np.array([p["d1"]]),
                         rho=np.array([p["rho1"]]), material=mat,
                         planes=np.array([[-1.0, 0.0, 0.0, -wall_x]]))
    else:
        sysm = DemSystem(x=np.array([geo["x1"], geo["x2"]], float),
                         v=np.array([p["u1"], p["u2"]], float),
                         omega=np.array([p["omega1"], p["omega2"]], float),
                         d=np.array([p["d1"], p["d2"]]),
                         rho=np.array([p["rho1"], p["rho2"]]), material=mat)
    return sysm, geo
