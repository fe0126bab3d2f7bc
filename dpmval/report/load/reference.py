"""The reference bed run the package ships (``dpmval/reference_runs/``): its window,
statistics with standard errors, maps, momentum budget and the paper's rows at 2.0 Umf.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dpmval import paper as paper_data
from dpmval.metrics import bed as bm
from dpmval.metrics.coupling import budget_split
from dpmval.report.checks import MIN_WINDOW_S
from dpmval.scenes.bed.collect import (
    STARTUP_S,
    bed_weight_pa,
    collect_bed,
    gas_weight_n,
    statistics_with_se,
)
from dpmval.scenes.bed.coupling import read_budget
from dpmval.scenes.bed.reduce import read_pressure_blocks, read_series
from dpmval.scenes.bed.state import (
    REFERENCE_BED,
    STATE_FILE,
    momentum_series,
    reference_root,
)
from dpmval.scenes.bed.verify import require_store

REFERENCE_U_OVER_UMF = 2.0
GOAL_WINDOW_S = 5.0  # the reference run's statistics: its last 5 s, as the paper's 15-20 s


def reference_dir(root: Path | None = None) -> Path:
    """The reference run's saved state (the package's, unless ``root`` is given)."""
    return (root or reference_root()) / REFERENCE_BED


def reference_window(t_last: float) -> tuple[float, float, bool]:
    """(start, end, decided): the last GOAL_WINDOW_S s after the start-up, and whether it
    is long enough (MIN_WINDOW_S) for the checks; a run still in its start-up averages
    its second half, shown but not checked."""
    if t_last - STARTUP_S >= 0.5:
        start = max(STARTUP_S, t_last - GOAL_WINDOW_S)
    else:
        start = t_last / 2
    return start, t_last, t_last - start >= MIN_WINDOW_S - 1e-9


def reference_paper_rows() -> dict[str, dict[str, str]]:
    """Table 4 and 5 rows at the reference run's 2.0 Umf by source (values as printed)."""
    out: dict[str, dict[str, str]] = {}
    for key in ("table4", "table5"):
        for r in paper_data.table(key):
            if abs(float(r["u_over_umf"]) - REFERENCE_U_OVER_UMF) < 1e-6:
                out.setdefault(r["source"], {}).update(r)
    return out


def load_reference(root: Path | None = None) -> dict[str, Any] | None:
    """Statistics, maps and provenance of the reference run (None when not shipped)."""
    sdir = reference_dir(root)
    if not (sdir / STATE_FILE).is_file():
        return None
    require_store(sdir)  # its folded store verifies, or nothing of it is read
    state = json.loads((sdir / STATE_FILE).read_text())
    params = dict(state["parameters"])
    series = read_series(sdir)
    if not len(series["time"]):
        return None
    t_last = float(series["time"][-1])
    w0, w1, decided = reference_window(t_last)
    stats = statistics_with_se(sdir, params, w0, w1)
    result, arrays = collect_bed(sdir, {**params, "average_start": w0})
    return {"dir": sdir, "state": state, "params": params, "stats": stats,
            "budget": reference_budget(sdir, params),
            "decided": decided, "t_last": t_last, "series": series, "arrays": arrays,
            "particles_lost": result.get("particles_lost"),
            "mass_error_rel": result.get("mass_error_rel"),
            "paper_rows": reference_paper_rows(), "min_window_s": MIN_WINDOW_S}


BUDGET_BATCH_S = 0.25  # a few bubble cycles (~3 Hz): the budget's batches


def reference_budget(sdir: Path, params: dict[str, Any]) -> dict[str, float] | None:
    """Where the reference run's Δp·A − (W + dP_z/dt) goes, from the budget its reducer
    kept at every snapshot (``reduced/coupling.csv``; recorded from 2.49 s on), over
    everything recorded after the start-up (None when nothing was)."""
    b = read_budget(sdir)
    sel = b["time"] > STARTUP_S
    t = b["time"][sel]
    pressure = read_pressure_blocks(sdir)  # time means, a live case's steps or a state's
    if len(t) < 2 or not pressure:
        return None
    t_mom, pz = momentum_series(sdir, params)
    area = params["width"] * params["depth"]
    dp_area = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"],
                               params["gas_density"]) * area
    return budget_split(t, b["drag_N"][sel], b["transmitted_N"][sel],
                        b["collision_fz_N"][sel], t_mom, pz, pressure["time"], dp_area,
                        bed_weight_pa(params) * area, gas_weight_n(params), float(t[0]),
                        float(t[-1]), BUDGET_BATCH_S)
