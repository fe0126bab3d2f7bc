"""The report's tables: every table is a :class:`Table` of cells the template draws alike.

Rendering only: each builder receives loaded data (:mod:`dpmval.report.load`) and turns
it into rows; a cell outside its check's tolerance is coloured with the tolerance from
:mod:`dpmval.report.checks`, so a table and its check never disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from dpmval.report.checks import (
    BED_WEIGHT_ABOVE_UMF,
    ERGUN_BELOW_UMF,
    IMPULSE_EXEMPT,
    TOL_BED_WEIGHT_PCT,
    TOL_ERGUN_PCT,
    TOL_IMPULSE_PAPER_PCT,
    TOL_IMPULSE_THEORY_PCT,
    TOL_INTERP_PAPER_PCT,
    TOL_OBLIQUE_PCT,
    TOL_REFDEM_REL,
    deviation,
)
from dpmval.report.fmt import (
    case_range,
    is_num,
    pct,
    run_name,
    seconds,
    short_key,
    sig,
    to_float,
    when,
)
from dpmval.report.load import flatten
from dpmval.report.model import SectionData


@dataclass
class Table:
    """A rendered table: the template draws every Table the same way (tests parse it)."""

    id: str
    caption: str
    columns: list[str]
    rows: list[list[dict[str, Any]]] = field(default_factory=list)
    note: str = ""
    groups: list[tuple[str, int]] = field(default_factory=list)  # header row above columns

    def add(self, cells: list[Any], cls: str = "") -> None:
        row = [c if isinstance(c, dict) else {"text": c} for c in cells]
        if cls:
            for c in row:
                c["cls"] = (c.get("cls", "") + " " + cls).strip()
        self.rows.append(row)


def cell(text: Any, cls: str = "", title: str = "") -> dict[str, Any]:
    return {"text": "–" if text is None else str(text), "cls": cls, "title": title}


def dev_cell(value: Any, tol: float | None, decimals: int = 2) -> dict[str, Any]:
    """A signed percentage, red when outside ``tol`` (if given)."""
    if not is_num(value):
        return cell("–")
    cls = "num"
    if tol is not None:
        cls += " bad" if abs(float(value)) > tol else " good"
    return cell(pct(value, decimals), cls)


def num(value: Any, n: int = 4) -> dict[str, Any]:
    return cell(sig(value, n), "num")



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


def pnum(r: dict[str, Any], m: str, n: int) -> dict[str, Any]:
    """A paper value as the paper prints it, or this run's value to ``n`` figures."""
    text = (r.get("raw") or {}).get(m)
    if text not in (None, ""):
        return cell(text, "num")
    return num(r.get(m), n)


def bed_tables(rows4: list[dict[str, Any]], rows5: list[dict[str, Any]]) -> list[Table]:
    """The Table 4 and 5 analogues from :func:`dpmval.report.load.bed_comparison` rows."""
    t4 = Table("table-bed-4", "Table 4 analogue: bed expansion dynamics",
               ["source", "U/Umf", "⟨h_p⟩_t (m)", "dev.", "RMS⟨h_p⟩ (m)", "dev.",
                "expansion freq. (Hz)", "dev.", "simulated (s)"])
    for r in rows4:
        run = r["kind"] == "run"
        dev = r.get("dev", {})
        t4.add([cell(_source_label(r)), num(r["u"], 3),
                pnum(r, "mean_bed_height_m", 3),
                dev_cell(dev.get("mean_bed_height_m"), None, 1) if run else cell(""),
                pnum(r, "rms_bed_height_m", 2),
                dev_cell(dev.get("rms_bed_height_m"), None, 0) if run else cell(""),
                pnum(r, "expansion_frequency_Hz", 2),
                dev_cell(dev.get("expansion_frequency_Hz"), None, 0) if run else cell(""),
                num(r.get("simulated_s"), 3) if run else cell("20 (avg. 5)" if
                                                              r["source"] != "Experiment"
                                                              else "")],
               cls="run" if run else "")
    t4.note = ("Experiment, DPM, TFM: Goldschmidt via the paper; DPMFoam (paper): the paper's "
               "run; dev. = this run vs the paper's DPMFoam; paper values as printed.")
    if any(r.get("paper_setup") in ("no", "material-differs") for r in rows4):
        t4.note += " † this run's set-up differs from the paper's (see Bed runs)."
    t5 = Table("table-bed-5", "Table 5 analogue: particle-phase energy",
               ["source", "U/Umf", "E_tot (J)", "dev.", "E_pot/E_tot (%)", "E_gran/E_tot (%)",
                "E_conv/E_tot (%)", "E_rot/E_tot (%)"])
    for r in rows5:
        run = r["kind"] == "run"
        dev = r.get("dev", {})
        t5.add([cell(_source_label(r)), num(r["u"], 3), pnum(r, "E_tot_J", 3),
                dev_cell(dev.get("E_tot_J"), None, 1) if run else cell(""),
                pnum(r, "E_pot_pct", 3), pnum(r, "E_gran_pct", 2),
                pnum(r, "E_conv_pct", 3), pnum(r, "E_rot_pct", 2)],
               cls="run" if run else "")
    t5.note = "TFM has no rotational energy (–)."
    return [t4, t5]


def reference_tables(ref: dict[str, Any]) -> list[Table]:
    """Tables 4-5 of the reference run (± SE) under the paper's four rows at 2.0 Umf."""
    st, rows = ref["stats"], ref["paper_rows"]
    label = f"this project's reference run ({ref['t_last']:.2f} s simulated)"
    t4 = Table("table-bed-ref-4", "Reference run, Table 4 at 2.0 Umf: bed expansion",
               ["source", "⟨h_p⟩_t (m)", "± SE", "dev.", "RMS⟨h_p⟩ (m)", "± SE", "dev.",
                "frequency (Hz)", "± SE", "dev."])
    t5 = Table("table-bed-ref-5", "Reference run, Table 5 at 2.0 Umf: particle-phase energy",
               ["source", "E_tot (J)", "± SE", "dev.", "E_pot (%)", "± SE", "E_gran (%)",
                "± SE", "E_conv (%)", "± SE", "E_rot (%)", "± SE"])
    for src in ("Experiment", "DPM", "DPMFoam", "TFM"):
        r = rows.get(src, {})
        if "mean_bed_height_m" in r:
            t4.add([cell(src if src != "DPMFoam" else "DPMFoam (paper)"),
                    cell(r["mean_bed_height_m"], "num"), cell(""), cell(""),
                    cell(r["rms_bed_height_m"], "num"), cell(""), cell(""),
                    cell(r["expansion_frequency_Hz"], "num"), cell(""), cell("")])
        if "E_tot_J" in r:
            t5.add([cell(src if src != "DPMFoam" else "DPMFoam (paper)"),
                    cell(r["E_tot_J"], "num"), cell(""), cell("")]
                   + [c for k in ("E_pot", "E_gran", "E_conv", "E_rot")
                      for c in (cell(r.get(f"{k}_pct") or "–", "num"), cell(""))])
    foam = rows["DPMFoam"]

    def dev(key: str) -> dict[str, Any]:
        return dev_cell(deviation(st[key], float(foam[key])), None, 1)

    t4.add([cell(label), num(st["mean_bed_height_m"], 4), num(st["mean_bed_height_se_m"], 2),
            dev("mean_bed_height_m"), num(st["rms_bed_height_m"], 3),
            num(st["rms_bed_height_se_m"], 2), dev("rms_bed_height_m"),
            num(st["expansion_frequency_Hz"], 3), num(st["expansion_frequency_se_Hz"], 2),
            dev("expansion_frequency_Hz")], cls="run")
    t5.add([cell(label), num(st["E_tot_J"], 4), num(st["E_tot_se_J"], 2), dev("E_tot_J")]
           + [c for k in ("E_pot", "E_gran", "E_conv", "E_rot")
              for c in (num(st[f"{k}_pct"], 3), num(st[f"{k}_se_pct"], 2))], cls="run")
    note = (f"Window {st['window_start_s']:.2f}–{st['window_end_s']:.2f} s "
            f"({st['window_s']:.2f} s; the paper averages 15–20 s). SE: batch means over "
            f"{st['n_batches']} batches of 0.5 s. Frequency: the spectral peak over the "
            f"window; its SE from the bed's {st.get('n_cycles', 0)} full cycles in it (the "
            f"spread of their periods; mean cycle frequency "
            f"{sig(st.get('cycle_frequency_Hz'), 3)} Hz), since a 0.5 or 1 s batch cannot "
            "resolve a 1.3–2 Hz peak. dev. = against the paper's DPMFoam row.")
    changes = ref["state"].get("settings_changes") or []
    if changes:  # a run that switched a setting half-way says where
        note += " Settings switched during the run: " + "; ".join(
            f"from {c['at_s']:g} s " + ", ".join(f"{k} {v[0]:g} → {v[1]:g}"
                                                   if all(isinstance(x, int | float) for x in v)
                                                   else f"{k} {v[0]} → {v[1]}"
                                                   for k, v in c["changed"].items())
            for c in changes) + " (docs/bed.md)."
    t4.note = note
    t5.note = (f"Δp {sig(st.get('pressure_drop_Pa'), 4)} ± "
               f"{sig(st.get('pressure_drop_se_Pa'), 2)} Pa; less the particles' momentum "
               f"change {sig(st.get('pressure_drop_corrected_Pa'), 4)} Pa against the bed "
               f"weight {sig(st['bed_weight_pressure_Pa'], 4)} Pa "
               f"({pct(st.get('pressure_drop_vs_weight_pct'), 1)}). TFM has no rotational "
               "energy.")
    budget = ref.get("budget")
    return [t4, t5] + ([budget_table(budget)] if budget and budget["batches"] else [])


def budget_table(b: dict[str, Any]) -> Table:
    """The reference run's Δp·A − (W + dP/dt) split into where it goes (docs/bed.md)."""
    w = b["weight"]
    t = Table("table-bed-ref-budget",
              f"Reference run: where Δp·A − (W + dP/dt) goes, {b['start_s']:.2f}–"
              f"{b['end_s']:.2f} s", ["term", "N", "% of W", "± SE (% of W)"])

    def row(label: str, value: float, se: float | None) -> None:
        t.add([cell(label), num(value, 4), num(100 * value / w, 3),
               num(100 * se / w, 2) if se is not None else cell("")])

    row("Δp·A (time mean)", b["dp_area"], b["dp_area_se"])
    row("W + dP_z/dt (the particles' weight and momentum change)", b["weight_plus_dPdt"],
        b["weight_plus_dPdt_se"])
    row("drag on the particles, −ΣUTrans/Δt", b["drag"], b["drag_se"])
    row("= Δp·A − (W + dP_z/dt)", b["excess"], b["excess_se"])
    row("  gas weight (ρ g A H)", b["gas_weight"], None)
    row("  gas side: Δp·A − gas weight − drag", b["gas_gap"], b["gas_gap_se"])
    row("    of which the 1/A face weighting", b["transmission"], b["transmission_se"])
    row("  − walls' contact forces Σ f_z", -b["walls"], b["walls_se"])
    row("  − unrecorded force on the particles (front/back rebound friction)",
        -b["unrecorded"], b["unrecorded_se"])
    t.note = (f"{int(b['batches'])} batches of {b['batch_s']:g} s (SE: batch means; none "
              "below 4); drag, its transmission and Σ f_z are one sample per 0.01 s "
              "snapshot, kept by the run's reducer (reduced/coupling.csv, from 2.49 s on). "
              "The unrecorded force is W + dP_z/dt − drag − Σ f_z: DPMFoam's rebound on the "
              "symmetry front/back planes (U −= μ·U_t at each centre hit) is the one force "
              "on the particles outside both (docs/bed.md).")
    return t


def _source_label(r: dict[str, Any]) -> str:
    if r["kind"] == "run":
        label = f"this run ({r['profile']})" if r.get("profile") else "this run (DPMFoam)"
        return label + (" †" if r.get("paper_setup") in ("no", "material-differs") else "")
    return "DPMFoam (paper)" if r["source"] == "DPMFoam" else str(r["source"])


def bed_run_table(sec: SectionData) -> Table:
    cols = [c for c in ("u_over_umf", "label", "profile", "paper_setup", "n_particles",
                        "particles_lost", "np", "dt", "youngs_modulus", "simulated_s",
                        "wall_s", "wall_s_per_simulated_s", "key") if c in sec.frame.columns]
    labels = {"u_over_umf": "U/Umf", "n_particles": "particles", "np": "MPI ranks",
              "simulated_s": "simulated (s)", "wall_s": "wall time", "key": "case key",
              "label": "run", "profile": "profile", "paper_setup": "paper's set-up?",
              "particles_lost": "lost", "dt": "Δt (s)", "youngs_modulus": "E (Pa)",
              "wall_s_per_simulated_s": "wall s per simulated s"}
    t = Table("table-bed-runs", "Bed runs", [labels[c] for c in cols])
    for _, r in sec.frame.iterrows():
        row = []
        for c in cols:
            v = r.get(c)
            if c == "wall_s":
                row.append(cell(seconds(v), "num"))
            elif c == "key":
                k = v if isinstance(v, str) else None
                row.append(cell(short_key(k), "key", k or ""))
            elif c in ("n_particles", "np", "particles_lost"):
                row.append(cell(int(v) if v is not None and is_num(v) else "–", "num"))
            elif c in ("label", "profile", "paper_setup"):
                row.append(cell(v if isinstance(v, str) else "–"))
            else:
                row.append(num(v, 4))
        t.add(row)
    return t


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


def bench_tables(sec: SectionData) -> list[Table]:
    tables = []
    for i, e in enumerate(sec.extra.get("entries", [])):
        obj = e.get("obj")
        nested = {}
        items = e["items"]
        if isinstance(obj, dict):
            # a dict of uniform dicts (e.g. one entry per backend/stiffness) -> its own table
            nested = {k: v for k, v in obj.items() if isinstance(v, dict) and v
                      and all(isinstance(x, dict) for x in v.values())
                      and len({tuple(x) for x in v.values()}) == 1}
            items = flatten({k: v for k, v in obj.items() if k not in nested})
        t = Table(f"table-bench-{i}", f"Benchmark {e['name']} ({e['path'].name}, "
                  f"{when(e['mtime'])})", ["quantity", "value"])
        for k, v in items:
            t.add([cell(k), cell(sig(v, 4) if is_num(v) else v, "num" if is_num(v) else "")])
        tables.append(t)
        for j, (name, sub) in enumerate(nested.items()):
            inner = list(next(iter(sub.values())))
            st = Table(f"table-bench-{i}-{j}", f"{e['name']}: {name}", [""] + inner)
            for rk, rv in sub.items():
                st.add([cell(rk)] + [num(rv.get(c), 4) if is_num(rv.get(c)) else
                                     cell(rv.get(c)) for c in inner])
            tables.append(st)
    return tables


def csv_table(tid: str, caption: str, df: pd.DataFrame, max_cols: int = 14) -> Table:
    """Any small CSV as a table (numbers to 4 significant figures)."""
    cols = list(df.columns[:max_cols])
    t = Table(tid, caption, cols)
    for _, r in df.iterrows():
        t.add([num(r[c], 4) if is_num(r[c]) and not isinstance(r[c], np.bool_)
               else cell("" if pd.isna(r[c]) else r[c])
               for c in cols])
    if len(df.columns) > max_cols:
        t.note = f"{len(df.columns) - max_cols} more column(s) in the CSV."
    return t




# ---------------------------------------------------------------------------- ergun extras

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


# ---------------------------------------------------------------------------- oblique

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
