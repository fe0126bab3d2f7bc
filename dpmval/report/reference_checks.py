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
from dpmval.metrics.two_runs import TOL_CODES_SE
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


def _pm(v: float) -> str:
    return f" ± {sig(v, 2)}" if v == v else ""


def _pair_text(c: dict[str, Any]) -> str:
    """One column of the code-to-code row: A ± SE vs B ± SE, and its verdict."""
    return (f"{c['label']} {sig(c['a'], 4)}{_pm(c['a_se'])} vs {sig(c['b'], 4)}"
            f"{_pm(c['b_se'])} {c['unit']} ({c['status']})")


CODES_NAME = "Reference run 2.0 Umf vs refdem: Tables 4–5 code to code"
CODES_TOL = (f"each column within {TOL_CODES_SE:g} combined SE, each run over its own "
             "stationary window (issue 30 item 3)")


def codes_check(codes: dict[str, Any] | None) -> Check:
    """refdem's 2.0 Umf bed against DPMFoam's reference run (:func:`~dpmval.report.load.
    reference.load_codes`): n/a, naming what is missing, until both exist and their
    windows are decided."""
    anchor = "bed-reference"
    codes = codes or {}
    if "error" in codes:
        return Check("bed", CODES_NAME, CODES_TOL, "n/a", measured="could not be read",
                     detail=codes["error"], anchor=anchor)
    if codes.get("comparison") is None:
        missing = [what for what, key in (("refdem's run (results bed/u2umf-refdem/case, "
                                           "docs/refdem-cfd.md has the command)",
                                           "refdem_case"),
                                          ("DPMFoam's 2.0 Umf reference state", "dpmfoam_state"))
                   if not codes.get(key)]
        return Check("bed", CODES_NAME, CODES_TOL, "n/a", measured="not run yet",
                     detail="missing: " + "; ".join(missing), anchor=anchor)
    cmp = codes["comparison"]
    cols = cmp["columns"]
    fails = [c for c in cols if c["status"] == "fail"]
    status = cmp["status"]
    if status == "fail":
        measured = "; ".join(f"{c['label']} {c['z']:+.1f} combined SE" for c in fails)
    elif status == "pass":
        measured = f"{sum(c['status'] == 'pass' for c in cols)} of {len(cols)} columns agree"
    else:
        measured = "windows not decided"
    sides = "; ".join(f"{name} {r['code']} to {r['t_last']:.2f} s, {r['window_status']}"
                      for name, r in (("A", cmp["a"]), ("B", cmp["b"])))
    balance = ", ".join(
        f"{name} {r['stats']['pressure_drop_vs_weight_pct']:+.2f} %"
        for name, r in (("A", cmp["a"]), ("B", cmp["b"]))
        if isinstance(r["stats"].get("pressure_drop_vs_weight_pct"), float))
    detail = f"{sides}; " + "; ".join(_pair_text(c) for c in cols)
    if balance:
        detail += f"; momentum balance (Δp less dP/dt vs the bed's weight): {balance}"
    return Check("bed", CODES_NAME, CODES_TOL, status, measured=measured, detail=detail,
                 anchor=anchor)


def reference_checks(refs: dict[str, Any] | None) -> list[Check]:
    """Every velocity's row, then the trend rows and the code-to-code row (``refs``:
    ``load_references``, with ``codes`` from ``load_codes``)."""
    runs = (refs or {}).get("runs") or {}
    checks = [velocity_check(u, runs.get(u)) for u in VELOCITIES]
    if refs is not None:
        checks += trend_checks(refs.get("trend") or [])
        checks.append(codes_check(refs.get("codes")))
    return checks
