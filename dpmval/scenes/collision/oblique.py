"""The tangential fields of every impact result (both backends), measured and in theory.

:func:`oblique_fields` joins the measured tangential quantities of a trace
(:func:`dpmval.metrics.collision.tangential_metrics`) with the rigid-body theory of
:mod:`dpmval.metrics.oblique` for the scene's parameters. The theory takes the initial
state from the trace's first sample (the parameters' initial condition, not a result)
and the frame from the deepest sample, exactly as the measurement does.

The tangential impulse is measured twice: ``jt_Ns`` from particle 1's angular momentum
change (``I1 Delta omega1 . a / r1``: the normal force has no moment, so this is the
integral of the tangential contact force however the line of centres turns during a
pair contact), and ``jt_linear_Ns`` from its linear momentum along ``t`` (exact for a
wall; for a pair it mixes in ~(tangential travel / (r1 + r2)) of J_n through the frame).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dpmval.metrics.collision import (
    contact_point_velocity,
    distances,
    normal_on_1,
    tangential_metrics,
)
from dpmval.metrics.oblique import (
    chi,
    effective_masses,
    psi,
    regime_name,
    rigid_body_impulses,
    spin_after,
    stiffness_ratio,
)
from dpmval.metrics.trace import CollisionTrace
from dpmval.scenes.collision.params import contact_constants, g_star

NAN = float("nan")


def friction(params: dict[str, Any]) -> float:
    return params["wall_friction"] if params["target"] == "wall" else params["friction"]


def pct(value: float, ref: float) -> float:
    return 100.0 * (value - ref) / ref if ref and math.isfinite(ref) else NAN


def oblique_fields(trace: CollisionTrace, params: dict[str, Any]) -> dict[str, Any]:
    """Measured tangential quantities, psi1/psi2 and the rigid-body theory of one impact."""
    tm = tangential_metrics(trace)
    cc = contact_constants(params)
    wall = params["target"] == "wall"
    m1, d1 = trace.m1, trace.d1
    m2, d2 = (math.inf, 0.0) if wall else (trace.m2, trace.d2)
    m_n, m_t = effective_masses(m1, d1, m2, d2)
    mu = friction(params)
    kappa = stiffness_ratio(cc["e_star"], g_star(params))
    x = chi(kappa, m_n, m_t)
    e = cc["e"]
    v_n, slip = tm["vn_in_m_s"], tm["slip_in_m_s"]
    rb = rigid_body_impulses(v_n, slip, m_n, m_t, e, mu)
    j_t = float(rb["j_t"])
    # spin axis a = t x n: the measured spin gained along it (initial spin included)
    dist_kmin = int(np.argmin(distances(trace)[0]))
    w1_0 = _axial_initial(trace, dist_kmin, 1)
    jt_ang = ((tm["spin1_axial_rad_s"] - w1_0) * 0.1 * m1 * d1**2 / (0.5 * d1)
              if math.isfinite(tm["spin1_axial_rad_s"]) else tm["jt_Ns"])
    spin1_th = spin_after(j_t, m1, d1, w1_0) if slip > 0 else NAN
    spin2_th = NAN if wall or not slip > 0 else spin_after(
        j_t, m2, d2, _axial_initial(trace, dist_kmin, 2))
    vt_out_th = tm["vt_in_m_s"] - j_t / m_n
    slip_out_th = slip - j_t / m_t
    psi1 = float(psi(slip, v_n, kappa, mu))  # a float for float arguments
    out = {
        "jt_Ns": float(jt_ang), "jt_linear_Ns": tm["jt_Ns"],
        "jn_theory_Ns": float(rb["j_n"]), "jt_theory_Ns": j_t,
        "jt_error_pct": pct(jt_ang, j_t) if slip > 0 else NAN,
        "regime": regime_name(psi1, x, e) if math.isfinite(psi1) else
        ("normal" if not slip > 0 else "frictionless"),
        "vn_in_m_s": v_n, "slip_in_m_s": slip, "slip_out_m_s": tm["slip_out_m_s"],
        "vt_in_m_s": tm["vt_in_m_s"], "vt_out_m_s": tm["vt_out_m_s"],
        "et_centre": tm["et_centre"],
        "et_centre_theory": vt_out_th / tm["vt_in_m_s"] if tm["vt_in_m_s"] else NAN,
        "beta_contact": tm["beta_contact"],
        "beta_contact_theory": -slip_out_th / slip if slip > 0 else NAN,
        "spin1_axial_rad_s": tm["spin1_axial_rad_s"],
        "spin2_axial_rad_s": tm["spin2_axial_rad_s"],
        "spin1_theory_rad_s": spin1_th, "spin2_theory_rad_s": spin2_th,
        "spin1_error_pct": pct(tm["spin1_axial_rad_s"], spin1_th),
        "rebound_angle_theory_deg": math.degrees(math.atan2(abs(vt_out_th), e * v_n)),
        "kappa": kappa, "chi": x, "mu": mu, "m_n_kg": m_n, "m_t_kg": m_t,
        "psi1": psi1, "psi2": psi(tm["slip_out_m_s"], v_n, kappa, mu),
        "psi2_rigid": psi(slip_out_th, v_n, kappa, mu),
    }
    return {k: (float(v) if isinstance(v, (float, int, np.floating)) else v)
            for k, v in out.items()}


def _axial_initial(trace: CollisionTrace, kmin: int, body: int) -> float:
    """Initial spin of a body along the frame's a = t x n (0 for the usual start)."""
    omega = trace.omega1[0] if body == 1 else trace.omega2[0]
    if not np.any(omega):
        return 0.0
    n = -normal_on_1(trace)[kmin]
    vc0 = contact_point_velocity(trace, n, 0)
    slip = vc0 - np.dot(vc0, n) * n
    if not np.linalg.norm(slip):
        return 0.0
    t = slip / np.linalg.norm(slip)
    return float(np.dot(omega, np.cross(t, n)))
