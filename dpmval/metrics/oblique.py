"""Oblique impacts with friction: rigid-body theory and Maw, Barber & Fawcett's angles.

Pure functions of numbers (no I/O, no scene parameters). Notation, for particle 1
hitting particle 2 (or a wall: ``m2 = inf``) with the unit normal ``n`` from 1 towards
the other body and ``t`` the direction of the initial tangential slip of the contact
point: ``v_n > 0`` is the normal approach speed of the centres, ``V_t`` the tangential
slip speed of the contact point (centre velocity plus ``omega x r``),

* normal and tangential effective masses, solid spheres (I = 0.1 m d^2 = 0.4 m r^2)::

      1/m_n = 1/m1 + 1/m2,      1/m_t = 1/m1 + 1/m2 + r1^2/I1 + r2^2/I2

  (two equal spheres or a sphere and a wall: m_n/m_t = 1 + 1/0.4 = 7/2);
* rigid-body impulses (Coulomb friction, normal restitution e, Walton's tangential
  restitution beta of the contact point, beta = 0 for a contact that ends rolling)::

      J_n = m_n (1 + e) v_n
      J_t = mu J_n                  gross sliding throughout, if mu J_n < m_t (1 + beta) V_t
      J_t = m_t (1 + beta) V_t      sticking before separation, otherwise

  after which ``V_t' = V_t - J_t/m_t``, the centres' tangential velocities change by
  ``-J_t/m1`` (and ``+J_t/m2``), and each body spins up by ``J_t r_i / I_i`` about
  ``t x n`` (both in the same sense, like gears);
* Maw, Barber & Fawcett (1976, "The oblique impact of elastic spheres", Wear 38:101-114;
  1981, J. Lubr. Technol. 103:74-80), in the form used by Di Renzo & Di Maio (2004,
  Chem. Eng. Sci. 59:525) and Thornton et al. (2011, Powder Technol. 210:189): with the
  stiffness ratio ``kappa = k_t/k_n`` of the tangential spring to the *incremental*
  normal stiffness at the same overlap, the normalised incidence and rebound angles are::

      psi1 = (kappa/mu) V_t/v_n,      psi2 = (kappa/mu) V_t'/v_n,      chi = kappa m_n/(2 m_t)

  In gross sliding ``psi2 = psi1 - 2 chi (1 + e)`` (``psi1 - 4 chi`` elastic); Maw et
  al. show the elastic contact slides throughout for ``psi1 > 4 chi - 1`` and sticks
  (with a tangential rebound psi2 < 0 from the stored spring energy) for small psi1.

The stiffness ratio of OpenFOAM's pair/wallSpringSliderDashpot: k_t = 8 G* sqrt(R delta)
and the Hertz force 4/3 E* sqrt(R) delta^(3/2) has ``dF/d delta = 2 E* sqrt(R delta)``,
so ``kappa = 4 G*/E*``, constant over the contact. For two bodies of one material
(G* = G/(2(2 - nu)), E* = E/(2(1 - nu^2)) in OpenFOAM's definitions) this is Mindlin's
``kappa = 2(1 - nu)/(2 - nu)``, the value Maw et al. and Thornton et al. use, and chi is
their ``(1 - nu)/(2 - nu) (1 + 1/K^2) = 3.5 (1 - nu)/(2 - nu)``.

Maw et al. solved their problem numerically (a microslip annulus); the theory curve here
(:func:`compliant_impact`) is the continuous-time solution of the same contact problem
with the Mindlin no-slip (linear) tangential spring k_t = 8 G* a, capped at Coulomb's
mu|F_n| and *kept* there while sliding (the classical Cundall-Strack slider), with
OpenFOAM's Hertz normal force and dashpots. It is integrated here with a step 1/4000 of
the contact time (a fine enough step that halving it changes psi2 by < 1e-3), so it is
the dt -> 0 limit against which the codes' dt-convergence is judged.
"""

from __future__ import annotations

import math

import numpy as np

from dpmval.physics import HERTZ_TC, hertz_stiffness

SOLID_SPHERE = 0.1  # I = 0.1 m d^2 (CollidingParcel::momentOfInertia)


def effective_masses(m1: float, d1: float, m2: float = math.inf, d2: float = 0.0
                     ) -> tuple[float, float]:
    """(m_n, m_t): normal and contact-point tangential effective masses (``m2 = inf``:
    a wall)."""
    inv_n = 1.0 / m1 + (0.0 if math.isinf(m2) else 1.0 / m2)
    inv_t = inv_n + (0.5 * d1) ** 2 / (SOLID_SPHERE * m1 * d1**2)
    if not math.isinf(m2):
        inv_t += (0.5 * d2) ** 2 / (SOLID_SPHERE * m2 * d2**2)
    return 1.0 / inv_n, 1.0 / inv_t


def rigid_body_impulses(v_n: float, v_t: float, m_n: float, m_t: float, e: float,
                        mu: float, beta: float = 0.0) -> dict[str, float | str]:
    """Rigid-body J_n, J_t (>= 0, opposing the slip) and the regime.

    ``v_t`` is the contact point's initial slip speed (>= 0). Hand check: a wall impact
    at v_n = 1, V_t = 1 m/s, e = 1, mu = 0.1, m = 1: J_n = 2, mu J_n = 0.2 <
    m_t V_t = 2/7, so it slides and J_t = 0.2.
    """
    j_n = m_n * (1.0 + e) * v_n
    j_stick = m_t * (1.0 + beta) * v_t
    if mu * j_n < j_stick:
        return {"regime": "sliding", "j_n": j_n, "j_t": mu * j_n, "j_stick": j_stick}
    return {"regime": "sticking", "j_n": j_n, "j_t": j_stick, "j_stick": j_stick}


def spin_after(j_t: float, m: float, d: float, omega0: float = 0.0) -> float:
    """Spin about ``t x n`` after a tangential impulse J_t: omega0 + J_t r / I
    (= omega0 + 5 J_t/(m d) for a solid sphere)."""
    return omega0 + j_t * 0.5 * d / (SOLID_SPHERE * m * d * d)


def stiffness_ratio(e_star: float, g_star: float) -> float:
    """kappa = k_t / (dF_n/d delta) = 4 G*/E* for k_t = 8 G* a and Hertz (see module)."""
    return 4.0 * g_star / e_star


def mindlin_ratio(nu: float) -> float:
    """kappa for two bodies of one material: 2 (1 - nu)/(2 - nu) (0.8235 at nu = 0.3)."""
    return 2.0 * (1.0 - nu) / (2.0 - nu)


def chi(kappa: float, m_n: float, m_t: float) -> float:
    """Maw et al.'s chi = kappa m_n/(2 m_t) (= 1.75 kappa for spheres)."""
    return 0.5 * kappa * m_n / m_t


def psi(v_t: float | np.ndarray, v_n: float | np.ndarray, kappa: float, mu: float
        ) -> float | np.ndarray:
    """Normalised angle (kappa/mu) V_t/v_n: psi1 with the incident V_t, psi2 with the
    rebound V_t' (both over the incident v_n); NaN without friction."""
    if mu <= 0.0:
        return np.full(np.shape(v_t), np.nan) if np.ndim(v_t) else float("nan")
    ratio = np.asarray(v_t, dtype=float) / np.asarray(v_n, dtype=float)
    return kappa / mu * ratio if np.ndim(ratio) else float(kappa / mu * ratio)


def psi2_sliding(psi1: float | np.ndarray, chi_value: float, e: float
                 ) -> float | np.ndarray:
    """Gross-sliding line psi2 = psi1 - 2 chi (1 + e) (rigid-body J_t = mu J_n)."""
    return psi1 - 2.0 * chi_value * (1.0 + e)


def compliant_impact(v_n: np.ndarray | float, v_t: np.ndarray | float, *, m_n: float,
                     m_t: float, r_star: float, e_star: float, g_star: float, alpha: float,
                     mu: float, b: float = 1.5, steps: int = 4000
                     ) -> dict[str, np.ndarray]:
    """Continuous-time impact with a Coulomb-capped Mindlin spring (see module).

    Normal (OpenFOAM's law): ``F_n = k_n delta^b + eta dDelta/dt``, ``k_n = 4/3 sqrt(R)
    E*``, ``eta = alpha sqrt(m_n k_n) delta^(1/4)``. Tangential, on the slip
    displacement xi of the contact point (``dxi/dt = V``, ``m_t dV/dt = F_t``):
    ``F_t = -k_t xi - eta V`` while ``k_t |xi| <= mu |F_n|``; otherwise
    ``F_t = -mu |F_n| sign(V)`` and ``xi`` is held at ``mu |F_n|/k_t`` (the spring
    stays at the Coulomb limit). Vectorised over ``v_n`` and ``v_t`` (broadcast);
    kick-drift-kick with ``steps`` steps per Hertz contact time of each entry. Returns
    J_n, J_t (opposing the slip), the rebound slip speed V_t' and normal speed.
    """
    vn0, vt0 = np.broadcast_arrays(np.atleast_1d(np.asarray(v_n, dtype=float)),
                                   np.atleast_1d(np.asarray(v_t, dtype=float)))
    kn = hertz_stiffness(e_star, r_star)
    delta_max = (15.0 * m_n * vn0**2 / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    h = HERTZ_TC * delta_max / vn0 / steps
    n = vt0.size
    delta = np.zeros(n)
    ddot = vn0.copy()               # rate of overlap growth
    vt = vt0.copy()                 # contact-point slip speed along t
    xi = np.zeros(n)
    jn = np.zeros(n)
    jt = np.zeros(n)
    fn = np.zeros(n)
    ft = np.zeros(n)
    active = np.ones(n, dtype=bool)
    for _ in range(50 * steps):
        # half kick with the force of the last evaluation, drift, force, half kick
        ddot -= 0.5 * h * fn / m_n
        vt += 0.5 * h * ft / m_t
        delta += h * ddot * active
        xi += h * vt * active
        active &= delta > 0.0
        if not active.any():
            break
        dpos = np.where(active, delta, 0.0)
        eta = alpha * np.sqrt(m_n * kn) * np.sqrt(np.sqrt(dpos))
        fn = np.where(active, kn * dpos**b + eta * ddot, 0.0)
        kt = 8.0 * g_star * np.sqrt(r_star * dpos)
        limit = mu * np.abs(fn)
        slide = kt * np.abs(xi) > limit
        ft = np.where(slide, -limit * np.sign(vt), -kt * xi - eta * vt)
        ft = np.where(active, ft, 0.0)
        xi = np.where(slide, np.sign(xi) * limit / np.where(kt > 0, kt, 1.0), xi)
        xi = np.where(active, xi, 0.0)
        ddot -= 0.5 * h * fn / m_n
        vt += 0.5 * h * ft / m_t
        jn += h * fn
        jt -= h * ft
    return {"j_n": jn, "j_t": jt, "v_t_after": vt, "v_n_after": -ddot}


def regime_name(psi1: float, chi_value: float, e: float) -> str:
    """'sliding' where the rigid-body contact slides throughout (psi1 >= 2 chi (1 + e),
    the same condition as mu J_n < m_t V_t), else 'sticking'; 'normal' head-on."""
    if not psi1 > 0.0:
        return "normal"
    return "sliding" if psi1 >= 2.0 * chi_value * (1.0 + e) else "sticking"
