"""The collision section's tables: the Table 1-2 analogues, the runs, the scene's
failing checks and the reference DEM's agreement.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from dpmval.report.checks import (
    IMPULSE_EXEMPT,
    TOL_IMPULSE_PAPER_PCT,
    TOL_IMPULSE_THEORY_PCT,
    TOL_INTERP_PAPER_PCT,
    TOL_REFDEM_REL,
)
from dpmval.report.fmt import (
    case_range,
    is_num,
    seconds,
    short_key,
    sig,
)
from dpmval.report.model import SectionData
from dpmval.report.tables.cells import Table, cell, dev_cell, num


def collision_tables(sec: SectionData) -> list[Table]:
    df = sec.frame
    tables = []
    specs = {1: ("Table 1 analogue: normal collision (cases 1–25)", False),
             2: ("Table 2 analogue: tangential collision (cases 26–37)", True)}
    for tab, (caption, tangential) in specs.items():
        sub = df[df["table"] == tab]
        if sub.empty:
            continue
        cols = ["#", "Δt (s)", "CED (J/m³)", "E (Pa)", "CRS"]
        if tangential:
            cols.append("μ")
        groups = [("paper's set-up", len(cols)), ("Interp_max (m)", 3), ("e_estimated", 3),
                  ("t_collision (s)", 3), ("Impulse (N·s)", 3), ("Impulse error vs m·Δv", 2)]
        cols += ["run", "paper", "dev.", "run", "paper", "Δe", "run", "paper", "dev.",
                 "run", "paper", "dev.", "run", "paper"]
        t = Table(f"table-collisions-{tab}", caption, cols, groups=groups)
        for _, r in sub.iterrows():
            exempt = int(r["case"]) in IMPULSE_EXEMPT
            cells = [cell(int(r["case"]), "num"), num(r.get("p_dt_s"), 2),
                     num(r.get("p_ced_J_m3"), 2), num(r.get("p_youngs_modulus_Pa"), 2),
                     cell(int(r["p_collision_resolution_steps"]) if is_num(
                         r.get("p_collision_resolution_steps")) else "–", "num")]
            if tangential:
                cells.append(num(r.get("p_friction_mu"), 2))
            def checked(value: Any, tol: float, exempt: bool = exempt) -> dict[str, Any]:
                c = dev_cell(value, None if exempt else tol)
                if exempt:
                    c["title"] = (f"cases {case_range(IMPULSE_EXEMPT)} are exempt: the paper "
                                  "reports an inaccurate impulse")
                    c["cls"] += " exempt"
                return c
            cells += [num(r.get("interp_max_m"), 4), num(r.get("paper_interp_max_m"), 4),
                      checked(r.get("dev_interp_pct"), TOL_INTERP_PAPER_PCT),
                      num(r.get("e_estimated"), 5), num(r.get("paper_e_estimated"), 5),
                      cell(f"{float(r['dev_e']):+.4f}" if is_num(r.get("dev_e")) else "–",
                           "num"),
                      num(r.get("t_collision_s"), 3), num(r.get("paper_t_collision_s"), 3),
                      dev_cell(r.get("dev_t_pct"), None, 1),
                      num(r.get("impulse_Ns"), 5), num(r.get("paper_impulse_Ns"), 5),
                      checked(r.get("dev_impulse_pct"), TOL_IMPULSE_PAPER_PCT),
                      checked(r.get("impulse_error_pct"), TOL_IMPULSE_THEORY_PCT),
                      dev_cell(r.get("paper_own_error_pct"), None)]
            t.add(cells)
        t.note = ("run = this DPMFoam run; paper = the paper's table; dev. = (run − paper) / "
                  "paper; Δe = run − paper. Red: outside the check's tolerance "
                  f"(interpenetration ±{TOL_INTERP_PAPER_PCT:g} %, impulse vs paper "
                  f"±{TOL_IMPULSE_PAPER_PCT:g} %, impulse vs m·Δv ±{TOL_IMPULSE_THEORY_PCT:g} %); "
                  f"cases {case_range(IMPULSE_EXEMPT)} are exempt from these checks and shown "
                  "grey.")
        tables.append(t)
    return tables


def collision_run_table(sec: SectionData) -> Table:
    t = Table("table-collisions-runs", "Collision runs: peak force, wall time, case keys",
              ["#", "peak force (N)", "backend", "wall time", "case key"])
    for _, r in sec.frame.iterrows():
        key = r.get("key") if isinstance(r.get("key"), str) else None
        t.add([cell(int(r["case"]), "num"), num(r.get("peak_force_N"), 4),
               cell(r.get("backend", "–")), cell(seconds(r.get("wall_s")), "num"),
               cell(short_key(key), "key", key or "")])
    return t


def scene_check_table(failed: pd.DataFrame, limit: int = 40) -> Table:
    cols = [c for c in ("case", "backend", "check", "metric", "value", "reference",
                        "diff_pct", "tol_pct", "kind") if c in failed.columns]
    t = Table("table-collisions-scene-checks", "Failing checks of the collision scene "
              "(checks.csv)", cols)
    for _, r in failed.head(limit).iterrows():
        t.add([num(r[c], 5) if is_num(r[c]) and c not in ("case",) else cell(r[c])
               for c in cols], cls="")
    if len(failed) > limit:
        t.note = f"{len(failed) - limit} more not shown; see checks.csv."
    return t


def agreement_table(agree: pd.DataFrame) -> Table:
    t = Table("table-refdem", "Reference DEM vs DPMFoam: largest relative difference per case",
              ["#", "max relative difference", "quantity", f"within {sig(TOL_REFDEM_REL)}",
               "source"])
    for _, r in agree.sort_values("case", na_position="last").iterrows():
        v = float(r["max_rel_diff"])
        ok = v <= TOL_REFDEM_REL
        t.add([cell(int(r["case"]) if is_num(r.get("case")) else "–", "num"),
               cell(sig(v, 3), "num " + ("good" if ok else "bad")), cell(r.get("quantity")),
               cell("yes" if ok else "no", "good" if ok else "bad"), cell(r.get("source"))])
    return t
