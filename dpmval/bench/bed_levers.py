"""Bed cost levers against the quick profile's statistics, all measured in one run.

Every setting is the quick-profile bed (paper Goldschmidt bed, 24 750 particles,
u = 2 Umf as ``dpmval bed --profile quick``) run for the same short simulated window
(:data:`WINDOW_S`, from the settled dense packing) - the full 0.2 s quick window costs
~1 h CPU per setting on this machine. The statistics are averaged over that window:
<h_p> (mean particle height), Δp (inlet - outlet, every step), E_pot and E_gran (per
snapshot, every :data:`SAMPLE_S`). So they describe the start-up of fluidization, not the
bubbling steady state; a lever that survives this window is a candidate, not a proof.

The stock tutorial settings (E = 1e8 particles and walls, CRS = 12, cellPoint, 1 rank,
whatever the quick profile sets) run first and again
last: the two stock timings bracket the drift of the shared machine's load, and every
speedup is over their mean. Levers: E (3e7, 1e7), CRS 6, 2 MPI ranks, cell
interpolation, a sparser write interval, and combinations. Fixed-bed mode does not apply
(it freezes the particles: no bubbling statistics to keep; it is Ergun's lever).

Outputs in ``OUT/bed_levers/``: ``levers.csv``, ``levers.png``; rows are appended as each
run finishes, so an interrupted bench keeps what it measured.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpmval.bench import iter_timed, node_cpu_s
from dpmval.cache import ResultCache
from dpmval.errors import HarnessError, ParameterError
from dpmval.execution import CaseJob
from dpmval.foam.logs import read_solver_log
from dpmval.metrics.bed import sphere_mass, time_average
from dpmval.outdir import read_rows, write_rows
from dpmval.plotting import pyplot
from dpmval.scenes import get_scene
from dpmval.scenes.predict import bed_particle_speed, predict
from dpmval.stability import worst
from dpmval.stability.classify import BED_TOL_PCT, bed_deviations, classify_bed

log = logging.getLogger(__name__)

WINDOW_S = 5e-3
SAMPLE_S = 5e-4
STATS = ("mean_bed_height_m", "pressure_drop_mean_Pa", "E_pot_J", "E_gran_J")
# statistics from the snapshots (compared on shared sample times) -> their series column
SNAPSHOT_STATS = {"mean_bed_height_m": "mean_height_m", "E_pot_J": "E_pot_J",
                  "E_gran_J": "E_gran_J"}
BASE = {"u_over_umf": 2.0, "end_time": WINDOW_S, "write_interval": SAMPLE_S,
        "average_start": 0.0, "np": 1, "particle_store_interval": 0.0}
# the tutorial's settings (the quick profile itself now runs E = 1e7, CRS 10, 2 ranks)
STOCK: dict[str, Any] = {"youngs_modulus": 1e8, "wall_youngs_modulus": 1e8,
                         "collision_resolution_steps": 12, "interpolation": "cellPoint"}


def _E(e: float) -> dict[str, float]:
    """The E lever softens particles and walls together, as the quick profile does."""
    return {"youngs_modulus": e, "wall_youngs_modulus": e}


SETTINGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("stock", {}),
    ("E=3e7", _E(3e7)),
    ("E=1e7", _E(1e7)),
    ("CRS=6", {"collision_resolution_steps": 6}),
    ("np=2", {"np": 2}),
    ("cell", {"interpolation": "cell"}),
    ("write=2.5ms", {"write_interval": 2.5e-3}),
    ("E=1e7+CRS=6", {**_E(1e7), "collision_resolution_steps": 6}),
    ("E=1e7+np=2", {**_E(1e7), "np": 2}),
    ("E=1e7+CRS=6+np=2", {**_E(1e7), "collision_resolution_steps": 6, "np": 2}),
    ("CRS=6+np=2", {"collision_resolution_steps": 6, "np": 2}),
    ("E=3e7+CRS=6", {**_E(3e7), "collision_resolution_steps": 6}),
    ("E=3e7+CRS=6+np=2", {**_E(3e7), "collision_resolution_steps": 6, "np": 2}),
    # the gas step (Courant ~0.07 at 2e-5 s; CRS keeps the contacts resolved); 5e-5 keeps
    # the 0.5 ms samples on step times
    ("dt=5e-5", {"dt": 5e-5}),
    ("E=1e7+CRS=6+np=2+dt=5e-5", {**_E(1e7), "collision_resolution_steps": 6, "np": 2,
                                  "dt": 5e-5}),
    ("stock (again)", {}),
)
# what a bench's summary keeps of each row
SUMMARY_KEYS = ("setting", "status", "speedup", "cpu_speedup", "step_speedup",
                "step_cpu_speedup", "max_dev_pct")
FIELDS = ("setting", "status", "reasons", "within_tol", "wall_s", "cpu_s", "speedup",
          "cpu_speedup", "step_wall_s", "step_cpu_s", "step_speedup", "step_cpu_speedup",
          "steps", "mean_subcycles", "courant_max", "load_avg", "shared_samples",
          *STATS, *(f"{s}_dev_pct" for s in STATS), "max_dev_pct", "predicted", "packing")


def safe_label(label: str) -> str:
    """A setting's label as a folder name."""
    return "".join(c if c.isalnum() or c in "=.-" else "_" for c in label)


def step_costs(df: Any, skip: int = 5) -> dict[str, float]:
    """Solver wall (ClockTime) and CPU (ExecutionTime, rank 0) per step, start-up excluded."""
    out: dict[str, float] = {}
    if df is None or len(df) <= skip + 1:
        return out
    for col, key in (("clock_s", "step_wall_s"), ("execution_s", "step_cpu_s")):
        if col in df:
            v = df[col].dropna().to_numpy()
            if len(v) > skip + 1:
                out[key] = float(v[-1] - v[skip]) / (len(v) - 1 - skip)
    return out


def setting_job(label: str, overrides: dict[str, Any], work: Path,
                window_s: float = WINDOW_S) -> tuple[dict[str, Any], Any]:
    """One bed run's row and its case, forced (its timing must be this run's)."""
    params = get_scene("bed").resolve({**BASE, **STOCK, "end_time": window_s, **overrides},
                                      profile="quick")
    row: dict[str, Any] = {"setting": label, "predicted": worst(predict("bed", params))}
    return row, CaseJob("bed", params, work / safe_label(label), np=params["np"], force=True,
                        label=safe_label(label))


def setting_row(row: dict[str, Any], job: Any, timed: Any) -> dict[str, Any]:
    """The row of one bed run with the log's per-step summary; the cost measured here,
    or on a cluster the node's (solver wall, the log's CPU times the ranks)."""
    outcome = timed.outcome
    row["load_avg"] = timed.load_avg
    if isinstance(outcome, BaseException):
        if not isinstance(outcome, HarnessError):
            raise outcome
        row.update(status="unstable", reasons=str(outcome).splitlines()[0],
                   wall_s=timed.wall_s)
        return row
    result, case_dir = outcome, job.case_dir
    if timed.wall_s is None:
        row.update(wall_s=result.get("wall_s"), cpu_s=node_cpu_s(case_dir, job.np))
    else:
        row.update(wall_s=timed.wall_s, cpu_s=timed.cpu_children_s)
    row.update({k: result.get(k) for k in STATS})
    logp = case_dir / "log.DPMFoam"
    df = read_solver_log(logp) if logp.is_file() else None
    if df is not None and len(df):
        row["steps"] = len(df)
        row["mean_subcycles"] = (float(df["subcycles"].fillna(1).mean())
                                 if "subcycles" in df else 1.0)
        row["courant_max"] = float(df["courant_max"].max()) if "courant_max" in df else None
    row.update(step_costs(df))
    row["particles_lost"] = result.get("particles_lost")
    row["packing"] = packing_tag(case_dir)
    row["_log"] = df
    row["_params"] = job.params
    arrays = result.get("arrays") or {}
    row["_series"] = {stat: (arrays["series_time"], arrays[f"series_{col}"])
                      for stat, col in SNAPSHOT_STATS.items()
                      if "series_time" in arrays and f"series_{col}" in arrays}
    return row


def on_shared_times(row: dict[str, Any], stock: dict[str, Any]
                    ) -> tuple[dict[str, float], dict[str, float]]:
    """A setting's statistics and stock's, both over the snapshot times the two share.

    A sparser write interval changes only which snapshots the metrics see; in the 5 ms
    start-up window E_gran grows ~3x, so means over 2 vs 10 samples differed by ~60 %
    (measured) with identical dynamics. Pairwise, so one sparse setting does not thin
    every other comparison (E_gran of E=1e7+CRS=6+np=2: +3.19 % on 10 samples, +1.45 % on
    the 2 a global intersection kept).
    """
    stats = {k: row[k] for k in STATS if row.get(k) is not None}
    ref = {k: stock[k] for k in STATS if stock.get(k) is not None}
    mine, theirs = row.get("_series") or {}, stock.get("_series") or {}
    for stat in SNAPSHOT_STATS:
        if stat not in mine or stat not in theirs:
            continue
        shared = np.intersect1d(np.round(np.asarray(mine[stat][0], float), 9),
                                np.round(np.asarray(theirs[stat][0], float), 9))
        if not len(shared):
            continue
        for series, out in ((mine[stat], stats), (theirs[stat], ref)):
            t, x = (np.asarray(a, float) for a in series)
            keep = np.isin(np.round(t, 9), shared)
            out[stat] = time_average(t[keep], x[keep], 0.0)
        row["shared_samples"] = len(shared)
    return stats, ref


def iter_settings(settings: Sequence[tuple[str, dict[str, Any]]], work: Path,
                  window_s: float = WINDOW_S, executor: Any = None
                  ) -> Iterator[dict[str, Any]]:
    """Each setting's row as it finishes: here one at a time, on a cluster all at once."""
    pairs = [setting_job(label, over, work, window_s) for label, over in settings]
    timed = iter_timed([job for _, job in pairs], executor, ResultCache(work / "cache"))
    for (row, job), t in zip(pairs, timed, strict=True):
        yield setting_row(row, job, t)


def run_setting(label: str, overrides: dict[str, Any], work: Path,
                window_s: float = WINDOW_S, executor: Any = None) -> dict[str, Any]:
    """One bed run, forced (its timing is this run's), with the log's per-step summary."""
    return next(iter_settings([(label, overrides)], work, window_s, executor))


def series_from_case(case_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The snapshot series a finished case reduced (``reduced/series.csv``), by statistic."""
    path = Path(case_dir) / "reduced" / "series.csv"
    if not path.is_file():
        return {}
    df = pd.read_csv(path)
    return {stat: (df["time"].to_numpy(), df[col].to_numpy())
            for stat, col in SNAPSHOT_STATS.items() if col in df}


def packing_tag(case_dir: Path) -> str:
    """Short hash of the start positions: rows compare only with stock of the same start."""
    path = Path(case_dir) / "constant" / "kinematicCloudPositions"
    return hashlib.md5(path.read_bytes()).hexdigest()[:8] if path.is_file() else ""


def finish(rows: list[dict[str, Any]], tol_pct: float = BED_TOL_PCT) -> dict[str, Any]:
    """Per start packing: deviations vs its stock run, classes, speedups vs its stock time.

    The start packing is part of the comparison: if the scene's packing changes between
    runs (another engineer's edit), rows are compared with the stock run of their packing.
    """
    summary: dict[str, Any] = {}
    for tag in dict.fromkeys(r.get("packing", "") for r in rows):
        group = [r for r in rows if r.get("packing", "") == tag]
        part = _finish_group(group, tol_pct)
        if part:
            summary[tag or "all"] = part
    ok = [r for r in rows if r.get("within_tol") and r.get("speedup")]
    best = max(ok, key=lambda r: r["speedup"]) if ok else None
    summary["best"] = None if best is None else {
        k: best.get(k) for k in ("setting", "packing", "speedup", "cpu_speedup",
                                 "step_speedup", "step_cpu_speedup", "max_dev_pct")}
    return summary


def _finish_group(rows: list[dict[str, Any]], tol_pct: float) -> dict[str, Any]:
    stock = [r for r in rows if r["setting"].startswith("stock") and r.get("cpu_s")]
    if not stock:
        return {}
    wall_ref = sum(r["wall_s"] for r in stock) / len(stock)
    cpu_ref = sum(r["cpu_s"] for r in stock) / len(stock)
    for r in rows:
        if "_params" not in r:
            continue
        p = r["_params"]
        stats, ref = on_shared_times(r, stock[0])
        v = classify_bed(r["_log"], n_particles=p["n_particles"],
                         particle_mass=float(sphere_mass(p["particle_diameter"],
                                                         p["particle_density"])),
                         speed_limit=bed_particle_speed(p), stats=stats, reference=ref,
                         particles_lost=r.get("particles_lost"),
                         tol_pct=tol_pct)
        devs = bed_deviations(stats, ref)
        r.update({f"{k}_dev_pct": d for k, d in devs.items()})
        r["max_dev_pct"] = max((abs(d) for d in devs.values()), default=math.nan)
        r.update(status=v.status, reasons="; ".join(v.reasons),
                 within_tol=v.status == "stable")
        r["speedup"] = wall_ref / r["wall_s"]
        r["cpu_speedup"] = cpu_ref / r["cpu_s"] if r.get("cpu_s") else None
        for key, ref_key in (("step_speedup", "step_wall_s"), ("step_cpu_speedup",
                                                                 "step_cpu_s")):
            refs = [x[ref_key] for x in stock if x.get(ref_key)]
            if refs and r.get(ref_key):
                r[key] = sum(refs) / len(refs) / r[ref_key]
    return {"stock_wall_s": [r["wall_s"] for r in stock], "tolerance_pct": tol_pct,
            "settings": [r["setting"] for r in rows],
            "fastest_any": max((r for r in rows if r.get("speedup")),
                               key=lambda r: r["speedup"])["setting"]}


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    write_rows(path, rows, FIELDS)


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    plt = pyplot()

    done = [r for r in rows if r.get("speedup") is not None]
    fig, axes = plt.subplots(1, len(STATS), figsize=(16, 4.2), sharex=True)
    for ax, stat in zip(axes, STATS, strict=True):
        for r in done:
            dev = r.get(f"{stat}_dev_pct")
            if dev is None:
                continue
            color = "tab:green" if r.get("within_tol") else "tab:red"
            ax.scatter(r["speedup"], dev, color=color)
            ax.annotate(r["setting"], (r["speedup"], dev), fontsize=6,
                        xytext=(3, 3), textcoords="offset points")
        ax.axhspan(-BED_TOL_PCT, BED_TOL_PCT, color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_xlabel("wall-time speedup vs stock (same start packing)")
        ax.set_title(f"{stat}: deviation vs stock [%]", fontsize=9)
        ax.grid(alpha=0.3)
    fig.suptitle(f"bed levers, {WINDOW_S:g} s window (green: all statistics within "
                 f"{BED_TOL_PCT:g}%)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def select_settings(labels: Sequence[str] | None,
                    settings: Sequence[tuple[str, dict[str, Any]]] = SETTINGS
                    ) -> tuple[tuple[str, dict[str, Any]], ...]:
    """The named settings between the two stock runs (every ratio needs its stock)."""
    if not labels:
        return tuple(settings)
    known = dict(settings)
    unknown = [x for x in labels if x not in known]
    if unknown:
        raise ParameterError("levers", ",".join(unknown),
                             "names from: " + ", ".join(known))
    chosen = [x for x in labels if not x.startswith("stock")]
    return (settings[0], *((x, known[x]) for x in chosen), settings[-1])


def bench_bed_levers(out_dir: Path, settings: tuple[tuple[str, dict[str, Any]], ...]
                     = SETTINGS, window_s: float = WINDOW_S, executor: Any = None,
                     levers: Sequence[str] | None = None) -> dict[str, Any]:
    """``dpmval bench bed-levers``: levers.csv, levers.png and the best speedup."""
    settings = select_settings(levers, settings)
    out = Path(out_dir) / "bed_levers"
    work = out / "cases"
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    log.info("bed levers: %s", ", ".join(label for label, _ in settings))
    for row in iter_settings(settings, work, window_s, executor):
        rows.append(row)
        log.info("bed lever %s: %.1f s wall", row["setting"], row.get("wall_s") or math.nan)
        summary = finish(rows)
        write_csv(out / "levers.csv", rows)
    plot(rows, out / "levers.png")
    summary.update(benchmark="bed-levers", window_s=window_s, sample_s=SAMPLE_S,
                   elapsed_s=time.monotonic() - t0, csv=str(out / "levers.csv"),
                   plot=str(out / "levers.png"),
                   rows=[{k: r.get(k) for k in SUMMARY_KEYS} for r in rows])
    return summary


def reanalyze(out_dir: Path) -> dict[str, Any]:
    """Rebuild levers.csv/png from a finished bench's cases (logs, case.json), no rerun."""
    out = Path(out_dir) / "bed_levers"
    raw = read_rows(out / "levers.csv")
    rows = []
    for r in raw:
        row: dict[str, Any] = {}
        for k, v in r.items():
            try:
                row[k] = float(v) if v not in ("", None) else None
            except ValueError:
                row[k] = v
        case = out / "cases" / safe_label(r["setting"])
        if (case / "case.json").is_file() and row.get("cpu_s") is not None:
            meta = json.loads((case / "case.json").read_text(encoding="utf-8"))
            row["_params"] = meta["parameters"]
            logp = case / "log.DPMFoam"
            row["_log"] = read_solver_log(logp) if logp.is_file() else None
            row.update(step_costs(row["_log"]))
            row["_series"] = series_from_case(case)
            row["packing"] = packing_tag(case)
        rows.append(row)
    summary = finish(rows)
    write_csv(out / "levers.csv", rows)
    plot(rows, out / "levers.png")
    summary.update(rows=[{k: r.get(k) for k in SUMMARY_KEYS} for r in rows])
    return summary
