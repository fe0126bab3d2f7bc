"""The bed's cost per step from the solver's own log and the bed's own occupancy.

``dpmval bench bed-cost CASE``: the cost model of issue 27 item 5, fitted to a running or
finished bed case (the reference runs are the data: their logs give every step's CPU
time, their reduced store every 0.01 s the per-cell particle counts). One step of DPMFoam
is the gas solve plus ``n_sub`` collision sub-cycles (``CollidingCloud::evolve``); a
sub-cycle moves every particle through the mesh (tracking, interpolation, drag) and runs
the pair search over the cell interaction lists
(:func:`dpmval.metrics.collision_cost.pair_work`), so::

    step CPU = g + n_sub * (a * N_rank + b * P_rank)

with P the pair evaluations of the busier rank. Within one run N and n_sub are fixed,
so the steps' scatter against P (the bed's bubbles move the particles between dense and
dilute cells) gives b; the lever bench (the same state at several ``dt``: another n_sub
per step) gives g and the per-sub-cycle cost k = a N + b P; together the split of a
sub-cycle between pair search and the rest. Printed as a table; no timed assertion.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.foam.logs import parse_log_lines
from dpmval.metrics.collision_cost import pair_work
from dpmval.scenes.bed.reduce import snapshot_files

MIN_PAIR_SPREAD = 0.1  # the pair counts' range, of their mean, below which no slope is fitted


def _rank_columns(params: dict[str, Any]) -> np.ndarray | None:
    """The rank of each width column under the bed's ``simple (1 np 1)`` decomposition."""
    ny, np_ = int(params["cells_width"]), int(params.get("np") or 1)
    if np_ <= 1:
        return None
    return np.minimum(np.arange(ny) * np_ // ny, np_ - 1)


def _logs(case: Path) -> list[Path]:
    """Every segment's solver log: the finished ones gzipped in ``reduced/logs``, then the
    case's own (finished or running)."""
    return [*sorted((case / "reduced" / "logs").glob("*.gz")),
            *(p for p in (case / "log.DPMFoam", case / "log.DPMFoam.running") if p.is_file())]


def occupancy_series(case: Path, params: dict[str, Any]) -> list[dict[str, float]]:
    """Per snapshot: time, the busier rank's particles, pairs and list copies."""
    cells = (int(params["cells_depth"]), int(params["cells_width"]),
             int(params["cells_height"]))
    ranks = _rank_columns(params)
    out = []
    for t, path in snapshot_files(case):
        with np.load(path) as z:
            if "count" not in z or z["count"].size != math.prod(cells):
                continue
            work = pair_work(z["count"], cells, ranks)
        busy = max(work, key=lambda w: w.pairs)
        out.append({"time": t, "particles": busy.particles, "pairs": busy.pairs,
                    "list_copies": busy.list_copies})
    return out


def step_series(case: Path) -> list[dict[str, float]]:
    """Per step: time, rank 0's CPU for the step, sub-cycles (from every log kept)."""
    rows: list[dict[str, float]] = []
    for log in _logs(case):
        with (gzip.open(log, "rt", errors="replace") if log.suffix == ".gz"
              else open(log, encoding="utf-8", errors="replace")) as fh:
            steps = [r for r in parse_log_lines(fh) if r.get("execution_s") is not None]
        # the first steps carry the start-up
        for prev, r in zip(steps[5:], steps[6:], strict=False):
            rows.append({"time": r["time"], "cpu_s": r["execution_s"] - prev["execution_s"],
                         "subcycles": r.get("subcycles") or 1.0})
    return rows


def fit_case(case: Path | str) -> dict[str, Any]:
    """Step CPU against the busier rank's pair count, one point per snapshot interval."""
    case = Path(case)
    meta = case / "case.json"
    if not meta.is_file():
        raise ParameterError("case", str(case), "a bed case folder (holds case.json)")
    params = json.loads(meta.read_text(encoding="utf-8"))["parameters"]
    occ = {round(o["time"], 6): o for o in occupancy_series(case, params)}
    steps = step_series(case)
    interval = float(params["write_interval"])
    points = []
    for t0, o in sorted(occ.items()):
        sel = [s for s in steps if t0 < s["time"] <= t0 + interval + 1e-9]
        if len(sel) < 5:
            continue
        sub = float(np.median([s["subcycles"] for s in sel]))
        # the mean, not the median: the log prints ExecutionTime to 0.01 s, so a small
        # case's per-step differences are mostly 0 or 0.01 (the median then reads 0);
        # their mean is the interval's CPU over its steps, quantized to 0.01 s / steps
        cpu = float(np.mean([s["cpu_s"] for s in sel]))
        points.append({**o, "step_cpu_s": cpu, "subcycles": sub,
                       "sub_cpu_s": cpu / sub, "steps": len(sel)})
    out: dict[str, Any] = {"case": str(case), "points": points, "dt": params["dt"],
                           "interval_s": interval,
                           "np": params.get("np"), "n_particles": params["n_particles"]}
    if points:
        p = np.array([q["pairs"] for q in points])
        y = np.array([q["sub_cpu_s"] for q in points])
        out.update(pairs_mean=float(p.mean()), pairs_range=(float(p.min()), float(p.max())),
                   sub_cpu_mean_s=float(y.mean()), pair_cost_s=float(y.mean() / p.mean()))
    # a slope needs the bed to have moved particles between dense and dilute cells
    if len(points) >= 4 and np.ptp(p) > MIN_PAIR_SPREAD * p.mean():
        slope, icpt = np.polyfit(p, y, 1)
        resid = y - (slope * p + icpt)
        out.update(pair_s=float(slope), intercept_s=float(icpt),
                   r2=float(1 - resid.var() / y.var()) if y.var() > 0 else math.nan,
                   pair_share=float(slope * p.mean() / y.mean()))
    return out


def lines(fit: dict[str, Any]) -> list[str]:
    """The fit as the lines ``dpmval bench bed-cost`` prints."""
    pts = fit["points"]
    out = [f"{fit['case']}: {len(pts)} snapshot intervals of {fit['interval_s']:g} s, "
           f"dt {fit['dt']:g} s, {fit['np']} ranks, {fit['n_particles']} particles"]
    if "pairs_mean" not in fit:
        return [*out, "no snapshot interval with >= 5 logged steps"]
    lo, hi = fit["pairs_range"]
    out += [
        f"pair evaluations per sub-cycle (busier rank): mean {fit['pairs_mean']:.4g} "
        f"(range {lo:.4g}-{hi:.4g})",
        f"CPU per sub-cycle: {fit['sub_cpu_mean_s'] * 1e3:.1f} ms, "
        f"{fit['pair_cost_s'] * 1e9:.0f} ns per pair evaluation in all"]
    if "pair_s" in fit:
        out.append(f"fit: {fit['intercept_s'] * 1e3:.1f} ms + {fit['pair_s'] * 1e9:.1f} ns x "
                   f"pairs (R^2 {fit['r2']:.2f}); the pair search's share "
                   f"{100 * fit['pair_share']:.0f} %")
    else:
        out.append(f"no slope: the pair count varies by less than {MIN_PAIR_SPREAD:.0%} "
                   "over these intervals")
    return out


def bench_bed_cost(out_dir: Path, cases: list[Path]) -> dict[str, Any]:
    """``dpmval bench bed-cost --case DIR ...``: the fit per case, printed as lines."""
    fits = [fit_case(c) for c in cases]
    return {"benchmark": "bed-cost", "fits": [{k: v for k, v in f.items() if k != "points"}
                                             for f in fits],
            "points": {f["case"]: f["points"] for f in fits},
            "lines": [line for f in fits for line in lines(f)]}
