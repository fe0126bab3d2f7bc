"""The fluidized bed of paper Sect. 4.2 at one or more inlet velocities (``dpmval bed``).

:func:`plan` resolves each velocity's parameters (refusing bad ones before anything is
written); :func:`run_velocities` runs them - on a cluster all at once as one job array,
here one after the other through :func:`run_bed`, which continues an interrupted case
(``resume``) instead of rendering it afresh - or, with ``collect_only``, reads what the
cases reduced so far. It writes ``DIR/bed_summary.csv`` (one row per velocity, the paper's
Table 4/5 values side by side when the run is the paper's preset) and, per velocity,
``DIR/<label>/`` with the time series, maps and figures (see ``docs/bed.md``).
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import tempfile
import time
from collections.abc import Collection
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.errors import HarnessError, ParameterError
from dpmval.execution import CaseJob
from dpmval.execution.case import live_monitor
from dpmval.execution.key import rendered_key
from dpmval.execution.result import collect_and_store
from dpmval.foam.runner import processor_dirs
from dpmval.outdir import write_atomic
from dpmval.scenes.bed.outputs import write_run_outputs, write_summary
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.restore import choose_state, refresh_case, restore_state
from dpmval.scenes.bed.save import restart_time
from dpmval.scenes.bed.scene import BedScene, run_label
from dpmval.scenes.bed.state import (
    record_change,
    restart_key,
    spent_wall_s,
    state_roots,
    switched_settings,
)

log = logging.getLogger(__name__)

PROFILE_VELOCITIES = {"smoke": [2.0], "quick": [2.0], "paper": [1.25, 1.5, 2.0]}


def plan(profile: str, velocities: list[float] | None = None,
         overrides: dict[str, Any] | None = None, np: int | None = None
         ) -> list[tuple[dict[str, Any], str]]:
    """Each velocity's resolved parameters and label (``velocities`` in multiples of Umf,
    default the profile's)."""
    scene = BedScene()
    overrides = dict(overrides or {})
    if np is not None:
        overrides["np"] = np
    velocities = velocities or PROFILE_VELOCITIES[profile]
    if overrides.get("inlet_velocity") not in (None, "", "none") and len(velocities) > 1:
        raise ParameterError("--u-umf", ",".join(map(str, velocities)),
                             "a single value when inlet_velocity is set (it overrides it)")
    runs = []
    for u in velocities:
        params = scene.resolve({**overrides, "u_over_umf": u}, profile=profile)
        runs.append((params, run_label(params)))
    return runs


def run_velocities(runs: list[tuple[dict[str, Any], str]], out: Path, *, profile: str,
                   resume: bool = False, collect_only: bool = False, force: bool = False,
                   timeout: float | None = None, progress: bool = True,
                   executor: Any = None, switch: Collection[str] = (),
                   backend: str = "openfoam", state: Path | None = None) -> Path:
    """Run (or, ``collect_only``, read) every planned velocity into ``out/<label>/case``,
    write each one's outputs and the summary table; returns the table's path.
    ``backend``: ``openfoam`` (DPMFoam) or ``refdem`` (the reference CFD-DEM, locally),
    whose runs are labelled ``<label>-refdem``: beside DPMFoam's in one output folder it
    must not take over its case folder or its row of the summary (rows are kept by label).
    """
    scene = BedScene()
    if backend != "openfoam":
        runs = [(params, f"{label}-{backend}") for params, label in runs]
    if executor is not None and executor.name != "local" and not collect_only \
            and backend == "openfoam":
        # the cluster runs every velocity at once, as one job array (chained with
        # --segments for long runs); results come back through the same cache
        jobs = [CaseJob("bed", params, out / label / "case", np=params["np"],
                        force=force, timeout=timeout, label=label)
                for params, label in runs]
        results = executor.run(jobs)
    else:
        results = [collect_partial(scene, params, out / label / "case")
                   if collect_only else
                   run_bed(scene, params, out / label / "case", resume=resume,
                           force=force, timeout=timeout, progress=progress, switch=switch,
                           backend=backend, state=state)
                   for params, label in runs]
    rows = []
    for (_, label), result in zip(runs, results, strict=True):
        rows.append(write_run_outputs(result, out / label, label=label, profile=profile))
        shown = {k: v for k, v in result.items() if k not in ("arrays", "parameters")}
        log.info("bed %s: %s", label, json.dumps(shown, default=str))
    return write_summary(rows, out / "bed_summary.csv")


def run_bed(scene: Any, params: dict[str, Any], case: Path, *, resume: bool = False,
            force: bool = False, timeout: float | None = None,
            progress: bool = True, switch: Collection[str] = (),
            backend: str = "openfoam", state: Path | None = None) -> dict[str, Any]:
    """Render (or refresh, with ``resume``), look up the cache, run with reduction, store.

    Like the executors' one case (``dpmval.execution.execute``) but an interrupted case is
    continued instead of rendered afresh (from its own folder, or on a fresh machine from a
    committed state, :mod:`dpmval.scenes.bed.state`); its wall time adds up over the
    interrupted segments; a finished run is stored in the result cache under the case's
    key. A resumed run must keep its dynamics settings, but for those named in ``switch``
    (e.g. a faster gas step a lever bench cleared): they change from the restart time on,
    recorded in the case's ``reduced/settings_changes.json``. A saved state that does not
    verify is refused before anything is rendered; ``state`` names the one to restore
    instead of the newest that matches.
    """
    cache = ResultCache()
    np_ranks = params["np"]
    if state is not None and (not resume or case.exists()):
        raise ParameterError("--state", str(state), f"used with --resume when the case folder "
                             f"does not exist yet ({case} exists: it resumes from itself)"
                             if resume else "used with --resume")
    if resume and not case.exists():
        # a fresh machine: continue from a committed state of this run, if there is one
        found, misses = choose_state(state_roots(), params, allow=switch, explicit=state,
                                     backend=backend)
        if found is not None:
            saved = json.loads((found / "state.json").read_text(encoding="utf-8"))["parameters"]
            changed = switched_settings(saved, params, switch)
            t = restore_state(found, case, scene, params, allow=switch)
            record_change(case, t, changed)
            log.info("bed: resuming from the saved state %s at t = %g s", found, t)
        elif misses:
            log.info("bed: no saved state with these settings (nearest differs in %s)",
                     "; ".join(misses[:4]))
    existing = resume and (case / "case.json").is_file()
    extra_key = restart_key(case) if existing else ""
    if existing:
        procs = processor_dirs(case)
        if procs and len(procs) != np_ranks:
            raise ParameterError("np", np_ranks, f"{len(procs)} to resume {case} (it is "
                                 "decomposed that way); or drop --resume to start afresh")
        before = json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]
        changed = switched_settings(before, params, switch)  # refused before any change
        if changed:
            record_change(case, restart_time(case), changed)
        refresh_case(scene, params, case)
    if not existing:
        # render beside the case first: a cache hit must not wipe a finished case
        case.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=case.parent, prefix=".render-") as tmp:
            fresh = scene.render(params, Path(tmp) / "case")
            key = rendered_key(fresh, scene, np_ranks, backend, suffix=extra_key)
            hit = None if force else cache.get(key)
            if hit is not None:
                log.info("bed: cached result %s (case %s left as it is)", key[:12], case)
                return hit
            if case.exists():
                shutil.rmtree(case)
            fresh.rename(case)
    key = rendered_key(case, scene, np_ranks, backend, suffix=extra_key)
    if existing and not force:
        hit = cache.get(key)
        if hit is not None:
            log.info("bed: cached result %s", key[:12])
            return hit
    wall_file = case / "reduced" / "wall_s.json"
    spent = spent_wall_s(case) if existing else 0.0
    previous = spent if math.isfinite(spent) else 0.0
    t0, started = time.monotonic(), time.time()
    # where this invocation starts (its run restarts from the newest reduced snapshot):
    # the live page and `dpmval watch` take the run's speed from what came after it
    reduced = read_series(case)["time"] if existing else None
    restart = float(reduced[-1]) if reduced is not None and len(reduced) else 0.0
    wall_file.parent.mkdir(parents=True, exist_ok=True)
    # while it runs, a saved state (dpmval bed-state save) adds the time since this start
    write_atomic(wall_file, json.dumps({"wall_s": previous, "running_since": started,
                                        "restart_s": restart}))
    try:
        scene.run_case(case, params, np=np_ranks, timeout=timeout, progress=progress,
                       resume=existing, backend=backend, **live_monitor(scene, case, params))
    finally:  # an interrupted run's cost still counts when it is resumed
        wall_total = previous + time.monotonic() - t0
        wall_file.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(wall_file, json.dumps({"wall_s": wall_total, "restart_s": restart,
                                            "resumed_at": started, "ended_at": time.time()}))
    return collect_and_store(scene, case, params, key=key, wall_s=wall_total, np=np_ranks,
                             backend=backend, predicted=None, cache=cache)


def collect_partial(scene: Any, params: dict[str, Any], case: Path) -> dict[str, Any]:
    """The result of a case as far as it got, from its reduced store (no run, no cache)."""
    if not (case / "reduced" / "series.csv").is_file():
        raise HarnessError(f"{case}: nothing reduced yet (no reduced/series.csv)")
    wall_file = case / "reduced" / "wall_s.json"
    result, arrays = scene.collect(case, params)
    result = dict(result)
    wall = (json.loads(wall_file.read_text(encoding="utf-8"))["wall_s"] if wall_file.is_file()
            else None)
    result.update(wall_s=wall, scene=scene.name, np=params["np"], parameters=params,
                  case_dir=str(case.resolve()), partial=True, cached=False, arrays=arrays)
    return result
