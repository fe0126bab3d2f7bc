"""Bed cost levers from a bubbling state: every setting continues the reference run.

:mod:`dpmval.bench.bed_levers` times the levers from the settled packing, where a step
costs ~2.3x less than with bubbles and the statistics describe a plug lifting off. The
long run's cost and statistics are those of the bubbling bed, so here every setting
starts from the same saved state of the reference run (``dpmval/reference_runs/
bed-u2umf``, at >= 1 s: bubbling) and runs the same short window (:data:`WINDOW_S`),
snapshots every :data:`SAMPLE_S`. The deviations are of the window means against stock
from the same state: the short-horizon response of each setting to the same bubbles,
not the long-time statistics (those need seconds per setting, the reference run's job).

Settings: stock (the tutorial's E = 1e8, CRS 12), E = 3e7 + CRS 6, the reference run's own
settings (E = 1e7, CRS 6), and on top of those: ``cell`` interpolation, gas steps 2.5x, 5x
and 12.5x the paper's 2e-5 s (DPMFoam sub-cycles the collisions to keep them resolved, so
the gas step moves only the fluid's share of the cost), and two of DPMFoam's fluid
controls no scene parameter exposes (one pressure corrector instead of two; the pressure
solver's tolerance 1e-6 -> 1e-5), applied as edits of the rendered ``system/fvSolution``
(each row names its edit). All run on the state's 2 ranks: its restart is decomposed so,
and the collision records of one rank's contacts with the other's particles are what an
exact restart needs; the rank lever is measured from rest by ``bed-levers`` (1 -> 2
ranks).

Outputs in ``OUT/bed_state_levers/``: ``levers.csv``, ``levers.png``; rows appended as
each setting finishes. Timings are this machine's, one setting at a time.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.bench import cpu_children_s
from dpmval.bench.bed_levers import (
    FIELDS,
    SNAPSHOT_STATS,
    STATS,
    STOCK,
    SUMMARY_KEYS,
    finish,
    on_shared_times,
    packing_tag,
    plot,
    safe_label,
    step_costs,
)
from dpmval.errors import HarnessError, ParameterError
from dpmval.foam.logs import read_solver_log
from dpmval.outdir import read_rows, write_rows
from dpmval.scenes import get_scene
from dpmval.scenes.bed.restore import refresh_case, restore_state
from dpmval.scenes.bed.state import REFERENCE_BED, changed_settings, reference_root
from dpmval.stability.classify import bed_deviations

log = logging.getLogger(__name__)

WINDOW_S = 5e-3
SAMPLE_S = 5e-4
STATE_ENV = "DPMVAL_LEVER_STATE"  # another saved state to start from (default: the reference)

# (label, parameter overrides, fvSolution edits {regex: replacement})
P_TOL = {r"(\n\s*\"\(p\|kinematicCloud:theta\)(?:Final)?\"\s*\{[^}]*?tolerance\s+)1e-06;":
         r"\g<1>1e-05;"}
ONE_CORRECTOR = {r"(\n\s*nCorrectors\s+)2;": r"\g<1>1;"}
COLUMNS = (*FIELDS, *(f"{s}_dev_ref_pct" for s in STATS), "max_dev_ref_pct",
           *(f"{s}_dev_run_pct" for s in STATS), "max_dev_run_pct", "edits", "start_s")
REF: dict[str, Any] = {}  # the reference run's settings: E = 1e7, CRS 6 (at dt 2e-5)
REFERENCE_LABEL = "reference (E=1e7+CRS=6)"  # the state continued as it was computed
SETTINGS: tuple[tuple[str, dict[str, Any], dict[str, str]], ...] = (
    ("stock", dict(STOCK), {}),
    ("E=3e7+CRS=6", {"youngs_modulus": 3e7, "wall_youngs_modulus": 3e7}, {}),
    (REFERENCE_LABEL, REF, {}),
    ("reference+cell", {"interpolation": "cell"}, {}),
    ("reference+dt=5e-5", {"dt": 5e-5}, {}),
    ("reference+dt=1e-4", {"dt": 1e-4}, {}),
    ("reference+dt=2.5e-4", {"dt": 2.5e-4}, {}),
    ("reference+nCorrectors=1", REF, ONE_CORRECTOR),
    ("reference+p_tol=1e-5", REF, P_TOL),
    ("reference (again)", REF, {}),
    # from the run's own settings (dt 5e-5, 3 sub-cycles per step): the sub-cycle count
    # ceil(dt / tau_min) (PairSpringSliderDashpot::nSubCycles, tau_min from the fastest
    # particle) and its rounding, the contact resolution, the stiffness (cost only: a
    # state computed at E = 1e7 releases its overlaps' energy at another E)
    ("run+dt=2e-4", {"dt": 2e-4}, {}),
    ("run+CRS=5", {"dt": 5e-5, "collision_resolution_steps": 5}, {}),
    ("run+CRS=4", {"dt": 5e-5, "collision_resolution_steps": 4}, {}),
    ("run+dt=1e-4+CRS=4", {"dt": 1e-4, "collision_resolution_steps": 4}, {}),
    ("run+E=3e6", {"dt": 5e-5, "youngs_modulus": 3e6, "wall_youngs_modulus": 3e6}, {}),
    # the paper's stiffness with the run's other levers (issue 25 item 6: its cost first)
    ("run+E=1e8", {"dt": 5e-5, "youngs_modulus": 1e8, "wall_youngs_modulus": 1e8}, {}),
    ("run (again)", {"dt": 5e-5}, {}),
)
# the reference runs' settings since 1.59 s (E = 1e7, CRS 6, dt 5e-5): the base the
# three-velocity runs' levers are judged against (issue 25: within 3 % of these)
RUN_LABEL = "reference+dt=5e-5"
DEV_KEYS = ("max_dev_ref_pct", "max_dev_run_pct")


def state_dir() -> Path:
    """The saved state every setting starts from: ``$DPMVAL_LEVER_STATE`` or the
    package's reference run."""
    path = Path(os.environ.get(STATE_ENV) or reference_root() / REFERENCE_BED)
    if not (path / "state.json").is_file():
        raise ParameterError(STATE_ENV, str(path), "a saved bed state (holds state.json)")
    return path


def edit_fv_solution(case: Path, edits: dict[str, str]) -> None:
    """Apply regex edits to ``system/fvSolution``; each must match (else the template
    changed under the bench and the row would be stock in disguise)."""
    if not edits:
        return
    path = case / "system" / "fvSolution"
    text = path.read_text(encoding="utf-8")
    for pattern, repl in edits.items():
        text, n = re.subn(pattern, repl, text)
        if n == 0:
            raise HarnessError(f"{path}: the lever edit {pattern!r} matched nothing")
    path.write_text(text, encoding="utf-8")


def setting_params(state: dict[str, Any], overrides: dict[str, Any], t0: float,
                   window_s: float) -> dict[str, Any]:
    """The state's parameters with the lever, a window from ``t0``, dense snapshots.

    The gas step is the paper's (the scene's default, 2e-5 s) unless the lever sets it:
    the reference run itself switched to 5e-5 s at 1.59 s on this bench's evidence, and
    stock and every other lever must stay the settings they name whatever the state ran."""
    scene = get_scene("bed")
    over = {**state["parameters"], "dt": scene.spec["dt"].default, **overrides,
            "end_time": round(t0 + window_s, 9),
            "average_start": t0, "write_interval": SAMPLE_S,
            "particle_store_interval": 0.0, "field_average": False}
    return scene.resolve(over, profile="paper")


def run_setting(label: str, overrides: dict[str, Any], edits: dict[str, str], src: Path,
                work: Path, window_s: float) -> dict[str, Any]:
    """One setting from the state: restore, re-render with the lever, edit, run, reduce."""
    scene = get_scene("bed")
    state = json.loads((src / "state.json").read_text(encoding="utf-8"))
    t0 = float(state["restart_time_s"])
    params = setting_params(state, overrides, t0, window_s)
    allow = set(changed_settings(state["parameters"], params))
    case = work / safe_label(label)
    if case.exists():  # timings must be this run's
        shutil.rmtree(case)
    restore_state(src, case, scene, params, allow=allow)
    refresh_case(scene, params, case)
    edit_fv_solution(case, edits)
    row: dict[str, Any] = {"setting": label, "load_avg": os.getloadavg()[0],
                           "edits": "; ".join(f"{p} -> {r}" for p, r in edits.items()),
                           "start_s": t0}
    w0, c0 = time.monotonic(), cpu_children_s()
    try:
        scene.run_case(case, params, np=params["np"], progress=False, resume=True)
    except HarnessError as exc:
        row.update(status="unstable", reasons=str(exc).splitlines()[0],
                   wall_s=time.monotonic() - w0)
        return row
    row.update(wall_s=time.monotonic() - w0, cpu_s=cpu_children_s() - c0)
    row.update(case_row(case, params, t0))
    return row


def case_row(case: Path, params: dict[str, Any], t0: float) -> dict[str, Any]:
    """What a finished setting's case says: window statistics, the log's per-step cost,
    the window's own snapshot series (the restored past is the same for every setting)."""
    result, arrays = get_scene("bed").collect(case, params)
    if result["simulated_s"] < params["end_time"] - 1e-9:
        raise HarnessError(f"{case}: reduced to {result['simulated_s']:g} s only, "
                           f"not {params['end_time']:g} s")
    row: dict[str, Any] = {k: result.get(k) for k in STATS}
    row["particles_lost"] = result.get("particles_lost")
    df = read_solver_log(case / "log.DPMFoam")
    row.update(step_costs(df), steps=len(df), _log=df, _params=params,
               mean_subcycles=float(df["subcycles"].fillna(1).mean())
               if "subcycles" in df else 1.0,
               courant_max=float(df["courant_max"].max()) if "courant_max" in df else None)
    t = np.asarray(arrays["series_time"], float)
    keep = t > t0 + 1e-9
    row["_series"] = {stat: (t[keep], np.asarray(arrays[f"series_{col}"], float)[keep])
                      for stat, col in SNAPSHOT_STATS.items()}
    row["packing"] = packing_tag(case)
    return row


def against_reference(rows: list[dict[str, Any]]) -> None:
    """Each row's deviations from the reference setting's run (dt 2e-5) and from the
    run's own settings since 1.59 s (dt 5e-5) as well as from stock's.

    Stock continues a state computed at E = 1e7 with ten times stiffer contacts: the
    overlaps it inherits hold ten times the elastic energy, released in the first steps
    (measured: E_gran +35 % at 0.5 ms, still +13 % at 5 ms). Against stock an E lever's
    deviation is that switch; against the reference setting (the state's own settings,
    no switch) a lever that keeps E is judged on what it changes itself."""
    for label, tag in ((REFERENCE_LABEL, "ref"), (RUN_LABEL, "run")):
        ref = next((r for r in rows if r["setting"] == label and "_series" in r), None)
        if ref is None:
            continue
        for r in rows:
            if "_series" not in r:
                continue
            stats, base = on_shared_times(r, ref)
            devs = bed_deviations(stats, base)
            r.update({f"{k}_dev_{tag}_pct": d for k, d in devs.items()})
            r[f"max_dev_{tag}_pct"] = max((abs(d) for d in devs.values()), default=math.nan)


def write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    write_rows(path, rows, COLUMNS)


def select(labels: Sequence[str] | None) -> tuple[tuple[str, dict[str, Any], dict[str, str]],
                                                  ...]:
    """The named settings, stock first (every ratio needs it)."""
    if not labels:
        return SETTINGS
    known = {s[0]: s for s in SETTINGS}
    unknown = [x for x in labels if x not in known]
    if unknown:
        raise ParameterError("levers", ",".join(unknown), "names from: " + ", ".join(known))
    return (SETTINGS[0], *(known[x] for x in labels if x != SETTINGS[0][0]))


def bench_bed_state_levers(out_dir: Path, window_s: float = WINDOW_S,
                           levers: Sequence[str] | None = None) -> dict[str, Any]:
    """``dpmval bench bed-state-levers``: levers.csv, levers.png and the best speedup."""
    settings = select(levers)
    src = state_dir()
    out = Path(out_dir) / "bed_state_levers"
    work = out / "cases"
    rows: list[dict[str, Any]] = []
    summary: dict[str, Any] = {}
    t0 = time.monotonic()
    for label, overrides, edits in settings:
        log.info("bed state lever %s", label)
        rows.append(run_setting(label, overrides, edits, src, work, window_s))
        log.info("bed state lever %s: %.1f s wall", label, rows[-1].get("wall_s") or math.nan)
        summary = finish(rows)
        against_reference(rows)
        write_table(out / "levers.csv", rows)
    plot(rows, out / "levers.png")
    summary.update(benchmark="bed-state-levers", state=str(src),
                   start_s=rows[0].get("start_s"), window_s=window_s, sample_s=SAMPLE_S,
                   elapsed_s=time.monotonic() - t0, csv=str(out / "levers.csv"),
                   rows=[{k: r.get(k) for k in (*SUMMARY_KEYS, *DEV_KEYS, "edits")}
                         for r in rows])
    return summary


def reanalyze(out_dir: Path) -> dict[str, Any]:
    """Rebuild levers.csv/png from a finished bench's cases and its timings, no rerun."""
    out = Path(out_dir) / "bed_state_levers"
    raw = read_rows(out / "levers.csv")
    rows = []
    for r in raw:
        row: dict[str, Any] = {k: r[k] for k in ("setting", "edits", "status", "reasons")}
        for k in ("wall_s", "cpu_s", "load_avg", "start_s"):
            row[k] = float(r[k]) if r.get(k) else None
        case = out / "cases" / safe_label(r["setting"])
        if (case / "case.json").is_file() and row["cpu_s"] is not None:
            params = json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]
            row.update(case_row(case, params, float(row["start_s"] or 0.0)))
        rows.append(row)
    summary = finish(rows)
    against_reference(rows)
    write_table(out / "levers.csv", rows)
    plot(rows, out / "levers.png")
    summary.update(rows=[{k: r.get(k) for k in (*SUMMARY_KEYS, *DEV_KEYS)}
                         for r in rows])
    return summary
