"""Files a bed run leaves for the report: summary row, time-series CSVs, maps, figures.

The PNGs come from :mod:`dpmval.scenes.bed.figures` (which needs nothing from here); the
report embeds them as they are.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval import paper
from dpmval.metrics.tables45 import COLUMNS, verdicts
from dpmval.scenes.bed.figures import write_figures
from dpmval.scenes.bed.scene import BED_SPEC, FIG7_TIMES

SUMMARY_COLUMNS = (
    "u_over_umf", "mean_bed_height_m", "rms_bed_height_m", "expansion_frequency_Hz",
    "E_tot_J", "E_pot_pct", "E_gran_pct", "E_conv_pct", "E_rot_pct", "wall_s",
    "simulated_s", "n_particles", "np",
    "label", "backend", "profile", "paper_setup", "youngs_modulus", "dt", "window_start_s",
    "window_end_s", "particles_lost", "mass_error_rel", "pressure_drop_mean_Pa",
    "bed_weight_pressure_Pa", "wall_s_per_simulated_s", "case_disk_MB",
    # the window by the one rule (metrics.stationarity) and whether Tables 4-5 are decided
    "window_verdict", "window_decided", "window_status", "last_switch_s",
    *(c.se_key for c in COLUMNS),
    # per column against the paper's DPMFoam (metrics.tables45): pass | fail | n/a
    *(f"{c.key}_{x}" for c in COLUMNS for x in ("verdict", "dev_pct", "tol_pct")),
)
TABLE4 = ("mean_bed_height_m", "rms_bed_height_m", "expansion_frequency_Hz")
TABLE5 = ("E_tot_J", "E_pot_pct", "E_gran_pct", "E_conv_pct", "E_rot_pct")
PAPER_COLUMNS = tuple(f"paper_DPMFoam_{c}" for c in TABLE4 + TABLE5) + tuple(
    f"paper_Experiment_{c}" for c in TABLE4)
# what makes a run "the paper's bed": geometry, particles, gas, Umf
PAPER_GEOMETRY = ("width", "depth", "height", "cells_depth", "cells_width", "cells_height",
                  "n_particles", "particle_diameter", "particle_density", "gas_density",
                  "gas_viscosity", "umf", "inlet_velocity")
PAPER_MATERIAL = ("youngs_modulus", "wall_youngs_modulus", "poisson_ratio", "restitution",
                  "wall_restitution", "friction", "wall_friction", "dt", "drag")


def paper_setup(params: dict[str, Any]) -> str:
    """'exact', 'material-differs' (same bed, e.g. softer E) or 'no'."""
    defaults = BED_SPEC.defaults()
    if any(params[k] != defaults[k] for k in PAPER_GEOMETRY):
        return "no"
    if not any(math.isclose(params["u_over_umf"], u) for u in FIG7_TIMES):
        return "no"
    if any(params[k] != defaults[k] for k in PAPER_MATERIAL):
        return "material-differs"
    return "exact"


def paper_values(u_over_umf: float) -> dict[str, float]:
    """Tables 4-5 rows (DPMFoam, and the experiment for Table 4) at this velocity."""
    out: dict[str, float] = {}
    for name, cols in (("table4", TABLE4), ("table5", TABLE5)):
        for row in paper.table(name):
            if not math.isclose(float(row["u_over_umf"]), u_over_umf):
                continue
            if row["source"] in ("DPMFoam", "Experiment"):
                for c in cols:
                    if row.get(c):
                        out[f"paper_{row['source']}_{c}"] = float(row[c])
    return out


def _write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    names = list(columns)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names), strict=True):
            w.writerow([f"{v:.9g}" for v in row])
    return path


def write_run_outputs(result: dict[str, Any], out: Path, *, label: str,
                      profile: str) -> dict[str, Any]:
    """series.csv, pressure.csv, maps.npz, result.json and PNGs; returns the summary row."""
    out.mkdir(parents=True, exist_ok=True)
    params = result["parameters"]
    arrays = result.get("arrays", {})
    series = {k[len("series_"):]: v for k, v in arrays.items() if k.startswith("series_")}
    if series:
        _write_csv(out / "series.csv", series)
    if "pressure_time" in arrays:
        _write_csv(out / "pressure.csv", {"time": arrays["pressure_time"],
                                          "pressure_drop_Pa": arrays["pressure_drop_Pa"]})
    maps = {k: arrays[k] for k in ("snapshot_time", "solid_fraction_snapshots",
                                   "solid_fraction_mean", "particle_velocity_mean",
                                   "solid_fraction_mean_solver", "gas_velocity_mean_solver")
            if k in arrays}
    if maps:
        np.savez_compressed(out / "maps.npz", **maps)
    row: dict[str, Any] = {c: result.get(c) for c in SUMMARY_COLUMNS}
    row.update(u_over_umf=params["u_over_umf"], label=label,
               backend=result.get("backend") or "openfoam", profile=profile,
               paper_setup=paper_setup(params), youngs_modulus=params["youngs_modulus"],
               dt=params["dt"], np=result.get("np", params["np"]),
               n_particles=params["n_particles"])
    sim = result.get("simulated_s") or 0.0
    row["wall_s_per_simulated_s"] = (result.get("wall_s") or math.nan) / sim if sim else math.nan
    if row["paper_setup"] != "no":
        row.update(paper_values(params["u_over_umf"]))
        for v in verdicts(result, params["u_over_umf"], bool(result.get("window_decided")),
                          str(result.get("window_status") or "")):
            row.update({f"{v.key}_verdict": v.status, f"{v.key}_dev_pct": v.dev_pct,
                        f"{v.key}_tol_pct": v.tol_pct})
    shown = {k: v for k, v in result.items() if k != "arrays"}
    (out / "result.json").write_text(json.dumps(shown, indent=2, default=str) + "\n",
                                     encoding="utf-8")
    try:
        write_figures(result, out, paper=row)
    except ImportError:  # matplotlib missing: the CSVs are still complete
        pass
    return row


def write_summary(rows: list[dict[str, Any]], path: Path) -> Path:
    """bed_summary.csv: one row per run, this run's metrics then the paper's.

    Rows of other labels already in the file are kept (runs of one velocity at a time
    add up), sorted by velocity.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = list(SUMMARY_COLUMNS) + list(PAPER_COLUMNS)
    labels = {r.get("label") for r in rows}
    if path.is_file():
        with open(path, encoding="utf-8") as fh:
            old = [r for r in csv.DictReader(fh) if r.get("label") not in labels]
        rows = old + list(rows)
    rows = sorted(rows, key=lambda r: float(r.get("u_over_umf") or 0))
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({c: ("" if row.get(c) is None else row.get(c)) for c in columns})
    return path
