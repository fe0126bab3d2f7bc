"""Contact physics of OpenFOAM's pairSpringSliderDashpot / wallSpringSliderDashpot, once.

Every part of dpmval that needs a contact fact takes it from here: the scenes (run
length, geometry), the reference DEM (its material constants and the sub-cycle rule it
compiles), the metrics and the stability predictions. Two copies of one formula drift
apart (the contact-time constant had two values, 2.9431256 and 2.943193), and a cache
key that hashes the code a result came from must find that code in one place.

- **Effective moduli** as the models' constructors define them (E and nu are cloud-wide,
  so a pair is two identical bodies): pair ``E* = E/(2(1 - nu^2))``,
  ``G* = G/(2(2 - nu))`` with ``G = E/(2(1 + nu))``; wall
  ``1/E* = (1 - nu_p^2)/E_p + (1 - nu_w^2)/E_w``,
  ``G* = 1/(2((2 + nu_p - nu_p^2)/E_p + (2 + nu_w - nu_w^2)/E_w))``.
- **Hertz**: ``F = k delta^(3/2)`` with ``k = 4/3 E* sqrt(R*)``; the elastic impact at
  normal speed v (energy balance 1/2 m* v^2 = 2/5 k delta^(5/2)) has
  ``delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`` and lasts
  ``tc = HERTZ_TC delta_max / v`` with ``HERTZ_TC = 2 int_0^1 dx / sqrt(1 - x^(5/2))
  = (4/5) B(2/5, 1/2)`` (= 2.9432752; equivalently tc = 2.868 (m*^2/(R* E*^2 v))^(1/5)).
- **Damping**: OpenFOAM's dashpot ``etaN = alpha sqrt(m* kN) delta^(1/4)`` and the
  restitution it gives, ``alpha = -sqrt(5) ln e / sqrt(ln^2 e + pi^2)``, both ways.
- **Sub-cycling**: ``nSubCycles = ceil(dt / (5.429675 R (rho/(E* sqrt U))^0.4 / CRS))``
  per model (``collisionResolutionSteps`` = CRS), the maximum of the pair and wall models
  per fluid step (``PairCollision::nSubCycles``), each sub-step ``dt / nSubCycles``.

Plain Python on floats (``math`` only): importing it costs nothing, and the reference DEM
compiles the sub-cycle functions with numba as they are
(:func:`dpmval.refdem.integrate.numba_twins`), so they keep to what numba compiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

VSMALL = 1.0e-300  # OpenFOAM's VSMALL for double precision

#: tc = HERTZ_TC * delta_max / v: 2 int_0^1 dx / sqrt(1 - x^(5/2)) = (4/5) B(2/5, 1/2)
#: (substitute u = x^(5/2)); B from log-gamma, exact to round-off
HERTZ_TC = 0.8 * math.exp(math.lgamma(0.4) + math.lgamma(0.5) - math.lgamma(0.9))

#: the literal OpenFOAM v1912 writes in ``nSubCycles`` (pi^(7/5) (5/4)^(2/5) =
#: 5.4296749, rounded there): used as written, so the sub-cycle counts equal DPMFoam's
OF_SUBCYCLE_COEFF = 5.429675


# -- effective moduli --------------------------------------------------------------------

def pair_e_star(E: float, nu: float) -> float:
    """PairSpringSliderDashpot's E* (two bodies of the cloud-wide E, nu)."""
    return E / (2.0 * (1.0 - nu * nu))


def wall_e_star(E_p: float, nu_p: float, E_w: float, nu_w: float) -> float:
    """WallSpringSliderDashpot's E* of a particle (E_p, nu_p) on the wall (E_w, nu_w)."""
    return 1.0 / ((1.0 - nu_p * nu_p) / E_p + (1.0 - nu_w * nu_w) / E_w)


def pair_g_star(E: float, nu: float) -> float:
    """PairSpringSliderDashpot's G* = G/(2(2 - nu)), G = E/(2(1 + nu))."""
    return E / (2.0 * (1.0 + nu)) / (2.0 * (2.0 - nu))


def wall_g_star(E_p: float, nu_p: float, E_w: float, nu_w: float) -> float:
    """WallSpringSliderDashpot's G* (constructor, v1912 lines 196-198)."""
    return 1.0 / (2.0 * ((2.0 + nu_p - nu_p * nu_p) / E_p + (2.0 + nu_w - nu_w * nu_w) / E_w))


# -- Hertz ---------------------------------------------------------------------------------

def hertz_stiffness(e_star: float, r_star: float) -> float:
    """k of F = k delta^(3/2): 4/3 E* sqrt(R*)."""
    return 4.0 / 3.0 * e_star * math.sqrt(r_star)


def hertz_force(delta: float, e_star: float, r_star: float) -> float:
    """Elastic normal force at overlap ``delta``."""
    return hertz_stiffness(e_star, r_star) * delta**1.5


def hertz_overlap(force: float, e_star: float, r_star: float) -> float:
    """Overlap under a static normal ``force`` (the inverse of :func:`hertz_force`)."""
    return (force / hertz_stiffness(e_star, r_star)) ** (2.0 / 3.0) if force > 0 else 0.0


@dataclass(frozen=True)
class HertzImpact:
    """Closed-form elastic impact: maximum overlap, peak force, duration, stiffness k."""

    delta_max_m: float
    f_max_N: float
    t_contact_s: float
    k: float


def hertz_impact(e_star: float, r_star: float, m_star: float, v: float) -> HertzImpact:
    """Elastic Hertz impact at normal approach speed ``v`` (a speed of zero is taken as
    1e-12 m/s: a vanishing impact, not a division by zero)."""
    v = max(v, 1e-12)
    k = hertz_stiffness(e_star, r_star)
    delta = (15.0 * m_star * v**2 / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    return HertzImpact(delta_max_m=delta, f_max_N=k * delta**1.5,
                       t_contact_s=HERTZ_TC * delta / v, k=k)


# -- damping --------------------------------------------------------------------------------

def alpha_from_restitution(e: float) -> float:
    """OpenFOAM's Hertzian dashpot ``alpha`` for a coefficient of restitution e."""
    if e >= 1.0:
        return 0.0
    ln_e = math.log(e)
    return -math.sqrt(5.0) * ln_e / math.sqrt(ln_e**2 + math.pi**2)


def restitution_from_alpha(alpha: float) -> float:
    """Inverse of :func:`alpha_from_restitution` (0 <= alpha < sqrt(5))."""
    if alpha <= 0.0:
        return 1.0
    # alpha^2 (ln²e + π²) = 5 ln²e  ->  ln²e = alpha² π² / (5 - alpha²)
    ln_e = -math.pi * alpha / math.sqrt(5.0 - alpha**2)
    return math.exp(ln_e)


# -- sub-cycling (numba compiles these as they are: floats and math only) --------------------

def sub_cycles(dt: float, r: float, rho: float, e_star: float, u: float, crs: float) -> int:
    """One contact model's ``nSubCycles`` for a fluid step ``dt``: the model's smallest
    radius ``r``, densest ``rho`` and fastest speed ``u``, ``crs`` its
    collisionResolutionSteps. The estimate is ~0.61x the true Hertz contact time."""
    t_min = OF_SUBCYCLE_COEFF * r * math.pow(rho / (e_star * math.sqrt(u) + VSMALL), 0.4) / crs
    return max(1, int(math.ceil(dt / t_min)))


def pair_sub_cycles(dt: float, d_min: float, rho_max: float, e_star: float, u_max: float,
                    crs: float) -> int:
    """The pair model's count: R = d_min/4 (two of the smallest spheres), U = 2 u_max."""
    return sub_cycles(dt, d_min / 4.0, rho_max, e_star, 2 * u_max, crs)


def wall_sub_cycles(dt: float, d_min: float, rho_max: float, e_star: float, u_max: float,
                    crs: float) -> int:
    """The wall model's count: R = d_min/2, U = u_max (the wall does not move)."""
    return sub_cycles(dt, d_min / 2.0, rho_max, e_star, u_max, crs)


def sub_cycle_count(dmin: float, rhomax: float, umax: float, pair_estar: float,
                    pair_crs: float, wall_estar: float, wall_crs: float, dt: float) -> int:
    """``PairCollision::nSubCycles``: the larger of the pair and wall models' counts for
    the cloud's smallest d, densest rho and fastest surface speed
    ``umax = max(|U| + |omega| d/2)``; each sub-step is ``dt / count``."""
    return max(pair_sub_cycles(dt, dmin, rhomax, pair_estar, umax, pair_crs),
               wall_sub_cycles(dt, dmin, rhomax, wall_estar, umax, wall_crs))
