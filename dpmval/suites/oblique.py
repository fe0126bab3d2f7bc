"""``dpmval oblique``: incidence 0-85 deg x contact resolution, pair and wall, two materials.

Every case is the generic impact scene (:mod:`dpmval.scenes.collision.scene`) run through the
executor layer (so the result cache and ``--executor slurm`` apply), on three backends:
``openfoam`` (DPMFoam v1912), ``refdem`` (its contact model transcribed; must agree to
round-off) and ``refdem-kept`` (the same with the tangential spring kept at the Coulomb
limit instead of reset to zero while sliding: the A/B switch of
:mod:`dpmval.refdem.contact`).

The contact resolution N is the Hertz contact time over the collision sub-step
(dt / nSubCycles). It is swept through ``collision_resolution_steps`` at a fluid step of
an eighth of the contact time: refining the fluid step itself refines the same
sub-step (nSubCycles = ceil(dt / (t_est / CRS))) at the price of many more fluid steps,
each one written out by the trace function objects. CRS 4-4000 gives N ~ 10-10000.

Reference per case: the rigid-body theory (:mod:`dpmval.metrics.oblique`) for the
gross-sliding check (tangential impulse and spin within 2 %, the tolerance of the issue:
rigid-body J_t = mu J_n is exact for a contact that slides throughout); for the
dt-convergence verdict, the continuous-time solution of the same contact problem
(:func:`~dpmval.metrics.oblique.compliant_impact`), the dt -> 0 limit a consistent
scheme must approach, in both regimes.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval.errors import CheckFailed, ParameterError
from dpmval.execution import CaseJob
from dpmval.execution.local import LocalExecutor
from dpmval.metrics.oblique import (
    chi,
    compliant_impact,
    effective_masses,
    psi,
    spin_after,
    stiffness_ratio,
)
from dpmval.physics import alpha_from_restitution, hertz_impact
from dpmval.scenes.collision.params import (
    COLLISION_SPEC,
    contact_constants,
    g_star,
    initial_sub_cycles,
)
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.suites.oblique_figures import convergence_figure, psi_figure

log = logging.getLogger(__name__)

#: glass-like (soda-lime glass beads) and ceramic-like (alumina; Kharaz, Gorham & Salman
#: 2001, Powder Technol. 120:281, the DEM oblique-impact benchmark of Chung & Ooi 2011,
#: Granular Matter 13:643: E 380 GPa, nu 0.23, rho 4000, mu 0.092); the wall is the same
#: material, so kappa = 2(1 - nu)/(2 - nu) for wall and pair alike
MATERIALS: dict[str, dict[str, float]] = {
    "glass": {"rho": 2500.0, "E": 6.3e10, "nu": 0.22, "mu": 0.35, "e": 0.95},
    "alumina": {"rho": 4000.0, "E": 3.8e11, "nu": 0.23, "mu": 0.092, "e": 0.98},
}
DIAMETER = 0.005   # m (Kharaz et al.'s 5 mm spheres)
SPEED = 3.9        # m/s, relative approach speed (Kharaz et al.)
STEPS_PER_CONTACT_FLUID = 8  # fluid step = Hertz contact time / 8 (the per-step
# trace samples the contact; stability.py warns below ~6 samples)
TOL_PCT = 2.0      # gross sliding: J_t and spin vs rigid-body theory (the 2 %)
BACKENDS = ("openfoam", "refdem", "refdem-kept")
#: the tangential contact model each backend runs, which any budget on the tangential
#: errors assumes: DPMFoam v1912 resets the spring to zero when the contact slides
#: (PairSpringSliderDashpot.C 265-274; refdem transcribes it), refdem-kept keeps it at the
#: Coulomb limit (the A/B switch); only the kept spring converges to theory as dt -> 0
TANGENTIAL_MODEL = {
    "openfoam": "reset: DPMFoam v1912's tangential spring, zeroed when the contact slides",
    "refdem": "reset: DPMFoam v1912's tangential spring, zeroed when the contact slides "
              "(refdem transcribes it)",
    "refdem-kept": "kept: the tangential spring kept at the Coulomb limit while sliding",
}

PROFILES: dict[str, dict[str, Any]] = {
    # seconds: one material, a sliding and a sticking incidence, two resolutions
    "smoke": {"materials": ("alumina",), "targets": ("wall", "particle"),
              "angles": (20.0, 60.0), "crs": (4, 400)},
    # ~2 min on 2 busy cores: every 5 deg, three decades of resolution
    "quick": {"materials": ("glass", "alumina"), "targets": ("wall", "particle"),
              "angles": tuple(float(a) for a in range(0, 90, 5)),
              "crs": (4, 40, 400, 4000)},
    "paper": {"materials": ("glass", "alumina"), "targets": ("wall", "particle"),
              "angles": tuple(float(a) for a in np.arange(0.0, 87.5, 2.5)),
              "crs": (2, 4, 10, 20, 40, 100, 200, 400, 1000, 2000, 4000, 10000)},
}

ROW_FIELDS = (
    "material", "target", "angle_deg", "crs", "dt_s", "steps_per_contact", "backend",
    "regime", "psi1", "psi2", "psi2_rigid", "psi2_compliant",
    "jt_Ns", "jt_linear_Ns", "jt_theory_Ns", "jt_error_pct", "jt_compliant_Ns",
    "jt_vs_compliant_pct", "jn_theory_Ns", "spin1_axial_rad_s", "spin1_theory_rad_s",
    "spin1_error_pct", "spin2_axial_rad_s", "spin2_theory_rad_s", "spin1_compliant_rad_s",
    "spin1_vs_compliant_pct", "et_centre", "et_centre_theory", "beta_contact",
    "beta_contact_theory", "rebound_angle_deg", "rebound_angle_theory_deg", "e_normal",
    "impulse_error_pct", "kappa", "chi", "mu", "key", "cached", "wall_s",
)


def case_params(material: str, target: str, angle_deg: float, crs: int,
                perturb: float = 0.0) -> dict[str, Any]:
    """Scene parameters of one impact: relative speed SPEED at ``angle_deg`` to the
    normal; pair: both spheres at SPEED/2, line of centres at the angle; wall: u1 at the
    angle to the wall normal (+x). ``perturb``: the speed scaled by (1 + perturb), a
    round-off member of the baseline's noise band (1e-12: the step, rounded to 3 digits,
    is unchanged)."""
    m = MATERIALS[material]
    speed = SPEED * (1.0 + perturb)
    th = math.radians(angle_deg)
    p: dict[str, Any] = {
        "target": target, "d1": DIAMETER, "d2": DIAMETER, "rho1": m["rho"], "rho2": m["rho"],
        "youngs_modulus": m["E"], "poisson_ratio": m["nu"],
        "wall_youngs_modulus": m["E"], "wall_poisson_ratio": m["nu"],
        "friction": m["mu"], "wall_friction": m["mu"],
        "restitution": m["e"], "wall_restitution": m["e"],
        "collision_resolution_steps": int(crs),
    }
    if target == "wall":
        p["u1"] = (speed * math.cos(th), speed * math.sin(th), 0.0)
    else:
        p.update(u1=(0.5 * speed, 0.0, 0.0), u2=(-0.5 * speed, 0.0, 0.0),
                 impact_angle_deg=angle_deg)
    p["dt"] = fluid_step(p)
    return p


def fluid_step(p: dict[str, Any]) -> float:
    """The Hertz contact time at the normal approach speed over STEPS_PER_CONTACT_FLUID,
    3 digits."""
    full = COLLISION_SPEC.resolve({**p, "dt": 1.0})
    cc = contact_constants(full)
    tc = hertz_impact(cc["e_star"], cc["r_star"], cc["m_star"], cc["v_n"]).t_contact_s
    dt = tc / STEPS_PER_CONTACT_FLUID
    return float(f"{dt:.3g}")


def plan(profile: str, perturb: float = 0.0) -> list[dict[str, Any]]:
    """The sweep of a profile: one entry per (material, target, angle, crs)."""
    if profile not in PROFILES:
        raise ParameterError("profile", profile, "one of " + ", ".join(PROFILES))
    pr = PROFILES[profile]
    return [{"material": m, "target": t, "angle_deg": a, "crs": c,
             "params": case_params(m, t, a, c, perturb)}
            for m in pr["materials"] for t in pr["targets"] for a in pr["angles"]
            for c in pr["crs"]]


def label(entry: dict[str, Any], backend: str) -> str:
    return (f"{entry['material']}-{entry['target']}-a{entry['angle_deg']:04.1f}"
            f"-crs{entry['crs']}-{backend}")


def run_oblique(profile: str, out_dir: Path, *, executor: Any = None, force: bool = False,
                backends: tuple[str, ...] = BACKENDS, perturb: float = 0.0) -> dict[str, Any]:
    """Run (or fetch from the cache) the sweep and write every output; returns the rows,
    checks, verdicts and the A/B table (``perturb``: see :func:`case_params`)."""
    entries = plan(profile, perturb)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = CollisionScene()
    executor = executor or LocalExecutor(progress=False)
    tasks = [(e, b) for e in entries for b in backends]
    jobs = [CaseJob("collision", scene.resolve(e["params"]),
                    out_dir / "cases" / label(e, b), backend=b, force=force,
                    label=label(e, b)) for e, b in tasks]
    raw = executor.run(jobs)
    theory = compliant_theory(tasks, raw)
    rows = [make_row(e, b, r, ref) for (e, b), r, ref in zip(tasks, raw, theory,
                                                                strict=True)]
    analysis = analyse(rows)
    write_csv(out_dir / "oblique.csv", rows)
    tmp = out_dir / ".oblique_summary.json.tmp"
    tmp.write_text(json.dumps({"profile": profile, "perturb": perturb, **analysis}, indent=2,
                              default=float), encoding="utf-8")
    tmp.replace(out_dir / "oblique_summary.json")
    curves = theory_curves(entries)
    psi_figure(rows, curves, out_dir / "fig_oblique_psi.png")
    convergence_figure(rows, out_dir / "fig_oblique_convergence.png")
    return {"rows": rows, **analysis}


# -- theory -----------------------------------------------------------------------------

def _group_constants(entry: dict[str, Any]) -> dict[str, Any]:
    """Contact constants of a (material, target) group, from one of its cases."""
    return _constants(entry["params"])


def _constants(params: dict[str, Any]) -> dict[str, Any]:
    p = COLLISION_SPEC.resolve(params)
    cc = contact_constants(p)
    m1 = cc["m1"]
    m2 = math.inf if p["target"] == "wall" else m1
    m_n, m_t = effective_masses(m1, p["d1"], m2, p["d2"])
    return {"m_n": m_n, "m_t": m_t, "r_star": cc["r_star"], "e_star": cc["e_star"],
            "g_star": g_star(p), "alpha": alpha_from_restitution(cc["e"]),
            "mu": p["wall_friction"] if p["target"] == "wall" else p["friction"],
            "m1": m1, "d1": p["d1"], "v_n": cc["v_n"],
            "v_t": math.sqrt(max(cc["speed"] ** 2 - cc["v_n"] ** 2, 0.0))}


def continuous_theory(params: dict[str, Any], v_n: float | None = None,
                      v_t: float | None = None) -> dict[str, float]:
    """The continuous-time J_t, spin and psi2 of any impact-scene case (Table 2's cases
    in the report), at the run's measured incidence ``v_n``, ``v_t`` (the contact
    point's slip) if given, else at the nominal one of a start without spin."""
    c = _constants(params)
    v_n = c["v_n"] if v_n is None else v_n
    v_t = c["v_t"] if v_t is None else v_t
    r = compliant_impact(v_n, v_t, m_n=c["m_n"], m_t=c["m_t"],
                         r_star=c["r_star"], e_star=c["e_star"], g_star=c["g_star"],
                         alpha=c["alpha"], mu=c["mu"])
    kappa = stiffness_ratio(c["e_star"], c["g_star"])
    jt = float(r["j_t"][0])
    return {"jt_Ns": jt, "spin1_rad_s": spin_after(jt, c["m1"], c["d1"]),
            "psi2": float(psi(float(r["v_t_after"][0]), v_n, kappa, c["mu"]))}


def tangential_errors(result: dict[str, Any]) -> dict[str, float]:
    """The tangential impulse's and the spin's error (%) of one impact result, for the
    tools' error budgets (``tune collision``, ``bench collision-grid``, ``stress
    collision``) beside the normal ones; {} for a head-on or frictionless impact.

    Against the theory that is exact for the result's regime: gross sliding, the
    rigid-body theory (J_t = mu J_n for any contact that slides throughout: the result's
    own ``jt_error_pct``, ``spin1_error_pct``); sticking, the continuous-time solution of
    the same contact problem at the run's incidence (:func:`continuous_theory`: the dt ->
    0 limit a consistent scheme approaches; a compliant contact does not end rolling as
    the rigid body does). The errors are the backend's model's (:data:`TANGENTIAL_MODEL`):
    DPMFoam's reset gets them worse as the step is refined, the kept spring converges
    (docs/oblique.md), so a budget on them holds for the model it was measured with."""
    regime = result.get("regime")
    if regime == "sliding":
        return {"jt_error_pct": float(result["jt_error_pct"]),
                "spin_error_pct": float(result["spin1_error_pct"])}
    if regime != "sticking":
        return {}
    p = COLLISION_SPEC.resolve(result["parameters"])
    th = continuous_theory(p, result["vn_in_m_s"], result["slip_in_m_s"])
    m1 = contact_constants(p)["m1"]
    # the initial spin along t x n, as the rigid-body theory of the result took it
    w0 = result["spin1_theory_rad_s"] - spin_after(result["jt_theory_Ns"], m1, p["d1"])
    return {"jt_error_pct": _pct(result["jt_Ns"], th["jt_Ns"]),
            "spin_error_pct": _pct(result["spin1_axial_rad_s"],
                                   spin_after(th["jt_Ns"], m1, p["d1"], w0))}


def compliant_theory(tasks: list[tuple[dict[str, Any], str]],
                     results: list[dict[str, Any]]) -> list[dict[str, float]]:
    """Per run, the continuous-time J_t, spin and psi2 for the run's own incidence.

    The incidence (v_n, V_t) is the run's, in its frame (the line of centres at the
    deepest sample), as for the rigid-body theory: at grazing incidence a pair's line of
    centres turns by ~V_t t_c/(r1 + r2) during the contact (1 % at 85 deg), which moves
    v_n by several % against the nominal SPEED cos(angle).
    """
    out: list[dict[str, float] | None] = [None] * len(tasks)
    groups: dict[tuple, list[int]] = {}
    for i, (e, _) in enumerate(tasks):
        groups.setdefault((e["material"], e["target"]), []).append(i)
    for idx in groups.values():
        c = _constants(tasks[idx[0]][0]["params"])
        v_n = np.array([results[i]["vn_in_m_s"] for i in idx])
        v_t = np.array([results[i]["slip_in_m_s"] for i in idx])
        res = _compliant_from(c, v_n, v_t)
        for k, i in enumerate(idx):
            out[i] = {key: float(val[k]) for key, val in res.items()}
    return cast("list[dict[str, float]]", out)  # every run is in one group: none is None


def _compliant_from(c: dict[str, Any], v_n: np.ndarray, v_t: np.ndarray
                    ) -> dict[str, np.ndarray]:
    r = compliant_impact(v_n, v_t, m_n=c["m_n"], m_t=c["m_t"], r_star=c["r_star"],
                         e_star=c["e_star"], g_star=c["g_star"], alpha=c["alpha"],
                         mu=c["mu"])
    kappa = stiffness_ratio(c["e_star"], c["g_star"])
    jt = r["j_t"]
    return {"jt_Ns": jt, "spin1_rad_s": spin_after(1.0, c["m1"], c["d1"]) * jt,
            # psi of arrays is an array (np.asarray: for the type checker, a no-op here)
            "psi1": np.asarray(psi(v_t, v_n, kappa, c["mu"])),
            "psi2": np.asarray(psi(r["v_t_after"], v_n, kappa, c["mu"])),
            "chi": np.full_like(v_n, chi(kappa, c["m_n"], c["m_t"]))}


def _compliant(entry: dict[str, Any], angles: np.ndarray) -> dict[str, np.ndarray]:
    """The continuous-time theory at nominal incidences (SPEED at ``angles``)."""
    th = np.radians(angles)
    return _compliant_from(_group_constants(entry), SPEED * np.cos(th), SPEED * np.sin(th))


def theory_curves(entries: list[dict[str, Any]]) -> dict[tuple, dict[str, np.ndarray]]:
    """Dense psi2(psi1) curves per (material, target) for the figure."""
    out = {}
    seen = set()
    for e in entries:
        key = (e["material"], e["target"])
        if key in seen:
            continue
        seen.add(key)
        angles = np.concatenate([np.linspace(0.0, 80.0, 161), np.linspace(80.5, 88.0, 16)])
        out[key] = _compliant(e, angles)
    return out


# -- rows and analysis ------------------------------------------------------------------

def make_row(entry: dict[str, Any], backend: str, result: dict[str, Any],
             ref: dict[str, float]) -> dict[str, Any]:
    p = entry["params"]
    full_dt = p["dt"] / initial_sub_cycles(_resolved(p))
    row = {k: result.get(k) for k in ROW_FIELDS}
    row.update(material=entry["material"], target=entry["target"],
               angle_deg=entry["angle_deg"], crs=entry["crs"], dt_s=p["dt"],
               steps_per_contact=result["hertz_t_contact_s"] / full_dt, backend=backend,
               psi2_compliant=ref["psi2"], jt_compliant_Ns=ref["jt_Ns"],
               spin1_compliant_rad_s=ref["spin1_rad_s"])
    row["jt_vs_compliant_pct"] = _pct(result["jt_Ns"], ref["jt_Ns"])
    row["spin1_vs_compliant_pct"] = _pct(result["spin1_axial_rad_s"], ref["spin1_rad_s"])
    return row


def _resolved(p: dict[str, Any]) -> dict[str, Any]:
    return COLLISION_SPEC.resolve(p)


def _pct(value: float, ref: float) -> float:
    if not ref or not math.isfinite(ref) or value is None or not math.isfinite(value):
        return float("nan")
    return 100.0 * (value - ref) / ref


def analyse(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Checks (gross sliding within TOL_PCT), dt-convergence verdicts per regime and
    backend, the reset-vs-kept spin-error table and the refdem-vs-DPMFoam agreement."""
    checks = []
    for r in rows:
        if r["regime"] != "sliding":
            continue
        for metric in ("jt_error_pct", "spin1_error_pct"):
            v = r[metric]
            checks.append({"material": r["material"], "target": r["target"],
                           "angle_deg": r["angle_deg"], "crs": r["crs"],
                           "steps_per_contact": r["steps_per_contact"],
                           "backend": r["backend"], "metric": metric, "value": v,
                           "tol_pct": TOL_PCT, "passed": bool(abs(v) <= TOL_PCT)})
    return {"checks": checks, "verdicts": verdicts(rows), "ab_table": ab_table(rows),
            "agreement": agreement(rows)}


def _by(rows: list[dict[str, Any]], *keys: str) -> dict[tuple, list[dict[str, Any]]]:
    out: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per backend and regime: the worst |J_t error| against the continuous-time theory
    at each resolution, and what it does as the step is refined."""
    out = []
    for (backend, regime), rs in sorted(_by(rows, "backend", "regime").items()):
        if regime not in ("sliding", "sticking"):
            continue
        per_crs = []
        for crs, group in sorted(_by(rs, "crs").items()):
            errs = [abs(r["jt_vs_compliant_pct"]) for r in group
                    if math.isfinite(r["jt_vs_compliant_pct"])]
            spins = [r["spin1_vs_compliant_pct"] for r in group
                     if math.isfinite(r["spin1_vs_compliant_pct"])]
            per_crs.append({"crs": crs[0],
                            "steps_per_contact": float(np.median(
                                [r["steps_per_contact"] for r in group])),
                            "max_abs_jt_error_pct": max(errs) if errs else float("nan"),
                            "mean_spin_error_pct": (float(np.mean(spins)) if spins
                                                    else float("nan"))})
        out.append({"backend": backend, "regime": regime, "per_resolution": per_crs,
                    "verdict": convergence_verdict(
                        [c["max_abs_jt_error_pct"] for c in per_crs])})
    return out


def convergence_verdict(errors: list[float]) -> str:
    """What the worst error does from the coarsest to the finest step (errors ordered
    coarse -> fine): within TOL_PCT at the finest step, or growing, or stuck."""
    errs = [e for e in errors if math.isfinite(e)]
    if len(errs) < 2:
        return "not enough resolutions"
    first, last = errs[0], errs[-1]
    settled = abs(errs[-1] - errs[-2]) <= max(0.1 * abs(errs[-2]), 0.2)
    if last <= TOL_PCT:
        return (f"converges to theory (worst |J_t error| {first:.2f} % at the coarsest "
                f"step, {last:.2f} % at the finest)")
    if last > first + 0.5:
        trend = "moves away from theory as the step is refined"
    else:
        trend = "does not approach theory"
    tail = "settles" if settled else "still changing"
    return (f"{trend}: worst |J_t error| {first:.2f} % at the coarsest step, {last:.2f} % "
            f"at the finest ({tail}; a limit that is not the theory)")


def ab_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Spin error in gross sliding at each resolution, reset (DPMFoam, refdem) vs kept."""
    out = []
    sliding = [r for r in rows if r["regime"] == "sliding"]
    for (crs,), rs in sorted(_by(sliding, "crs").items()):
        entry: dict[str, Any] = {"crs": crs, "steps_per_contact": float(np.median(
            [r["steps_per_contact"] for r in rs]))}
        for backend, group in _by(rs, "backend").items():
            errs = [r["spin1_error_pct"] for r in group]
            entry[f"{backend[0]}_mean_pct"] = float(np.mean(errs))
            entry[f"{backend[0]}_worst_pct"] = float(errs[int(np.argmax(np.abs(errs)))])
        out.append(entry)
    return out


AGREE_FIELDS = ("jt_Ns", "jt_linear_Ns", "spin1_axial_rad_s", "spin2_axial_rad_s",
                "et_centre", "beta_contact", "rebound_angle_deg", "psi2")
#: quantities that are a small difference of two slips (V_t' = V_t - J_t/m_t) are
#: compared relative to the incident slip: beta is V_t'/V_t already, psi2 over psi1
SLIP_SCALE = {"beta_contact": lambda r: 1.0, "psi2": lambda r: abs(r["psi1"])}


def agreement(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Largest relative refdem-vs-DPMFoam difference of each tangential number (beta
    and psi2 relative to the incident slip, see SLIP_SCALE)."""
    idx = {(r["material"], r["target"], r["angle_deg"], r["crs"]): r for r in rows
           if r["backend"] == "openfoam"}
    worst = {f: 0.0 for f in AGREE_FIELDS}
    n = 0
    for r in rows:
        if r["backend"] != "refdem" or r["regime"] == "normal":  # head-on: no tangent
            continue
        o = idx.get((r["material"], r["target"], r["angle_deg"], r["crs"]))
        if o is None:
            continue
        n += 1
        for f in AGREE_FIELDS:
            scale = SLIP_SCALE[f](o) if f in SLIP_SCALE else None
            worst[f] = max(worst[f], rel_diff(r[f], o[f], scale))
    return {"cases": n, **{f"max_rel_{f}": v for f, v in worst.items()}}


def rel_diff(a: float | None, b: float | None, scale: float | None = None) -> float:
    """|a - b| / max(|a|, |b|), or over ``scale`` if given (0 for two zeros or two NaNs:
    the same undefined value)."""
    if a is None or b is None:
        return float("nan")
    if not (math.isfinite(a) and math.isfinite(b)):
        return 0.0 if (math.isnan(a) and math.isnan(b)) else float("inf")
    scale = max(abs(a), abs(b)) if scale is None else scale
    return abs(a - b) / scale if scale > 0 else 0.0


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=ROW_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in ROW_FIELDS})
    tmp.replace(path)


def summary(result: dict[str, Any]) -> str:
    """Text summary: verdicts, the A/B spin table, the agreement, failed checks."""
    lines = ["dt-convergence (J_t against the continuous-time theory):"]
    for v in result["verdicts"]:
        lines.append(f"  {v['backend']:<12} {v['regime']:<9} {v['verdict']}")
    lines.append("spin error in gross sliding vs rigid-body theory, mean (worst) [%]:")
    lines.append(f"  {'CRS':>6} {'N/contact':>10} {'DPMFoam':>18} {'refdem reset':>18} "
                 f"{'refdem kept':>18}")
    for a in result["ab_table"]:
        cells = [f"{a[b + '_mean_pct']:8.2f} ({a[b + '_worst_pct']:7.2f})"
                 if f"{b}_mean_pct" in a else "-" for b in BACKENDS]
        lines.append(f"  {a['crs']:>6} {a['steps_per_contact']:10.1f} "
                     + " ".join(f"{c:>18}" for c in cells))
    ag = result["agreement"]
    lines.append(f"refdem vs DPMFoam on {ag['cases']} cases, largest relative difference: "
                 + ", ".join(f"{k[8:]} {v:.1e}" for k, v in ag.items() if k != "cases"))
    failed = [c for c in result["checks"] if not c["passed"] and c["backend"] == "openfoam"]
    total = sum(1 for c in result["checks"] if c["backend"] == "openfoam")
    lines.append(f"gross-sliding checks (DPMFoam, within {TOL_PCT:g} %): "
                 f"{total - len(failed)}/{total} passed")
    return "\n".join(lines)


def check_gross_sliding(result: dict[str, Any]) -> None:
    """:class:`CheckFailed` when a DPMFoam gross-sliding case misses rigid-body theory
    (tangential impulse or spin), naming the worst."""
    failed = [c for c in result["checks"] if c["backend"] == "openfoam" and not c["passed"]]
    if failed:
        worst = max(failed, key=lambda c: abs(c["value"]))
        raise CheckFailed(
            f"{len(failed)} DPMFoam gross-sliding checks outside {worst['tol_pct']:g} % of "
            f"rigid-body theory (worst {worst['metric']} {worst['value']:+.2f} % at "
            f"{worst['material']} {worst['target']} {worst['angle_deg']:g} deg, "
            f"N = {worst['steps_per_contact']:.0f} steps per contact): the tangential "
            "spring is reset to zero when the contact slides (docs/oblique.md)")


def tangential_verdict(params: dict[str, Any], backend: str, result: dict[str, Any]
                       ) -> str | None:
    """The one line ``dpmval collision`` prints under an impact's numbers when it has
    friction and slip: its tangential impulse (and spin) against theory within
    :data:`TOL_PCT` — rigid-body theory in gross sliding, the continuous-time theory
    when the contact sticks (rigid-body 'sticking' assumes it ends rolling; a compliant
    contact need not) — and, when one misses on DPMFoam's contact model, the cause.
    None for an impact without friction or slip."""
    regime = result.get("regime")
    mu = params.get("wall_friction" if params.get("target") == "wall" else "friction")
    if regime not in ("sliding", "sticking") or not mu:
        return None
    if regime == "sliding":
        errs = {"J_t": result.get("jt_error_pct"), "spin": result.get("spin1_error_pct")}
        against = "rigid-body theory (gross sliding)"
    else:
        measured = [result.get(k) for k in ("vn_in_m_s", "slip_in_m_s")]
        ok = all(isinstance(v, float) and math.isfinite(v) for v in measured)
        jt = continuous_theory(params, *measured)["jt_Ns"] if ok else \
            continuous_theory(params)["jt_Ns"]
        errs = {"J_t": _pct(float(result["jt_Ns"]), jt)}
        against = "the continuous-time theory (the contact sticks)"
    found = {k: float(v) for k, v in errs.items() if isinstance(v, float) and math.isfinite(v)}
    if not found:
        return None
    worst = max(found, key=lambda k: abs(found[k]))
    text = ", ".join(f"{k} {v:+.1f} %" for k, v in found.items())
    if abs(found[worst]) <= TOL_PCT:
        return f"verdict: {text} off {against}, within ±{TOL_PCT:g} %"
    cause = ("" if backend == "refdem-kept" else
             ": DPMFoam v1912 resets the tangential spring to zero whenever the contact "
             "slides (PairSpringSliderDashpot.C 265–274, WallSpringSliderDashpot.C 135–143; "
             "docs/oblique.md)")
    return f"verdict: {text} off {against}, beyond ±{TOL_PCT:g} %{cause}"
