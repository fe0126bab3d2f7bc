"""The oblique section's pass/fail rules and their tolerances (the rest: :mod:`checks`).

Friction in oblique impacts (``dpmval oblique``): DPMFoam's gross-sliding J_t and spin
against rigid-body theory, the dt-convergence verdicts per regime, refdem's agreement on
the tangential numbers, and Table 2's tangential impulse from ``collisions.csv`` against
the continuous-time theory. As in :mod:`dpmval.report.checks`, a rule never raises for
bad results: a malformed one is one failed check.
"""

from __future__ import annotations

import logging
from typing import Any

import pandas as pd

from dpmval.report.fmt import case_range
from dpmval.report.model import Check, SectionData
from dpmval.suites import oblique as oblique_suite

log = logging.getLogger(__name__)

# oblique impacts: gross sliding against rigid-body theory (the oblique suite's tolerance)
TOL_OBLIQUE_PCT = oblique_suite.TOL_PCT
# refdem against DPMFoam on the tangential numbers, and J_t / J_n without friction: what
# double-precision round-off leaves of the same operations (as on the normal numbers)
TOL_OBLIQUE_ROUND_OFF = 1e-9


def oblique_checks(ob: dict[str, Any], collisions: SectionData) -> list[Check]:
    """The oblique section's checks (status pass/fail/missing) for the summary table;
    a malformed result is one failed check, never an exception out of the report."""
    try:
        if ob.get("error") is not None:
            raise ob["error"]
        return _oblique_checks(ob)
    except Exception as exc:  # noqa: BLE001 - a broken section must not break the report
        log.exception("oblique checks failed")
        return [Check("oblique", "Oblique impacts", "–", "fail", anchor="oblique",
                      detail=f"evaluating the checks raised {type(exc).__name__}: {exc}")]


def _oblique_checks(ob: dict[str, Any]) -> list[Check]:
    name = "oblique"
    tol = TOL_OBLIQUE_PCT
    if not ob["present"]:
        return [Check(name, "Oblique impacts: friction against theory", f"{tol:g} %",
                      "missing", detail=f"no oblique/oblique.csv; run `{ob['command']}`",
                      anchor="oblique")]
    df, summ = ob["df"], ob["summary"]
    out = []
    scope = f"{summ.get('profile', '?')} profile"
    for metric, what in (("jt_error_pct", "tangential impulse"),
                         ("spin1_error_pct", "spin after the impact")):
        for backend, label in (("openfoam", "DPMFoam"), ("refdem-kept", "refdem, kept")):
            sel = df[(df["backend"] == backend) & (df["regime"] == "sliding")]
            if sel.empty:
                continue
            worst = sel.loc[sel[metric].abs().idxmax()]
            bad = sel[sel[metric].abs() > tol]
            res = sorted(set(bad["steps_per_contact"].round().astype(int)))
            out.append(Check(
                name, f"Gross sliding: {what} vs rigid-body theory ({label})",
                f"{tol:g} %", "pass" if bad.empty else "fail",
                measured=f"{worst[metric]:+.2f} %", value=float(worst[metric]), scope=scope,
                key=f"oblique.sliding.{metric.split('_')[0]}.{backend}",
                detail=(f"{len(sel) - len(bad)}/{len(sel)} cases within; worst at "
                        f"{worst['material']} {worst['target']} {worst['angle_deg']:g}°, "
                        f"N = {worst['steps_per_contact']:.0f} steps per contact"
                        + (f"; outside at N ≈ {', '.join(map(str, res[:6]))}" if res else "")
                        + ("" if backend != "openfoam" or bad.empty else
                           "; cause: the tangential spring is reset to zero when the "
                           "contact slides (PairSpringSliderDashpot.C 265–274, "
                           "WallSpringSliderDashpot.C 135–143; docs/oblique.md)")),
                anchor="oblique"))
    for v in summ.get("verdicts", []):
        if v["backend"] != "openfoam":
            continue
        ok = v["verdict"].startswith("converges to theory")
        finest = float(v["per_resolution"][-1]["max_abs_jt_error_pct"])
        out.append(Check(name, f"dt-convergence, {v['regime']} (DPMFoam)",
                         f"→ theory within {tol:g} %", "pass" if ok else "fail",
                         measured=f"{finest:.2f} %", detail=v["verdict"], anchor="oblique",
                         key=f"oblique.convergence.{v['regime']}", scope=scope,
                         value=finest))
    ag = summ.get("agreement", {})
    if ag.get("cases"):
        worst = max(v for k, v in ag.items() if k.startswith("max_rel_"))
        out.append(Check(name, "refdem reproduces DPMFoam's tangential numbers",
                         f"{TOL_OBLIQUE_ROUND_OFF:g} rel.",
                         "pass" if worst <= TOL_OBLIQUE_ROUND_OFF else "fail",
                         measured=f"{worst:.1e}",
                         detail=f"{ag['cases']} cases; J_t, spins, restitutions, rebound "
                                "angle, ψ2", anchor="oblique", key="oblique.refdem_agreement",
                         scope=scope, value=float(worst)))
    out.extend(table2_checks(ob["table2"]))
    return out


def table2_checks(rows: pd.DataFrame | None) -> list[Check]:
    """Table 2's tangential impulse against the continuous-time theory (μ = 0.1), and
    none without friction (μ = 0)."""
    tol = TOL_OBLIQUE_PCT
    if rows is None:
        return [Check("oblique", "Table 2: tangential impulse vs theory", f"{tol:g} %",
                      "missing", detail="no Table 2 rows with tangential fields in "
                      "collisions.csv; run `dpmval collisions`", anchor="oblique-table2")]
    out = []
    scope = "cases " + case_range(tuple(sorted(int(c) for c in rows["case"])))
    fric = rows[rows["jt_theory_Ns"].astype(float) > 0]
    if len(fric):
        err = fric["jt_vs_continuous_pct"].astype(float)
        worst = fric.loc[err.abs().idxmax()]
        out.append(Check(
            "oblique", "Table 2 (μ = 0.1): tangential impulse vs continuous-time theory",
            f"{tol:g} %", "pass" if (err.abs() <= tol).all() else "fail",
            measured=f"{worst['jt_vs_continuous_pct']:+.2f} %", key="oblique.table2.jt",
            scope=scope, value=float(worst["jt_vs_continuous_pct"]),
            detail=f"{int((err.abs() <= tol).sum())}/{len(fric)} cases within; worst "
                   f"case {int(worst['case'])}; rigid-body regime: "
                   f"{', '.join(sorted(set(fric['regime'].astype(str))))}",
            anchor="oblique-table2"))
    nofric = rows[rows["jt_theory_Ns"].astype(float) == 0]
    if len(nofric):
        ratio = (nofric["jt_Ns"].abs() / nofric["impulse_Ns"].abs()).max()
        out.append(Check("oblique", "Table 2 (μ = 0): no tangential impulse",
                         f"{TOL_OBLIQUE_ROUND_OFF:g} of J_n",
                         "pass" if ratio <= TOL_OBLIQUE_ROUND_OFF else "fail",
                         measured=f"{ratio:.1e}", anchor="oblique-table2",
                         key="oblique.table2.no_friction", scope=scope, value=float(ratio)))
    return out
