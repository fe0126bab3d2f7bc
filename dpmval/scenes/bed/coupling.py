"""A bed case's momentum budget split into its particle and gas halves, from the fields
DPMFoam writes (``dpmval coupling CASE``; the why is in :mod:`dpmval.metrics.coupling`).

It reads every written time that kept its raw fields (``--set keep_raw=true``, or a
fixed-bed Ergun case's last time): the cloud's ``UTrans``/``UCoeff``, ``alpha.air``, each
particle's velocity, diameter, density and collision force, and the per-step pressure
probes. The mesh must be the bed scene's single uniform block (cell ``i + nx*(j + ny*k)``,
z the height), serial or decomposed (``cellProcAddressing`` maps each rank's cells back).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.foam.readers import cloud_times, read_case_cloud
from dpmval.metrics import bed as bm
from dpmval.metrics.coupling import budget_batches
from dpmval.outdir import appended_text
from dpmval.scenes.bed.budget import (
    BUDGET_COLUMNS,
    BUDGET_FILE,
    BudgetReader,
    budget_dir,
    field_roots,
)
from dpmval.scenes.bed.collect import bed_weight_pa, gas_weight_n
from dpmval.scenes.bed.reduce import REDUCED, read_pressure
from dpmval.scenes.bed.state import case_params


def coupling_times(case: Path | str) -> list[float]:
    """Written times (> 0) that kept what the budget needs: the cloud and ``UTrans``."""
    case = Path(case)
    root = field_roots(case)[0]
    return [t for t in cloud_times(case) if t > 0 and budget_dir(root, t) is not None]


def _params(case: Path) -> dict[str, Any]:
    if not (case / "case.json").is_file() or not (case / "system").is_dir():
        raise ParameterError("case", str(case), "a bed case folder rendered by dpmval "
                             "(…/<label>/case, with case.json)")
    params = case_params(case)
    if "cells_height" not in params:
        raise ParameterError("case", str(case), "a bed or Ergun case (a bed scene's mesh)")
    return params


def coupling_samples(case: Path | str) -> dict[str, np.ndarray]:
    """Per written time: the drag on the particles (−ΣUTrans_z/Δt), what the pressure
    carries of it through 1/A-weighted faces, Σ f_z, the particles' momentum P_z and the
    Δp·A of that step; and every step's Δp·A (``steps_time``, ``steps_dp_area_N``).
    Raises :class:`ParameterError` naming what the case lacks."""
    case = Path(case)
    params = _params(case)
    rho = params["gas_density"]
    times = coupling_times(case)
    if not times:
        raise ParameterError("case", str(case), "a bed case with raw written times "
                             "(run it with --set keep_raw=true)")
    pressure = read_pressure(case)
    if not pressure:
        raise ParameterError("case", str(case), "a case run with its pressure probes "
                             "(pressure_probes=true)")
    area = params["width"] * params["depth"]
    dp_area = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"], rho) * area
    rows: dict[str, list[float]] = {k: [] for k in (
        "time", "drag_N", "transmitted_N", "collision_fz_N", "momentum_z", "dp_area_N")}
    reader = BudgetReader(case, params)
    with_f = params["collisions"] and not params["fixed_bed"]
    for t in times:
        cloud = read_case_cloud(case, t, fields=("U", "d", "rho", "nParticle", "f")
                                if with_f else ("U", "d", "rho", "nParticle"))
        budget = reader.at(t, float(cloud["f"][:, 2].sum()) if with_f else 0.0)
        if budget is None:
            continue
        mass = cloud["nParticle"] * cloud["rho"] * math.pi / 6 * cloud["d"] ** 3
        for k in BUDGET_COLUMNS:
            rows[k].append(budget[k])
        rows["momentum_z"].append(float((mass * cloud["U"][:, 2]).sum()))
        rows["dp_area_N"].append(float(dp_area[int(np.argmin(np.abs(pressure["time"] - t)))]))
    out = {k: np.array(v) for k, v in rows.items()}
    out.update(steps_time=np.asarray(pressure["time"], float), steps_dp_area_N=dp_area)
    return out


def coupling_windows(case: Path | str, per_window: int = 10) -> list[dict[str, Any]]:
    """The budget over windows of ``per_window`` written intervals, each in % of the
    bed's weight W: the gas side's gap (mean Δp·A over every step − gas weight − mean
    drag), the part the 1/A face weighting accounts for (transmitted − drag), and the
    particle side's gap (W + ΔP_z/Δt − drag − Σ f_z), the drag's SE beside them (one
    instantaneous sample per written time). A fixed bed gives one window per written
    time (its particles do not move: no ΔP_z)."""
    case = Path(case)
    params = _params(case)
    s = coupling_samples(case)
    weight = bed_weight_pa(params) * params["width"] * params["depth"]
    gas_weight = gas_weight_n(params)
    t = s["time"]
    if params["fixed_bed"]:
        return [{"start_s": ti, "end_s": ti, "samples": 1,
                 "dp_area_N": s["dp_area_N"][i], "drag_N": s["drag_N"][i],
                 "drag_se_N": math.nan, "transmitted_N": s["transmitted_N"][i],
                 "gas_gap_pct_of_drag": 100 * (s["dp_area_N"][i] - gas_weight
                                               - s["drag_N"][i]) / s["drag_N"][i],
                 "model_gap_pct_of_drag": 100 * (s["transmitted_N"][i]
                                                 - s["drag_N"][i]) / s["drag_N"][i]}
                for i, ti in enumerate(t)]
    # windows open at the first written time, not at t = 0: the injection step is not
    # in the budget (measured: the parcels DPMFoam injects at t = 0 lose 2 W dt in that
    # step with no drag recorded; every later step closes to round-off)
    edges = t[np.unique(np.r_[np.arange(0, len(t) - 1, per_window), len(t) - 1])]
    batches = budget_batches(edges, t, s["drag_N"], s["transmitted_N"], s["collision_fz_N"],
                             t, s["momentum_z"], s["steps_time"], s["steps_dp_area_N"],
                             weight, gas_weight)
    return [{"start_s": b["start_s"], "end_s": b["end_s"], "samples": int(b["samples"]),
             "dp_area_N": b["dp_area"], "drag_N": b["drag"], "drag_se_N": b["drag_se"],
             "transmitted_N": b["drag"] + b["transmission"],
             "collision_fz_N": b["walls"], "weight_plus_dPdt_N": b["weight_plus_dPdt"],
             "gas_gap_pct_W": 100 * b["gas_gap"] / weight,
             "model_gap_pct_W": 100 * b["transmission"] / weight,
             "particle_gap_pct_W": 100 * b["unrecorded"] / weight,
             "se_pct_W": 100 * b["drag_se"] / weight} for b in batches]


def read_budget(case: Path | str) -> dict[str, np.ndarray]:
    """The budget a run's reducer kept at every snapshot (``reduced/coupling.csv``;
    empty arrays when it kept none)."""
    path = Path(case) / REDUCED / BUDGET_FILE
    if not path.is_file():
        return {c: np.zeros(0) for c in BUDGET_COLUMNS}
    # whole rows only (one being appended is not data); a snapshot reduced twice (an
    # interrupted poll): the last row
    rows = {r["time"]: r for r in csv.DictReader(io.StringIO(appended_text(path)))}
    ordered = sorted(rows.values(), key=lambda r: float(r["time"]))
    return {c: np.array([float(r[c]) for r in ordered]) for c in BUDGET_COLUMNS}
