"""The bed section's tables: the Table 4-5 analogues and the runs.
"""

from __future__ import annotations

from typing import Any

from dpmval.report.fmt import (
    is_num,
    seconds,
    short_key,
)
from dpmval.report.model import SectionData
from dpmval.report.tables.cells import Table, cell, dev_cell, num, pnum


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



def _source_label(r: dict[str, Any]) -> str:
    if r["kind"] == "run":
        parts = [x for x in (r.get("code"), r.get("profile")) if x]   # refdem's: named
        label = f"this run ({', '.join(parts)})" if parts else "this run (DPMFoam)"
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
