"""The reference run's tables: Tables 4-5 at 2.0 Umf with standard errors under the
paper's four rows, and its momentum budget.
"""

from __future__ import annotations

from typing import Any

from dpmval.report.checks import (
    deviation,
)
from dpmval.report.fmt import (
    pct,
    sig,
)
from dpmval.report.tables.cells import Table, cell, dev_cell, num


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
