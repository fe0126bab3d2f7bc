"""The report's oblique-impact section: friction against rigid-body theory, dt-convergence,
the reset-vs-kept A/B result, and Table 2's tangential impulse.

Reads what ``dpmval oblique`` writes (``oblique/oblique.csv``, ``oblique_summary.json``,
the two figures) and the Table 2 rows of ``collisions/collisions.csv``; builds its checks
and tables with the builders :mod:`dpmval.report.build` passes in (as
:mod:`dpmval.report.ergun` does). Nothing here raises on a missing file: the section then
says which command produces it.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.report import data as D
from dpmval.report import figures as F
from dpmval.report.fmt import is_num
from dpmval.scenes.paper_cases import load_cases
from dpmval.suites.oblique import continuous_theory

log = logging.getLogger(__name__)

COMMAND = "dpmval oblique --profile quick"
TOL_PCT = 2.0        # gross sliding vs rigid-body theory (the tolerance)
ROUND_OFF = 1e-9     # refdem vs DPMFoam, relative (as on the normal numbers)
FIGURES = (("fig_oblique_psi.png", "ψ2 against ψ1 (Maw, Barber & Fawcett's normalised "
            "rebound and incidence angles) per material and target: the continuous-time "
            "theory (spring kept at the Coulomb limit, dt → 0), the gross-sliding line, and "
            "each backend at the coarsest and finest contact resolution."),
           ("fig_oblique_convergence.png", "dt-convergence: tangential impulse error against "
            "the continuous-time theory vs contact resolution N (Hertz contact time over the "
            "collision sub-step), one line per incidence, material and target; gross "
            "sliding left, sticking right."))


def load(results: Path) -> dict[str, Any]:
    """oblique.csv, its summary and figures; ``present`` False when there are none."""
    root = Path(results) / "oblique"
    out: dict[str, Any] = {"present": False, "dir": root, "command": COMMAND,
                           "problems": []}
    table = root / "oblique.csv"
    if not table.is_file():
        return out
    try:
        df = pd.read_csv(table)
        out["summary"] = json.loads((root / "oblique_summary.json").read_text())
    except (OSError, ValueError, pd.errors.EmptyDataError) as exc:
        out["problems"].append(f"could not read {table}: {exc}")
        return out
    out.update(present=not df.empty, df=df, table=table,
               written=time.strftime("%Y-%m-%d %H:%M", time.localtime(table.stat().st_mtime)),
               images=[(root / name, cap) for name, cap in FIGURES if (root / name).is_file()])
    return out


def _openfoam_sliding(df: pd.DataFrame) -> pd.DataFrame:
    return df[(df["backend"] == "openfoam") & (df["regime"] == "sliding")]


def checks(ob: dict[str, Any], collisions: D.SectionData) -> list[D.Check]:
    """The section's checks (status pass/fail/missing) for the report's summary table;
    a malformed result is one failed check, never an exception out of the report."""
    try:
        return _checks(ob, collisions)
    except Exception as exc:  # noqa: BLE001 - a broken section must not break the report
        log.exception("oblique checks failed")
        return [D.Check("oblique", "Oblique impacts", "–", "fail", anchor="oblique",
                        detail=f"evaluating the checks raised {type(exc).__name__}: {exc}")]


def _checks(ob: dict[str, Any], collisions: D.SectionData) -> list[D.Check]:
    name = "oblique"
    if not ob["present"]:
        return [D.Check(name, "Oblique impacts: friction against theory", f"{TOL_PCT:g} %",
                        "missing", detail=f"no oblique/oblique.csv; run `{COMMAND}`",
                        anchor="oblique")]
    df, summ = ob["df"], ob["summary"]
    out = []
    for metric, what in (("jt_error_pct", "tangential impulse"),
                         ("spin1_error_pct", "spin after the impact")):
        for backend, label in (("openfoam", "DPMFoam"), ("refdem-kept", "refdem, kept")):
            sel = df[(df["backend"] == backend) & (df["regime"] == "sliding")]
            if sel.empty:
                continue
            worst = sel.loc[sel[metric].abs().idxmax()]
            bad = sel[sel[metric].abs() > TOL_PCT]
            res = sorted(set(bad["steps_per_contact"].round().astype(int)))
            out.append(D.Check(
                name, f"Gross sliding: {what} vs rigid-body theory ({label})",
                f"{TOL_PCT:g} %", "pass" if bad.empty else "fail",
                measured=f"{worst[metric]:+.2f} %",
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
        out.append(D.Check(name, f"dt-convergence, {v['regime']} (DPMFoam)",
                           f"→ theory within {TOL_PCT:g} %", "pass" if ok else "fail",
                           measured=f"{v['per_resolution'][-1]['max_abs_jt_error_pct']:.2f} %",
                           detail=v["verdict"], anchor="oblique"))
    ag = summ.get("agreement", {})
    if ag.get("cases"):
        worst = max(v for k, v in ag.items() if k.startswith("max_rel_"))
        out.append(D.Check(name, "refdem reproduces DPMFoam's tangential numbers",
                           f"{ROUND_OFF:g} rel.", "pass" if worst <= ROUND_OFF else "fail",
                           measured=f"{worst:.1e}",
                           detail=f"{ag['cases']} cases; J_t, spins, restitutions, rebound "
                                  "angle, ψ2", anchor="oblique"))
    out.extend(table2_checks(collisions))
    return out


# -- Table 2 ---------------------------------------------------------------------------

def table2_rows(collisions: D.SectionData) -> pd.DataFrame | None:
    """Table 2's rows of collisions.csv (main backend) with the continuous-time theory."""
    if not collisions.present or not {"jt_Ns", "table", "case"} <= set(collisions.df.columns):
        return None
    df = collisions.df
    main = collisions.extra.get("main_backend", "openfoam")
    rows = df[(df["table"] == 2) & (df["backend"] == main)].copy()
    if rows.empty:
        return None
    cases = load_cases()
    cont = []
    for _, r in rows.iterrows():
        p = cases[int(r["case"])].params
        measured = [_f(r.get(k)) for k in ("vn_in_m_s", "slip_in_m_s")]
        # the run's own incidence (frame of the deepest sample), as its rigid-body theory
        cont.append(continuous_theory(p, *measured)["jt_Ns"]
                    if all(map(math.isfinite, measured)) else continuous_theory(p)["jt_Ns"])
    rows["jt_continuous_Ns"] = cont
    rows["jt_vs_continuous_pct"] = [100 * (a - b) / b if b else float("nan")
                                    for a, b in zip(rows["jt_Ns"], cont, strict=True)]
    return rows


def table2_checks(collisions: D.SectionData) -> list[D.Check]:
    rows = table2_rows(collisions)
    if rows is None:
        return [D.Check("oblique", "Table 2: tangential impulse vs theory", f"{TOL_PCT:g} %",
                        "missing", detail="no Table 2 rows with tangential fields in "
                        "collisions.csv; run `dpmval collisions`", anchor="oblique-table2")]
    out = []
    fric = rows[rows["jt_theory_Ns"].astype(float) > 0]
    if len(fric):
        err = fric["jt_vs_continuous_pct"].astype(float)
        worst = fric.loc[err.abs().idxmax()]
        out.append(D.Check(
            "oblique", "Table 2 (μ = 0.1): tangential impulse vs continuous-time theory",
            f"{TOL_PCT:g} %", "pass" if (err.abs() <= TOL_PCT).all() else "fail",
            measured=f"{worst['jt_vs_continuous_pct']:+.2f} %",
            detail=f"{int((err.abs() <= TOL_PCT).sum())}/{len(fric)} cases within; worst "
                   f"case {int(worst['case'])}; rigid-body regime: "
                   f"{', '.join(sorted(set(fric['regime'].astype(str))))}",
            anchor="oblique-table2"))
    nofric = rows[rows["jt_theory_Ns"].astype(float) == 0]
    if len(nofric):
        ratio = (nofric["jt_Ns"].abs() / nofric["impulse_Ns"].abs()).max()
        out.append(D.Check("oblique", "Table 2 (μ = 0): no tangential impulse",
                           "1e-9 of J_n", "pass" if ratio <= 1e-9 else "fail",
                           measured=f"{ratio:.1e}", anchor="oblique-table2"))
    return out


# -- the section view ------------------------------------------------------------------

def view(ob: dict[str, Any], collisions: D.SectionData, Table: Any, num: Any, cell: Any,
         dev_cell: Any) -> dict[str, Any]:
    """What the template's oblique block draws (its problems listed, never raised)."""
    try:
        return _view(ob, collisions, Table, num, cell, dev_cell)
    except Exception as exc:  # noqa: BLE001 - a broken section must not break the report
        log.exception("oblique section failed")
        return {"present": False, "command": COMMAND, "tables": [], "figures": [],
                "table2": None, "problems": [*ob["problems"], f"could not build the "
                                             f"section: {type(exc).__name__}: {exc}"]}


def _view(ob: dict[str, Any], collisions: D.SectionData, Table: Any, num: Any, cell: Any,
          dev_cell: Any) -> dict[str, Any]:
    v: dict[str, Any] = {"present": ob["present"], "command": COMMAND, "tables": [],
                         "figures": [], "problems": ob["problems"], "table2": None}
    t2 = table2_rows(collisions)
    if t2 is not None:
        v["table2"] = _table2(t2, Table, num, cell, dev_cell)
    if not ob["present"]:
        return v
    df, summ = ob["df"], ob["summary"]
    v.update(file=str(ob["table"]), written=ob["written"], profile=summ.get("profile"),
             n_runs=len(df))
    v["figures"] = [{"id": f"fig-oblique-{i}", "uri": F.file_uri(p), "caption": cap}
                    for i, (p, cap) in enumerate(ob["images"]) if F.file_uri(p)]
    v["tables"] = [_ab_table(summ, Table, cell, dev_cell), _verdict_table(summ, Table, cell),
                   _sliding_table(df, Table, num, cell, dev_cell)]
    return v


def _ab_table(summ: dict[str, Any], Table: Any, cell: Any, dev_cell: Any) -> Any:
    t = Table("table-oblique-ab", "Spin after a gross-sliding impact against rigid-body "
              "theory, mean (worst) over the sliding cases, at each contact resolution: "
              "DPMFoam and refdem reset the tangential spring to zero when the contact "
              "slides; refdem-kept keeps it at the Coulomb limit (the only difference)",
              ["CRS", "N (steps per contact)", "DPMFoam mean", "DPMFoam worst",
               "refdem (reset) mean", "refdem-kept mean", "refdem-kept worst"])
    for a in summ.get("ab_table", []):
        t.add([cell(a["crs"], "num"), cell(f"{a['steps_per_contact']:.0f}", "num"),
               dev_cell(a.get("openfoam_mean_pct"), TOL_PCT),
               dev_cell(a.get("openfoam_worst_pct"), TOL_PCT),
               dev_cell(a.get("refdem_mean_pct"), TOL_PCT),
               dev_cell(a.get("refdem-kept_mean_pct"), TOL_PCT),
               dev_cell(a.get("refdem-kept_worst_pct"), TOL_PCT)])
    return t


def _verdict_table(summ: dict[str, Any], Table: Any, cell: Any) -> Any:
    t = Table("table-oblique-verdicts", "dt-convergence of the tangential impulse per "
              "regime and backend, against the continuous-time theory (worst |error| over "
              "the regime's cases at each resolution)", ["backend", "regime", "verdict"])
    for v in summ.get("verdicts", []):
        t.add([cell(v["backend"]), cell(v["regime"]), cell(v["verdict"])])
    return t


def _sliding_table(df: pd.DataFrame, Table: Any, num: Any, cell: Any, dev_cell: Any) -> Any:
    sel = _openfoam_sliding(df)
    t = Table("table-oblique-sliding", "DPMFoam in gross sliding, worst case per material, "
              "target and resolution: tangential impulse J_t, spin, tangential restitution "
              "of the centre (e_t) and of the contact point (β), rebound angle",
              ["material", "target", "N", "angle", "J_t", "J_t theory", "J_t err", "spin",
               "spin theory", "spin err", "e_t", "e_t theory", "β", "β theory",
               "rebound°", "theory°"])
    for (_, _, _), g in sel.groupby(["material", "target", "crs"], sort=True):
        r = g.loc[g["spin1_error_pct"].abs().idxmax()]
        t.add([cell(r["material"]), cell(r["target"]),
               cell(f"{r['steps_per_contact']:.0f}", "num"), cell(f"{r['angle_deg']:g}°"),
               num(r["jt_Ns"]), num(r["jt_theory_Ns"]), dev_cell(r["jt_error_pct"], TOL_PCT),
               num(r["spin1_axial_rad_s"]), num(r["spin1_theory_rad_s"]),
               dev_cell(r["spin1_error_pct"], TOL_PCT), num(r["et_centre"]),
               num(r["et_centre_theory"]), num(r["beta_contact"]),
               num(r["beta_contact_theory"]), num(r["rebound_angle_deg"]),
               num(r["rebound_angle_theory_deg"])])
    return t


def _table2(rows: pd.DataFrame, Table: Any, num: Any, cell: Any, dev_cell: Any) -> Any:
    t = Table("table-oblique-table2", "Table 2 (line of centres at 30°): tangential impulse "
              "against rigid-body theory (regime as it decides) and against the "
              "continuous-time theory with the tangential spring (the reference for a "
              "compliant contact; rigid-body 'sticking' assumes the contact ends rolling)",
              ["case", "E", "dt", "CRS", "μ", "ψ1", "regime", "J_t", "rigid-body",
               "err", "continuous", "err", "spin", "spin theory"])
    for _, r in rows.sort_values("case").iterrows():
        p = _case_params(int(r["case"]))
        t.add([cell(int(r["case"])), num(p.get("youngs_modulus"), 2), num(p.get("dt"), 2),
               cell(p.get("collision_resolution_steps"), "num"), num(p.get("friction"), 2),
               num(r.get("psi1"), 3), cell(r.get("regime")), num(r["jt_Ns"]),
               num(r["jt_theory_Ns"]), dev_cell(_f(r.get("jt_error_pct")), TOL_PCT),
               num(r["jt_continuous_Ns"]), dev_cell(_f(r["jt_vs_continuous_pct"]), TOL_PCT),
               num(r.get("spin1_axial_rad_s")), num(r.get("spin1_theory_rad_s"))])
    return t


def _case_params(case: int) -> dict[str, Any]:
    return dict(load_cases()[case].params)


def _f(v: Any) -> float:
    return float(v) if is_num(v) else float("nan")



