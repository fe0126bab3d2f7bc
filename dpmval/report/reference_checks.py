"""The reference bed runs' checks: Tables 4-5 per velocity, and the trend across them.

Each velocity of the paper gets one summary row: every column of Tables 4-5 against the
paper's DPMFoam by :mod:`dpmval.metrics.tables45` (the rule and its tolerances there, every
number in ``tolerances.csv``), over the window the one rule decided
(:mod:`dpmval.metrics.stationarity`). n/a until that window is decided, and for a velocity
with no saved state ("not run yet"); a miss names the column and by how much. Then the
paper's trend: ⟨h_p⟩ and E_tot grow from 1.25 to 1.5 to 2.0 Umf in every model.
"""

from __future__ import annotations

from typing import Any

from dpmval.metrics.bed import ENERGY_TERMS, energy_deviation_split
from dpmval.metrics.tables45 import TOL_FLOOR_PCT, TOL_SE, TOL_SPREAD, VELOCITIES, u_label
from dpmval.report.fmt import sig
from dpmval.report.model import Check

TOL_TEXT = (f"each column within max({TOL_FLOOR_PCT:g} %, {TOL_SPREAD:g} × the paper's "
            f"model spread, {TOL_SE:g} SE) of the paper's DPMFoam")
TREND_NAMES = {"mean_bed_height_m": "⟨h_p⟩_t", "E_tot_J": "E_tot"}


def check_name(u: float) -> str:
    return f"Reference run {u_label(u)} Umf: Tables 4–5 vs paper DPMFoam"


def _column_text(v: dict[str, Any], window_status: str) -> str:
    """A column's value against the paper's, and its verdict; the reason only when it is
    not the window's own (said once, before the columns)."""
    se = f" ± {sig(v['se'], 2)}" if v["se"] == v["se"] else ""
    why = "" if v["detail"] == window_status else f": {v['detail']}"
    return (f"{v['label']} {sig(v['value'], 4)}{se} {v['unit']} vs {sig(v['paper'], 3)} "
            f"({v['status']}{why})")


def velocity_check(u: float, run: dict[str, Any] | None) -> Check:
    """One velocity's row (module docstring)."""
    anchor = "bed-reference"
    if run is None:
        return Check("bed", check_name(u), TOL_TEXT, "n/a", measured="not run yet",
                     detail=f"no saved state of the paper's bed at u_over_umf = {u_label(u)} under "
                     "dpmval/reference_runs/ or $DPMVAL_STATE_DIR (docs/bed.md: start it "
                     "from the 2.0 Umf state with --switch-setting u_over_umf)",
                     anchor=anchor)
    w = run["window"]
    vs = run["verdicts"]
    fails = [v for v in vs if v["status"] == "fail"]
    passes = [v for v in vs if v["status"] == "pass"]
    if not run["decided"]:
        status, measured = "n/a", w["status"]
    elif fails:
        status = "fail"
        measured = "; ".join(f"{v['label']} {v['dev_pct']:+.1f} % (misses ±{v['tol_pct']:.1f} "
                             f"% by {v['miss_pct']:.1f} points)" for v in fails)
    elif passes:
        status, measured = "pass", f"{len(passes)} of {len(vs)} columns within tolerance"
    else:
        status, measured = "n/a", "no column could be judged"
    head = w["status"] if w["reason"] in w["status"] else f"{w['status']} ({w['reason']})"
    detail = f"{head}; " + "; ".join(_column_text(v, w["status"]) for v in vs)
    if run["stats"].get("E_tot_J") == run["stats"].get("E_tot_J"):
        detail += "; " + energy_split_text(run["stats"], run["paper_rows"].get("DPMFoam", {}))
    return Check("bed", check_name(u), TOL_TEXT, status, measured=measured, detail=detail,
                 anchor=anchor)


def energy_split_text(stats: dict[str, Any], foam: dict[str, str]) -> str:
    """E_tot's deviation by share (percentage points of the paper's E_tot)."""
    if not all((foam.get(f"{k}_pct") or "").strip() for k in ENERGY_TERMS):
        return ""
    pct_ref = {f"{k}_pct": float(foam[f"{k}_pct"]) for k in ENERGY_TERMS}
    split = energy_deviation_split(stats["E_tot_J"], stats, float(foam["E_tot_J"]), pct_ref)
    parts = ", ".join(f"{k} {v:+.2f}" for k, v in split.items())
    return (f"E_tot by share, in points of the paper's E_tot: {parts} (E_pot = m·g·⟨h_p⟩: "
            "its part is the mean height's deviation, the rest kinetic)")


def trend_checks(trend: list[dict[str, Any]]) -> list[Check]:
    """⟨h_p⟩ and E_tot grow with the velocity (:func:`~dpmval.metrics.tables45.trend_check`)."""
    out = []
    for t in trend:
        name = (f"Reference runs: {TREND_NAMES.get(t['key'], t['key'])} grows from "
                + " to ".join(f"{u_label(u)}" for u in VELOCITIES) + " Umf")
        out.append(Check("bed", name, f"every step up by more than {TOL_SE:g} SE (the "
                         "paper's four sources all grow)", t["status"],
                         measured=t["detail"] if t["status"] != "n/a" else "",
                         detail=t["detail"], anchor="bed-reference"))
    return out


def reference_checks(refs: dict[str, Any] | None) -> list[Check]:
    """Every velocity's row, then the trend rows (``refs``: ``load_references``)."""
    runs = (refs or {}).get("runs") or {}
    checks = [velocity_check(u, runs.get(u)) for u in VELOCITIES]
    if refs is not None:
        checks += trend_checks(refs.get("trend") or [])
    return checks
