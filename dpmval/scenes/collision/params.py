"""Parameters of the generic impact scene, shared by the DPMFoam and reference-DEM backends.

Geometry: particle 1 moves with ``u1`` and particle 2 (``target = "particle"``) with
``u2``, or particle 1 hits a plane wall (``target = "wall"``) whose outward normal is
-x. The relative velocity sets the approach direction; ``impact_angle_deg`` is the angle
between the relative velocity and the line of centres at first contact (0 = head-on), so
particle 2 is offset sideways by (r1 + r2)·sin(angle). ``gap`` is the surface gap left
along the approach path at t = 0 (default: about 2.5 time steps of approach, rounded so
that first contact falls in the middle of a collision sub-cycle: :func:`default_gap`).
:func:`initial_geometry` computes the start positions; both backends use it.

Restitution is given as ``restitution`` (e) or ``alpha`` (OpenFOAM's damping parameter;
:func:`dpmval.physics.alpha_from_restitution` converts). At most one may be set; with
neither, the tutorial's alpha (0.02 pair, 0.01 wall) is used.
Young's modulus and Poisson ratio are cloud-wide in OpenFOAM (``constantProperties``),
so both particles share them; the wall has its own.

The run length (:func:`n_steps`: first contact plus ~1.3 Hertz contact times) is here
too, with the geometry: the DPMFoam scene renders its case from both, and the reference
DEM's adapter (:mod:`dpmval.execution.refdem`) runs the same steps from the same start.
"""

from __future__ import annotations

import math
from typing import Any

from dpmval.errors import ParameterError
from dpmval.params import Param, ParamSpec
from dpmval.physics import (
    alpha_from_restitution,
    hertz_impact,
    pair_e_star,
    pair_g_star,
    restitution_from_alpha,
    sub_cycle_count,
    wall_e_star,
    wall_g_star,
)

DEFAULT_PAIR_ALPHA = 0.02
DEFAULT_WALL_ALPHA = 0.01
PAPER_MASS = 2526.0 * math.pi / 6 * 0.0025**3  # 2.0666e-5 kg
TC_FACTOR = 1.3            # run this many Hertz contact times after first contact
TC_FACTOR_COHESION = 2.0   # cohesion lengthens the contact (paper case 23: 1.3x Hertz)
TAIL_STEPS = 3             # samples after the expected separation


def _p(name: str, default: Any, unit: str = "", doc: str = "", **kw: Any) -> Param:
    return Param(name=name, default=default, unit=unit, doc=doc, **kw)


COLLISION_SPEC = ParamSpec((
    _p("target", "particle", doc="what particle 1 hits", kind=str,
       choices=("particle", "wall")),
    _p("d1", 0.0025, "m", "diameter of particle 1", low=0, low_open=True, high=1.0),
    _p("d2", 0.0025, "m", "diameter of particle 2", low=0, low_open=True, high=1.0),
    _p("rho1", 2526.0, "kg/m^3", "density of particle 1", low=0, low_open=True),
    _p("rho2", 2526.0, "kg/m^3", "density of particle 2", low=0, low_open=True),
    _p("youngs_modulus", 1e8, "Pa", "particles' Young's modulus E", low=0, low_open=True),
    _p("poisson_ratio", 0.35, "", "particles' Poisson ratio nu", low=-1, high=0.5,
       low_open=True, high_open=True),
    _p("restitution", None, "", "pair restitution e (or give alpha)", low=0, high=1,
       low_open=True, optional=True),
    _p("alpha", None, "", "pair dashpot alpha (OpenFOAM; default 0.02 as in the "
       "Goldschmidt tutorial); exclusive with restitution",
       low=0, high=math.sqrt(5), high_open=True, optional=True),
    _p("b", 1.5, "", "Hertz exponent b of pairSpringSliderDashpot", low=1, high=2),
    _p("friction", 0.1, "", "pair friction coefficient mu", low=0),
    _p("cohesion_energy_density", 0.0, "J/m^3", "pair cohesion energy density", low=0),
    _p("use_equivalent_size", False, "", "OpenFOAM useEquivalentSize", kind=bool),
    _p("wall_youngs_modulus", 1e8, "Pa", "wall Young's modulus", low=0, low_open=True),
    _p("wall_poisson_ratio", 0.23, "", "wall Poisson ratio", low=-1, high=0.5,
       low_open=True, high_open=True),
    _p("wall_restitution", None, "", "wall restitution e (or give wall_alpha)", low=0,
       high=1, low_open=True, optional=True),
    _p("wall_alpha", None, "", "wall dashpot alpha (default 0.01 as in the tutorial); "
       "exclusive with wall_restitution",
       low=0, high=math.sqrt(5), high_open=True, optional=True),
    _p("wall_friction", 0.09, "", "wall friction coefficient", low=0),
    _p("wall_cohesion_energy_density", 0.0, "J/m^3", "wall cohesion energy density", low=0),
    _p("u1", (1.0, 0.0, 0.0), "m/s", "initial velocity of particle 1", kind="vector"),
    _p("u2", (-1.0, 0.0, 0.0), "m/s", "initial velocity of particle 2 (ignored for wall)",
       kind="vector"),
    _p("omega1", (0.0, 0.0, 0.0), "rad/s", "initial angular velocity of particle 1",
       kind="vector"),
    _p("omega2", (0.0, 0.0, 0.0), "rad/s", "initial angular velocity of particle 2",
       kind="vector"),
    _p("impact_angle_deg", 0.0, "deg", "angle between relative velocity and line of "
       "centres at contact", low=0, high=90, high_open=True),
    _p("gap", None, "m", "initial surface gap along the approach (default: ~2.5 steps "
       "of approach, first contact mid-sub-cycle)", low=0, optional=True),
    _p("dt", 1e-5, "s", "time step", low=0, low_open=True, high=1.0),
    _p("collision_resolution_steps", 12, "", "pair collisionResolutionSteps", kind=int,
       low=1, high=100000),
    _p("wall_collision_resolution_steps", None, "", "wall collisionResolutionSteps "
       "(default: the pair value)", kind=int, low=1, high=100000, optional=True),
    _p("end_time", None, "s", "simulated time (default: sized from the Hertz contact "
       "time)", low=0, low_open=True, optional=True),
))


def pair_alpha(params: dict[str, Any]) -> float:
    """The OpenFOAM alpha of the pair contact, from ``alpha`` or ``restitution``."""
    if params["restitution"] is not None:
        return alpha_from_restitution(params["restitution"])
    return DEFAULT_PAIR_ALPHA if params["alpha"] is None else float(params["alpha"])


def wall_alpha(params: dict[str, Any]) -> float:
    if params["wall_restitution"] is not None:
        return alpha_from_restitution(params["wall_restitution"])
    return DEFAULT_WALL_ALPHA if params["wall_alpha"] is None else float(params["wall_alpha"])


def check_collision_params(params: dict[str, Any]) -> None:
    """Cross-parameter rules: exclusive e/alpha, an actual approach, a sane wall impact."""
    if params["restitution"] is not None and params["alpha"] is not None:
        raise ParameterError("restitution", params["restitution"],
                             "either restitution or alpha, not both")
    if params["wall_restitution"] is not None and params["wall_alpha"] is not None:
        raise ParameterError("wall_restitution", params["wall_restitution"],
                             "either wall_restitution or wall_alpha, not both")
    u1 = params["u1"]
    u2 = params["u2"] if params["target"] == "particle" else (0.0, 0.0, 0.0)
    rel = [a - b for a, b in zip(u1, u2, strict=True)]
    speed = math.sqrt(sum(c * c for c in rel))
    if speed == 0.0:
        raise ParameterError("u1", u1, "a relative velocity (u1 - u2) that is not zero")
    if params["target"] == "wall" and rel[0] <= 0.0:
        raise ParameterError("u1", u1, "a positive x component: the wall is at +x and "
                             "particle 1 must move towards it")
    if params["target"] == "wall" and params["impact_angle_deg"] != 0.0:
        raise ParameterError("impact_angle_deg", params["impact_angle_deg"],
                             "0 for a wall impact (set the obliquity through u1)")


DEFAULT_GAP_STEPS = 2.5  # contact starts mid-step: no sample sits exactly on first contact


def initial_sub_cycles(params: dict[str, Any]) -> int:
    """DPMFoam's collision sub-cycles per step at t = 0 (constant until first contact:
    no body forces act), from the rule both backends share."""
    wall = params["target"] == "wall"
    idx = ("1",) if wall else ("1", "2")
    dmin = min(params["d" + i] for i in idx)
    rhomax = max(params["rho" + i] for i in idx)
    umax = max(math.sqrt(sum(c * c for c in params["u" + i]))
               + math.sqrt(sum(c * c for c in params["omega" + i])) * params["d" + i] / 2
               for i in idx)
    E, nu = params["youngs_modulus"], params["poisson_ratio"]
    crs = float(params["collision_resolution_steps"])
    wcrs = params["wall_collision_resolution_steps"]
    wcrs = crs if wcrs is None else float(wcrs)
    wall_estar = wall_e_star(E, nu, params["wall_youngs_modulus"],
                             params["wall_poisson_ratio"])
    return sub_cycle_count(dmin, rhomax, umax, pair_e_star(E, nu), crs, wall_estar, wcrs,
                           params["dt"])


def default_gap(params: dict[str, Any]) -> float:
    """About DEFAULT_GAP_STEPS steps of approach, put mid-sub-cycle: (floor(2.5 n0) +
    0.5)/n0 steps for n0 sub-cycles per step.

    A plain 2.5 steps puts first contact exactly on a sub-cycle boundary whenever n0 is
    even; the first overlap is then a rounding-sized ~1e-19 m whose sign and size differ
    between DPMFoam and any other code, and the dashpot (∝ overlap^1/4) turns that into
    1e-5 N differences. Mid-sub-cycle, the first overlap is half a sub-step of approach.
    """
    n0 = initial_sub_cycles(params)
    speed = math.sqrt(sum(c * c for c in relative_velocity(params)))
    return (math.floor(DEFAULT_GAP_STEPS * n0) + 0.5) / n0 * params["dt"] * speed


def _unit(v: tuple[float, ...] | list[float]) -> list[float]:
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def relative_velocity(params: dict[str, Any]) -> list[float]:
    """u1 - u2 (u1 alone for a wall impact): the approach direction of the scene."""
    u2 = params["u2"] if params["target"] == "particle" else (0.0, 0.0, 0.0)
    return [a - b for a, b in zip(params["u1"], u2, strict=True)]


def initial_geometry(params: dict[str, Any]) -> dict[str, Any]:
    """Start positions, the contact normal and the time of first contact.

    Particle 2 (or the wall) is placed so that, moving on the initial velocities, the
    surfaces touch after travelling ``gap`` along the relative velocity, with the line of
    centres at ``impact_angle_deg`` to it. The pair's midpoint is at the origin; a wall
    impact puts particle 1 at the origin and the wall plane at ``wall_x``. Returned:
    ``x1``, ``x2`` (None for a wall), ``wall_x`` (None for a pair), ``normal`` (unit
    vector 1 -> 2 at contact), ``t_contact`` (s) and ``gap`` (m).
    """
    r1 = params["d1"] / 2
    r2 = params["d2"] / 2
    w = relative_velocity(params)
    speed = math.sqrt(sum(c * c for c in w))
    what = _unit(w)
    gap = params["gap"]
    if gap is None:
        gap = default_gap(params)
    if params["target"] == "wall":
        wall_x = r1 + gap * what[0]
        return {"x1": (0.0, 0.0, 0.0), "x2": None, "wall_x": wall_x, "normal": (1.0, 0.0, 0.0),
                "t_contact": gap / speed, "gap": gap}
    # sideways unit vector, perpendicular to the approach; in the x-y plane when possible
    ref = (0.0, 1.0, 0.0) if abs(what[1]) < 0.9 else (0.0, 0.0, 1.0)
    dot = sum(a * b for a, b in zip(ref, what, strict=True))
    side = _unit([a - dot * b for a, b in zip(ref, what, strict=True)])
    theta = math.radians(params["impact_angle_deg"])
    normal = [math.cos(theta) * a + math.sin(theta) * b for a, b in zip(what, side, strict=True)]
    # x2 - x1 moves with u2 - u1 = -w: after gap/|w| it equals (r1 + r2)·normal
    sep = [(r1 + r2) * n + gap * a for n, a in zip(normal, what, strict=True)]
    x1 = tuple(-0.5 * s for s in sep)
    x2 = tuple(0.5 * s for s in sep)
    return {"x1": x1, "x2": x2, "wall_x": None, "normal": tuple(normal),
            "t_contact": gap / speed, "gap": gap}


def particle_mass(d: float, rho: float) -> float:
    return rho * math.pi / 6.0 * d**3


def contact_constants(params: dict[str, Any]) -> dict[str, float]:
    """OpenFOAM's Hertz constants of the scene's contact (E*, R*, m*, normal speed, e).

    Pair: E* of the cloud-wide E, nu (:func:`dpmval.physics.pair_e_star`);
    R* = r1 r2 / (r1 + r2); m* = m1 m2 / (m1 + m2). Wall: E* of particle and wall
    (:func:`dpmval.physics.wall_e_star`); R* = r1; m* = m1.
    """
    r1, r2 = params["d1"] / 2, params["d2"] / 2
    m1 = particle_mass(params["d1"], params["rho1"])
    E, nu = params["youngs_modulus"], params["poisson_ratio"]
    w = relative_velocity(params)
    speed = math.sqrt(sum(c * c for c in w))
    if params["target"] == "wall":
        e_star = wall_e_star(E, nu, params["wall_youngs_modulus"],
                             params["wall_poisson_ratio"])
        r_star, m_star = r1, m1
        v_n = w[0]
        alpha = wall_alpha(params)
    else:
        m2 = particle_mass(params["d2"], params["rho2"])
        e_star = pair_e_star(E, nu)
        r_star = r1 * r2 / (r1 + r2)
        m_star = m1 * m2 / (m1 + m2)
        v_n = speed * math.cos(math.radians(params["impact_angle_deg"]))
        alpha = pair_alpha(params)
    return {"e_star": e_star, "r_star": r_star, "m_star": m_star, "v_n": v_n,
            "speed": speed, "alpha": alpha, "e": restitution_from_alpha(alpha), "m1": m1}


def g_star(params: dict[str, Any]) -> float:
    """OpenFOAM's G* of the scene's contact (:func:`dpmval.physics.pair_g_star` for the
    cloud-wide E, nu; :func:`~dpmval.physics.wall_g_star` with the wall's own)."""
    E, nu = params["youngs_modulus"], params["poisson_ratio"]
    if params["target"] == "wall":
        return wall_g_star(E, nu, params["wall_youngs_modulus"], params["wall_poisson_ratio"])
    return pair_g_star(E, nu)


def timing(params: dict[str, Any]) -> dict[str, float]:
    """Hertz contact time and the first-contact time that size the run."""
    cc = contact_constants(params)
    tc = hertz_impact(cc["e_star"], cc["r_star"], cc["m_star"], cc["v_n"])
    return {"tc_hertz": tc.t_contact_s, "t_contact": initial_geometry(params)["t_contact"]}


def n_steps(params: dict[str, Any]) -> int:
    """Fluid steps to run: ``end_time``, or first contact + TC_FACTOR Hertz contact times
    (TC_FACTOR_COHESION with cohesion) + TAIL_STEPS samples after the separation."""
    dt = params["dt"]
    if params["end_time"] is not None:
        return max(1, math.ceil(params["end_time"] / dt - 1e-9))
    tim = timing(params)
    cohesive = (params["cohesion_energy_density"] > 0
                if params["target"] == "particle"
                else params["wall_cohesion_energy_density"] > 0)
    factor = TC_FACTOR_COHESION if cohesive else TC_FACTOR
    return math.ceil((tim["t_contact"] + factor * tim["tc_hertz"]) / dt) + TAIL_STEPS
