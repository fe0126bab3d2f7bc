"""The oblique-impact section's tables: the spring A/B, dt-convergence verdicts, the
worst gross-sliding cases and Table 2 against both theories.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from dpmval.report.fmt import (
    to_float,
)
from dpmval.report.oblique_checks import TOL_OBLIQUE_PCT
from dpmval.report.tables.cells import Table, cell, dev_cell, num


def oblique_ab_table(summ: dict[str, Any]) -> Table:
    t = Table("table-oblique-ab", "Spin after a gross-sliding impact against rigid-body "
              "theory, mean (worst) over the sliding cases, at each contact resolution: "
              "DPMFoam and refdem reset the tangential spring to zero when the contact "
              "slides; refdem-kept keeps it at the Coulomb limit (the only difference)",
              ["CRS", "N (steps per contact)", "DPMFoam mean", "DPMFoam worst",
               "refdem (reset) mean", "refdem-kept mean", "refdem-kept worst"])
    tol = TOL_OBLIQUE_PCT
    for a in summ.get("ab_table", []):
        t.add([cell(a["crs"], "num"), cell(f"{a['steps_per_contact']:.0f}", "num"),
               dev_cell(a.get("openfoam_mean_pct"), tol),
               dev_cell(a.get("openfoam_worst_pct"), tol),
               dev_cell(a.get("refdem_mean_pct"), tol),
               dev_cell(a.get("refdem-kept_mean_pct"), tol),
               dev_cell(a.get("refdem-kept_worst_pct"), tol)])
    return t


def oblique_verdict_table(summ: dict[str, Any]) -> Table:
    t = Table("table-oblique-verdicts", "dt-convergence of the tangential impulse per "
              "regime and backend, against the continuous-time theory (worst |error| over "
              "the regime's cases at each resolution)", ["backend", "regime", "verdict"])
    for v in summ.get("verdicts", []):
        t.add([cell(v["backend"]), cell(v["regime"]), cell(v["verdict"])])
    return t


def oblique_sliding_table(df: pd.DataFrame) -> Table:
    sel = df[(df["backend"] == "openfoam") & (df["regime"] == "sliding")]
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
               num(r["jt_Ns"]), num(r["jt_theory_Ns"]),
               dev_cell(r["jt_error_pct"], TOL_OBLIQUE_PCT),
               num(r["spin1_axial_rad_s"]), num(r["spin1_theory_rad_s"]),
               dev_cell(r["spin1_error_pct"], TOL_OBLIQUE_PCT), num(r["et_centre"]),
               num(r["et_centre_theory"]), num(r["beta_contact"]),
               num(r["beta_contact_theory"]), num(r["rebound_angle_deg"]),
               num(r["rebound_angle_theory_deg"])])
    return t


def oblique_table2(rows: pd.DataFrame, params: dict[int, dict[str, Any]]) -> Table:
    """Table 2's tangential impulse against both theories (``params``: each case's)."""
    t = Table("table-oblique-table2", "Table 2 (line of centres at 30°): tangential impulse "
              "against rigid-body theory (regime as it decides) and against the "
              "continuous-time theory with the tangential spring (the reference for a "
              "compliant contact; rigid-body 'sticking' assumes the contact ends rolling)",
              ["case", "E", "dt", "CRS", "μ", "ψ1", "regime", "J_t", "rigid-body",
               "err", "continuous", "err", "spin", "spin theory"])
    for _, r in rows.sort_values("case").iterrows():
        p = params[int(r["case"])]
        t.add([cell(int(r["case"])), num(p.get("youngs_modulus"), 2), num(p.get("dt"), 2),
               cell(p.get("collision_resolution_steps"), "num"), num(p.get("friction"), 2),
               num(r.get("psi1"), 3), cell(r.get("regime")), num(r["jt_Ns"]),
               num(r["jt_theory_Ns"]), dev_cell(to_float(r.get("jt_error_pct")),
                                                TOL_OBLIQUE_PCT),
               num(r["jt_continuous_Ns"]),
               dev_cell(to_float(r["jt_vs_continuous_pct"]), TOL_OBLIQUE_PCT),
               num(r.get("spin1_axial_rad_s")), num(r.get("spin1_theory_rad_s"))])
    return t
