"""Collision metrics of paper Sect. 4.1, as pure functions of a :class:`CollisionTrace`.

Both backends (DPMFoam and the reference DEM) hand these functions the same per-step
record, so every number here is computed one way for both. Definitions (paper Sect. 4.1):

- ``interp_max_m``: contact distance minus the minimum sampled distance (pair: centre
  distance vs (d1 + d2)/2; wall: centre-to-wall distance vs d1/2);
- ``e_estimated``: sqrt(KE_after / KE_before), KE linear + rotational of all bodies,
  taken at the first and last sample;
- ``t_collision_s``: time of the first sample with distance > contact distance after the
  first sample with distance < contact distance, minus the time of the latter;
- ``impulse_Ns``: integral of particle 1's normal contact force (f1 · n, n the current
  line of centres) over the trace, at the solver's sampling (the samples are the forces
  at the end of each step). Head-on this is |∫ f1 dt|; for oblique impacts it is the
  quantity the paper's theory m·Δv = m (1 + e) v cos 30° describes, and the one its
  Table 2 numbers match (``collision_inferences.md``). ``impulse_total_Ns`` = |∫ f1 dt|;
- theoretical impulse m·Δv = m*·(1 + e)·v_n, the normal momentum change of particle 1 for
  an impact with restitution e and normal approach speed v_n (the closed-form Hertz
  numbers each result carries come from :func:`dpmval.physics.hertz_impact`);
- tangential quantities (:func:`tangential_metrics`, theory in :mod:`dpmval.metrics.oblique`)
  are taken in the frame of the line of centres ``n`` at the deepest sample and the
  initial slip direction ``t`` of the contact point, from the first and last samples
  (momentum changes, so they do not depend on how finely the force was sampled).
"""

from __future__ import annotations

import math

import numpy as np

from dpmval.metrics.trace import CollisionTrace


def theoretical_impulse(m_star: float, v_n: float, e: float) -> float:
    """m·Δv of particle 1: m*·(1 + e)·v_n (paper: 4.0758e-5 N·s for Table 1)."""
    return m_star * (1.0 + e) * v_n


def distances(trace: CollisionTrace) -> tuple[np.ndarray, float]:
    """Per-sample distance that decides contact, and the contact distance."""
    if trace.is_wall:
        return trace.wall_x - trace.x1[:, 0], 0.5 * trace.d1
    return np.linalg.norm(trace.x2 - trace.x1, axis=1), 0.5 * (trace.d1 + trace.d2)


def normal_on_1(trace: CollisionTrace) -> np.ndarray:
    """Unit vector of the normal force on particle 1 (from the other body towards 1)."""
    if trace.is_wall:
        return np.tile([-1.0, 0.0, 0.0], (len(trace.t), 1))
    sep = trace.x1 - trace.x2
    return sep / np.linalg.norm(sep, axis=1)[:, None]


def kinetic_energy(trace: CollisionTrace) -> np.ndarray:
    """Linear + rotational kinetic energy of the moving bodies at every sample."""
    def body(m: float, d: float, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        inertia = 0.1 * m * d**2  # solid sphere, as CollidingParcel::momentOfInertia
        return 0.5 * m * np.sum(u**2, axis=1) + 0.5 * inertia * np.sum(w**2, axis=1)

    ke = body(trace.m1, trace.d1, trace.u1, trace.omega1)
    if not trace.is_wall:
        ke = ke + body(trace.m2, trace.d2, trace.u2, trace.omega2)
    return ke


def contact_window(dist: np.ndarray, contact: float) -> tuple[int | None, int | None]:
    """(first sample inside, first later sample outside) or None where there is none."""
    inside = np.flatnonzero(dist < contact)
    if inside.size == 0:
        return None, None
    start = int(inside[0])
    after = np.flatnonzero(dist[start:] > contact)
    return start, (start + int(after[0])) if after.size else None


def _integrate(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Trapezoid over samples; equals the rectangle sum when the force is 0 at both ends."""
    dt = np.diff(t)
    return np.sum(0.5 * (y[1:] + y[:-1]) * dt.reshape((-1,) + (1,) * (y.ndim - 1)), axis=0)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return float("nan")
    return math.degrees(math.acos(float(np.clip(np.dot(a, b) / (na * nb), -1.0, 1.0))))


def collision_metrics(trace: CollisionTrace, impulse_theory: float | None = None
                      ) -> dict[str, float | bool | None]:
    """All Sect. 4.1 metrics of one impact (plus oblique-impact extras).

    ``impulse_theory`` (m·Δv from the parameters, :func:`theoretical_impulse`) gives
    ``impulse_error_pct``; without it the measured normal momentum change of particle 1
    is used. Incidence/rebound angles are between the relative velocity and the line of
    centres at the deepest sample.
    """
    t = np.asarray(trace.t, dtype=float)
    dist, contact = distances(trace)
    start, end = contact_window(dist, contact)
    nhat = normal_on_1(trace)
    f1 = np.asarray(trace.f1, dtype=float)
    f_n = np.sum(f1 * nhat, axis=1)
    f_t = f1 - f_n[:, None] * nhat
    j_vec = _integrate(t, f1)
    impulse = float(_integrate(t, f_n))
    ke = kinetic_energy(trace)
    kmin = int(np.argmin(dist))
    n_c = -nhat[kmin]  # line of centres 1 -> other body, at the deepest sample
    j_momentum = trace.m1 * float(np.dot(trace.u1[0] - trace.u1[-1], n_c))
    theory = j_momentum if impulse_theory is None else float(impulse_theory)
    w0 = trace.u1[0] - (0 if trace.is_wall else trace.u2[0])
    w1 = trace.u1[-1] - (0 if trace.is_wall else trace.u2[-1])
    out: dict[str, float | bool | None] = {
        "contact": start is not None,
        "separated": end is not None,
        "interp_max_m": float(contact - dist.min()),
        "e_estimated": float(math.sqrt(ke[-1] / ke[0])) if ke[0] > 0 else float("nan"),
        # (an end implies a start: contact_window finds the end after it)
        "t_collision_s": (float(t[end] - t[start]) if start is not None and end is not None
                          else float("nan")),
        "t_contact_start_s": float(t[start]) if start is not None else float("nan"),
        "contact_samples": int(end - start) if start is not None and end is not None else 0,
        "impulse_Ns": impulse,
        "impulse_total_Ns": float(np.linalg.norm(j_vec)),
        "impulse_tangential_Ns": float(np.linalg.norm(_integrate(t, f_t))),
        "impulse_momentum_Ns": j_momentum,
        "impulse_theory_Ns": theory,
        "impulse_error_pct": 100.0 * (impulse - theory) / theory if theory else float("nan"),
        "peak_force_N": float(np.max(np.linalg.norm(f1, axis=1))),
        "peak_normal_force_N": float(np.max(f_n)),
        "incidence_angle_deg": _angle_deg(w0, n_c),
        "rebound_angle_deg": _angle_deg(-w1, n_c),
        # normal restitution of the relative velocity (the paper's Table 2 e values
        # follow this, not its stated kinetic-energy definition)
        "e_normal": (float(-np.dot(w1, n_c) / np.dot(w0, n_c)) if np.dot(w0, n_c) > 0
                     else float("nan")),
        "spin1_rad_s": float(np.linalg.norm(trace.omega1[-1])),
        "spin2_rad_s": (float("nan") if trace.is_wall
                        else float(np.linalg.norm(trace.omega2[-1]))),
        "ke_before_J": float(ke[0]),
        "ke_after_J": float(ke[-1]),
    }
    return out


def contact_point_velocity(trace: CollisionTrace, n: np.ndarray, k: int) -> np.ndarray:
    """Slip velocity of 1's contact point relative to the other body's at sample k:
    ``w + (r1 omega1 + r2 omega2) x n`` (OpenFOAM's USlip plus its normal part; wall:
    ``u1 + r1 omega1 x n``)."""
    w = trace.u1[k] - (0.0 if trace.is_wall else trace.u2[k])
    s = 0.5 * trace.d1 * trace.omega1[k]
    if not trace.is_wall:
        s = s + 0.5 * trace.d2 * trace.omega2[k]
    return w + np.cross(s, n)


def tangential_metrics(trace: CollisionTrace) -> dict[str, float]:
    """Tangential impulse, restitutions, spins and slip of one impact (first/last sample).

    ``n`` is the line of centres 1 -> other at the deepest sample, ``t`` the unit initial
    slip of the contact point perpendicular to ``n`` (the initial centre velocity's when
    the contact point does not slip), ``a = t x n`` the spin axis friction drives.
    ``jt_Ns`` = m1 (u1_0 - u1_end)·t (> 0 when friction opposes the slip);
    ``et_centre`` = v_t'/v_t of the relative centre velocity; ``beta_contact`` =
    -V_t'/V_t of the contact point (Walton's tangential restitution: -1 sliding without
    loss of slip, 0 rolling, > 0 reversed); spins are along ``a``. NaN where undefined.
    """
    dist, _ = distances(trace)
    kmin = int(np.argmin(dist))
    n = -normal_on_1(trace)[kmin]
    last = len(trace.t) - 1
    vc0 = contact_point_velocity(trace, n, 0)
    vc1 = contact_point_velocity(trace, n, last)
    w0 = trace.u1[0] - (0 if trace.is_wall else trace.u2[0])
    w1 = trace.u1[-1] - (0 if trace.is_wall else trace.u2[-1])
    slip = vc0 - np.dot(vc0, n) * n
    if np.linalg.norm(slip) < 1e-12 * max(float(np.linalg.norm(w0)), 1e-300):
        slip = w0 - np.dot(w0, n) * n
    nan = float("nan")
    if np.linalg.norm(slip) < 1e-12 * max(float(np.linalg.norm(w0)), 1e-300):
        jt = float(np.linalg.norm(trace.m1 * (trace.u1[0] - trace.u1[-1])
                                  - trace.m1 * np.dot(trace.u1[0] - trace.u1[-1], n) * n))
        return {"jt_Ns": jt, "vn_in_m_s": float(np.dot(w0, n)), "vt_in_m_s": 0.0,
                "vt_out_m_s": 0.0, "slip_in_m_s": 0.0, "slip_out_m_s": 0.0,
                "et_centre": nan, "beta_contact": nan, "spin1_axial_rad_s": nan,
                "spin2_axial_rad_s": nan}
    t = slip / np.linalg.norm(slip)
    a = np.cross(t, n)
    vt0, vt1 = float(np.dot(w0, t)), float(np.dot(w1, t))
    s0, s1 = float(np.dot(vc0, t)), float(np.dot(vc1, t))
    return {
        "jt_Ns": float(trace.m1 * np.dot(trace.u1[0] - trace.u1[-1], t)),
        "vn_in_m_s": float(np.dot(w0, n)),
        "vt_in_m_s": vt0, "vt_out_m_s": vt1, "slip_in_m_s": s0, "slip_out_m_s": s1,
        "et_centre": vt1 / vt0 if vt0 != 0 else nan,
        "beta_contact": -s1 / s0 if s0 != 0 else nan,
        "spin1_axial_rad_s": float(np.dot(trace.omega1[-1], a)),
        "spin2_axial_rad_s": nan if trace.is_wall else float(np.dot(trace.omega2[-1], a)),
    }


def force_curve(trace: CollisionTrace) -> dict[str, np.ndarray]:
    """Force–time curve of particle 1 (Fig. 5): time from first contact, |f1| and f·n."""
    dist, contact = distances(trace)
    start, _ = contact_window(dist, contact)
    t0 = trace.t[start] if start is not None else trace.t[0]
    f1 = np.asarray(trace.f1, dtype=float)
    return {"t_s": np.asarray(trace.t) - t0, "force_N": np.linalg.norm(f1, axis=1),
            "normal_force_N": np.sum(f1 * normal_on_1(trace), axis=1),
            "overlap_m": contact - dist}
