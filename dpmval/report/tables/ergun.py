"""The Ergun section's tables: Fig. 12's data, the voidages, the mesh study, the
fluidized windows and the packing, with the measured diagnosis of a sub-Umf deficit.
"""

from __future__ import annotations

import math

import pandas as pd

from dpmval.report.checks import (
    BED_WEIGHT_ABOVE_UMF,
    ERGUN_BELOW_UMF,
    TOL_BED_WEIGHT_PCT,
    TOL_ERGUN_PCT,
)
from dpmval.report.fmt import (
    run_name,
    seconds,
    to_float,
)
from dpmval.report.model import SectionData
from dpmval.report.tables.cells import Table, cell, dev_cell, num


def ergun_table(sec: SectionData) -> Table:
    t = Table("table-ergun", "Fig. 12 data: bed pressure drop against gas velocity",
              ["U (m/s)", "U/Umf", "Δp (Pa)", "std (Pa)", "Ergun (Pa)", "dev.",
               "bed weight (Pa)", "dev.", "voidage", "regime", "checked against", "wall time"])
    for _, r in sec.frame.iterrows():
        chk = r.get("check", "")
        t.add([num(r.get("u_m_s"), 4), num(r.get("u_over_umf"), 3), num(r.get("dp_Pa"), 4),
               num(r.get("dp_std_Pa"), 2), num(r.get("dp_ergun_Pa"), 4),
               dev_cell(r.get("dev_ergun_pct"), TOL_ERGUN_PCT if chk == "ergun" else None, 1),
               num(r.get("dp_bed_weight_Pa"), 4),
               dev_cell(r.get("dev_weight_pct"), TOL_BED_WEIGHT_PCT if chk == "weight"
                        else None, 1),
               num(r.get("voidage"), 4), cell(r.get("regime", "–")),
               cell({"ergun": f"Ergun ±{TOL_ERGUN_PCT:g} %",
                     "weight": f"bed weight ±{TOL_BED_WEIGHT_PCT:g} %"}.get(chk, "–")),
               cell(seconds(r.get("wall_s")), "num")])
    t.note = (f"Points below {ERGUN_BELOW_UMF:g} Umf are checked against Ergun's Eq. 41, "
              f"points above {BED_WEIGHT_ABOVE_UMF:g} Umf against the bed weight (Eq. 40); "
              "points in between (around fluidisation) are shown but not checked.")
    return t



def ergun_diagnosis(df: pd.DataFrame | None, mesh: pd.DataFrame | None) -> str:
    """Where a sub-Umf deficit comes from, measured: the solver (Δp against DPMFoam's own
    drag law summed layer by layer: no channelling, no mesh-voidage effect), the walls
    (the wall columns' superficial velocity against the core's), the mesh (the spread of
    the deviation from Eq. 41 at the geometric voidage across the meshes)."""
    if df is None or df.empty or "dev_ergun" not in df:
        return ""
    fixed = df[df.get("mode", "fixed") == "fixed"] if "mode" in df else df
    if fixed.empty:
        return ""
    parts = []
    geo = fixed["dev_ergun"].astype(float) * 100
    parts.append(f"Below Umf Δp is {geo.min():+.1f} … {geo.max():+.1f} % off Eq. 41 at the "
                 "geometric voidage")
    if "dev_ergun_alpha_mean" in fixed:
        a = fixed["dev_ergun_alpha_mean"].astype(float) * 100
        parts[-1] += f", {a.min():+.1f} … {a.max():+.1f} % off it at DPMFoam's mean cell α"
    if "dev_ergun_alpha_layers" in fixed:
        la = fixed["dev_ergun_alpha_layers"].astype(float) * 100
        parts[-1] += (f" and {la.min():+.1f} … {la.max():+.1f} % off DPMFoam's own drag law "
                      "layer by layer (what the solver would give with the same superficial "
                      "velocity through every cell: the solver's share).")
    if "u_s_wall_over_core" in fixed and fixed["u_s_wall_over_core"].notna().any():
        r = fixed["u_s_wall_over_core"].astype(float)
        aw, ac = to_float(fixed["alpha_wall"].mean()), to_float(fixed["alpha_core"].mean())
        parts.append(f"The wall columns carry {r.min():.2f} … {r.max():.2f} × the core's "
                     f"superficial velocity (cell α {aw:.3f} at the walls, {ac:.3f} in the "
                     "core): the walls' share of the bypass.")
    if mesh is not None and not mesh.empty and {"cells", "dev_ergun"} <= set(mesh):
        by = mesh.groupby("cells", sort=False)["dev_ergun"].mean() * 100
        txt = ", ".join(f"{c}: {v:+.1f} %" for c, v in by.items())
        parts.append(f"Mesh study (mean deviation from Eq. 41 at the geometric voidage): "
                     f"{txt}; spread {by.max() - by.min():.1f} points: the mesh's share.")
    return " ".join(parts)


def ergun_extra_tables(sec: SectionData) -> list[Table]:
    """The Ergun section's extra tables (paper Fig. 12 on the paper's own bed): the sub-Umf
    points against Eq. 41 at the three voidages, the mesh study with the wall columns'
    superficial velocity, the fluidized windows of the bed runs against the bed weight, the
    packing and Umf."""
    ex = sec.extra.get("ergun", {})
    out = []
    df = sec.df
    if df is not None and "dev_ergun_alpha_layers" in df:
        fixed = df[df["mode"] == "fixed"] if "mode" in df else df
        t = Table("table-ergun-voidages", "Below Umf on the paper's bed: Δp against "
                  "Eq. 41 at each voidage, and the wall columns' superficial velocity",
                  ["U (m/s)", "U/Umf", "Δp (Pa)", "Eq. 41 ε geom. (Pa)", "dev.",
                   "Eq. 41 cell α (Pa)", "dev.", "layer sum (Pa)", "dev.",
                   "αU wall / core", "wall time"])
        for _, r in fixed.iterrows():
            chk = to_float(r.get("u_over_umf")) < ERGUN_BELOW_UMF
            t.add([num(r.get("u_m_s"), 4), num(r.get("u_over_umf"), 3),
                   num(r.get("dp_Pa"), 4), num(r.get("dp_ergun_Pa"), 4),
                   dev_cell(to_float(r.get("dev_ergun")) * 100, TOL_ERGUN_PCT if chk else None,
                            1),
                   num(r.get("dp_ergun_alpha_mean_Pa"), 4),
                   dev_cell(to_float(r.get("dev_ergun_alpha_mean")) * 100, None, 1),
                   num(r.get("dp_ergun_alpha_layers_Pa"), 4),
                   dev_cell(to_float(r.get("dev_ergun_alpha_layers")) * 100, None, 1),
                   num(r.get("u_s_wall_over_core"), 3), cell(seconds(r.get("wall_s")), "num")])
        t.note = ergun_diagnosis(df, ex.get("mesh"))
        out.append(t)
    mesh = ex.get("mesh")
    if mesh is not None and not mesh.empty:
        t = Table("table-ergun-mesh", "Mesh study on the paper's bed (same packing): "
                  "fixed-bed Δp on each mesh",
                  ["cells", "Δx/d", "Δy/d", "Δz/d", "particles/cell", "mean cell α",
                   "U (m/s)", "Δp (Pa)", "dev. ε geom.", "dev. cell α", "dev. layers",
                   "αU wall / core", "wall time"])
        for _, r in mesh.iterrows():
            t.add([cell(str(r.get("cells"))), num(r.get("dx_over_d"), 3),
                   num(r.get("dy_over_d"), 3), num(r.get("dz_over_d"), 3),
                   num(r.get("particles_per_bulk_cell"), 3), num(r.get("alpha_mean"), 4),
                   num(r.get("u_m_s"), 4), num(r.get("dp_Pa"), 4),
                   dev_cell(to_float(r.get("dev_ergun")) * 100, None, 1),
                   dev_cell(to_float(r.get("dev_ergun_alpha_mean")) * 100, None, 1),
                   dev_cell(to_float(r.get("dev_ergun_alpha_layers")) * 100, None, 1),
                   num(r.get("u_s_wall_over_core"), 3), cell(seconds(r.get("wall_s")), "num")])
        out.append(t)
    fl = ex.get("fluidized")
    if fl is not None and not fl.empty:
        t = Table("table-ergun-fluidized", "Above Umf: Δp against the bed weight over a "
                  "window of each paper-bed run (batch-means SEM; less the particles' "
                  "momentum change over the window)",
                  ["run", "U/Umf", "window (s)", "Δp (Pa)", "± SEM", "weight (Pa)",
                   "Δp / W", "corrected / W", "± SEM / W", "state"])
        for _, r in fl.iterrows():
            startup = str(r.get("startup")).lower() == "true"
            t.add([cell(run_name(r.get("case"))),
                   num(r.get("u_over_umf"), 3),
                   cell(f"{to_float(r.get('start')):.3g}–{to_float(r.get('end')):.3g}"),
                   num(r.get("dp_mean"), 4), num(r.get("dp_sem"), 2), num(r.get("weight"), 4),
                   num(r.get("dp_over_weight"), 4), num(r.get("dp_corrected_over_weight"), 4),
                   num(r.get("corrected_sem_over_weight"), 2),
                   cell("start-up (before the run's average_start)" if startup
                        else "fluidized window")])
        t.note = ("The corrected mean's SEM is from batch means each less its own batch's "
                  "momentum change; a window is judged once it is inside the tolerance. "
                  "A start-up window (the bed lifting as a plug, then collapsing) is not the "
                  f"fluidized state the {TOL_BED_WEIGHT_PCT:g} % bed-weight check is about; "
                  "it is shown, not checked.")
        out.append(t)
    summ = ex.get("summary") or {}
    rec, umf = summ.get("packing_record") or {}, summ.get("umf") or {}
    if rec or umf:
        t = Table("table-ergun-packing", "The bed, its packing and Umf",
                  ["quantity", "value"])
        if summ.get("note"):
            t.add([cell(f"bed ({summ.get('profile', '')} profile)"), cell(summ["note"])])
        rows = [("solid fraction over the paper's 150 mm (paper: 0.600)",
                 rec.get("solid_fraction_over_bed_height")),
                ("bulk solid fraction (slab 3 d off floor and surface)",
                 rec.get("solid_fraction_bulk")),
                ("height holding the bed at the bulk fraction (m)",
                 rec.get("equivalent_height_m")),
                ("contacts per particle, mean", rec.get("coordination_mean")),
                ("contacts per particle, std", rec.get("coordination_std")),
                ("bond order Q6 (fcc 0.575, bcc 0.511, random → 0)", rec.get("q6")),
                ("refdem settle, wall time (s)", rec.get("wall_s")),
                ("Umf: sub-Umf fit meets the plateau (m/s)", umf.get("umf_simulated")),
                ("Umf: Eq. 41 = weight, geometric ε (m/s)", umf.get("umf_ergun")),
                ("Umf: Eq. 41 = weight, mean cell α (m/s)", umf.get("umf_ergun_alpha_mean")),
                ("Umf: paper (m/s)", umf.get("umf_paper"))]
        for name, v in rows:
            if v is not None and not (isinstance(v, float) and math.isnan(v)):
                t.add([cell(name), num(v, 4)])
        if umf.get("plateau_source"):
            t.note = f"Plateau used for the simulated Umf: {umf['plateau_source']}."
        out.append(t)
    return out
