"""The two-body impact scene (COLLISION_SPEC) on the reference DEM.

:func:`impact_geometry` is the single definition of where the bodies start, how long
the run is and what OpenFOAM's constants are; the DPMFoam scene should take its initial
positions from here too, so both backends start from bit-identical states.

Geometry (see collision_params): relative velocity ``w = u1 - u2``; the line of centres
at contact ``n = cos(a) w^ + sin(a) s^`` with ``s^ = z^ x w^`` (normalised; ``x^ x w^``
if w is along z). The contact point at first touch is the origin, and both bodies are
moved back along their own velocities by ``t0 = gap/|w|``. For a wall the plane is
x = 0 (outward normal -x) and particle 1 starts at ``-(r1, 0, 0) - u1 t0``.

Default ``gap``: three fluid steps of approach plus half a sub-cycle, so first contact
falls in the middle of a sub-cycle and never on a step boundary (where a round-off sized
overlap could be seen by one backend and not the other). Default ``end_time``: the
approach plus three Hertz contact times (elastic, at the impact speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material, n_sub_cycles
from dpmval.scenes.collision_params import (
    COLLISION_SPEC,
    check_collision_params,
    pair_alpha,
    wall_alpha,
)


@dataclass(frozen=True)
class ImpactGeometry:
    x1: tuple[float, float, float]
    x2: tuple[float, float, float] | None  # None for a wall impact
    wall_x: float  # NaN for a pair impact
    t_approach: float  # time to first contact
    n_steps: int  # fluid steps to run
    dt: float
    n_sub_initial: int  # nSubCycles at t = 0
    hertz_time: float  # elastic Hertz contact time (OpenFOAM's E*)


def resolve(params: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and check, accepting an already resolved dict as well."""
    full = COLLISION_SPEC.resolve(params)
    check_collision_params(full)
    return full


def materials(p: dict[str, Any]) -> Material:
    """OpenFOAM's pair and wall coefficients for the scene parameters."""
    crs = float(p["collision_resolution_steps"])
    wcrs = p["wall_collision_resolution_steps"]
    wcrs = crs if wcrs is None else float(wcrs)
    pair = pair_material(p["youngs_modulus"], p["poisson_ratio"], pair_alpha(p), p["b"],
                         p["friction"], p["cohesion_energy_density"], crs)
    wall = wall_material(p["youngs_modulus"], p["poisson_ratio"], p["wall_youngs_modulus"],
                         p["wall_poisson_ratio"], wall_alpha(p), p["b"], p["wall_friction"],
                         p["wall_cohesion_energy_density"], wcrs)
    return Material(np.array(pair), np.array(wall))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / math.sqrt(float(v @ v))


def hertz_contact(m_eff: float, r_eff: float, estar: float, speed: float
                  ) -> tuple[float, float, float]:
    """Elastic Hertz impact with kN = 4/3 sqrt(R) E*: (max overlap, peak force, duration)."""
    kn = 4.0 / 3.0 * math.sqrt(r_eff) * estar
    dmax = (1.25 * m_eff * speed**2 / kn) ** 0.4
    fmax = kn * dmax**1.5
    # t = 2 dmax/v * int_0^1 dx/sqrt(1-x^(5/2)) = 2.9432 dmax/v
    return dmax, fmax, 2.943193 * dmax / speed


def impact_geometry(params: dict[str, Any]) -> ImpactGeometry:
    """Initial positions, run length and sub-cycle count of the impact scene."""
    p = resolve(params)
    mat = materials(p)
    r1 = p["d1"] / 2
    u1 = np.asarray(p["u1"], float)
    dt = p["dt"]
    m1 = p["rho1"] * (math.pi / 6.0 * p["d1"] ** 3)
    wall = p["target"] == "wall"
    if wall:
        u2 = np.zeros(3)
        d = np.array([p["d1"]])
        rho = np.array([p["rho1"]])
        v = u1[None, :]
        om = np.asarray(p["omega1"], float)[None, :]
        r_eff, m_eff, estar = r1, m1, mat.wall[0]
    else:
        u2 = np.asarray(p["u2"], float)
        d = np.array([p["d1"], p["d2"]])
        rho = np.array([p["rho1"], p["rho2"]])
        v = np.stack([u1, u2])
        om = np.stack([np.asarray(p["omega1"], float), np.asarray(p["omega2"], float)])
        r2 = p["d2"] / 2
        m2 = p["rho2"] * (math.pi / 6.0 * p["d2"] ** 3)
        r_eff = r1 * r2 / (r1 + r2)
        m_eff = m1 * m2 / (m1 + m2)
        estar = mat.pair[0]
    inertia = 0.1 * rho * (math.pi / 6.0 * d**3) * d**2
    n0 = int(n_sub_cycles(v, om * inertia[:, None], d, rho, inertia, mat.pair, mat.wall, dt))
    w = u1 - u2
    speed = math.sqrt(float(w @ w))
    gap = p["gap"]
    if gap is None:
        gap = (3.0 + 0.5 / n0) * dt * speed
    t0 = gap / speed
    if wall:
        x1 = np.array([-r1, 0.0, 0.0]) - u1 * t0
        x2 = None
        wall_x = 0.0
        normal_speed = u1[0]
    else:
        what = _unit(w)
        side = np.cross([0.0, 0.0, 1.0], what)
        if float(side @ side) < 1e-20:
            side = np.cross([1.0, 0.0, 0.0], what)
        side = _unit(side)
        a = math.radians(p["impact_angle_deg"])
        nhat = math.cos(a) * what + math.sin(a) * side
        x1 = -r1 * nhat - u1 * t0
        x2 = p["d2"] / 2 * nhat - u2 * t0
        wall_x = float("nan")
        normal_speed = speed * math.cos(a)
    _, _, th = hertz_contact(m_eff, r_eff, estar, max(normal_speed, 1e-12))
    end = p["end_time"]
    if end is None:
        end = t0 + 3.0 * th
    n_steps = max(1, int(math.ceil(end / dt - 1e-9)))
    return ImpactGeometry(tuple(map(float, x1)), None if x2 is None else tuple(map(float, x2)),
                          wall_x, t0, n_steps, dt, n0, th)


def build_system(params: dict[str, Any]) -> tuple[DemSystem, ImpactGeometry]:
    """The DemSystem of the impact scene at t = 0."""
    p = resolve(params)
    geo = impact_geometry(p)
    mat = materials(p)
    if p["target"] == "wall":
        sysm = DemSystem(x=np.array([geo.x1]), v=np.array([p["u1"]], float),
                         omega=np.array([p["omega1"]], float), d=np.array([p["d1"]]),
                         rho=np.array([p["rho1"]]), material=mat,
                         planes=np.array([[-1.0, 0.0, 0.0, -geo.wall_x]]))
    else:
        sysm = DemSystem(x=np.array([geo.x1, geo.x2]),
                         v=np.array([p["u1"], p["u2"]], float),
                         omega=np.array([p["omega1"], p["omega2"]], float),
                         d=np.array([p["d1"], p["d2"]]),
                         rho=np.array([p["rho1"], p["rho2"]]), material=mat)
    return sysm, geo
