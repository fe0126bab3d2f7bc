"""``dpmval bed``: the fluidized bed of paper Sect. 4.2 at one or more inlet velocities.

Writes ``DIR/bed_summary.csv`` (one row per velocity, the paper's Table 4/5 values side by
side when the run is the paper's preset) and, per velocity, ``DIR/<label>/`` with the
time series, maps and figures (see ``docs/bed.md``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from dpmval.commands.run import add_case_options
from dpmval.live.page import hook_from_env
from dpmval.outdir import check_writable
from dpmval.scenes.bed_state import find_state, restart_key, restore_state, state_roots

log = logging.getLogger(__name__)


def _velocities(items: list[str]) -> list[float]:
    out: list[float] = []
    for item in items:
        out += [float(v) for v in item.split(",") if v.strip()]
    return out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bed", help="the fluidized bed (paper Sect. 4.2): Tables 4-5, Figs. 7-9")
    p.add_argument("--profile", default="smoke", choices=("smoke", "quick", "paper"))
    p.add_argument("--u-umf", dest="u_umf", action="append", default=[],
                   metavar="X[,Y...]", help="inlet velocity as a multiple of Umf "
                   "(repeatable or comma list; default: the profile's)")
    p.add_argument("--out", type=Path, default=Path("results/bed"),
                   help="folder for the cases and outputs")
    p.add_argument("--resume", action="store_true",
                   help="continue interrupted runs from their last written time")
    p.add_argument("--collect-only", action="store_true",
                   help="do not run: write the outputs from what the cases reduced so far "
                   "(e.g. of a run still going or interrupted); nothing is cached")
    add_case_options(p)
    from dpmval.executors import add_executor_options
    from dpmval.lock import add_wait_option

    add_executor_options(p)
    add_wait_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.params import parse_assignments
    from dpmval.scenes import get_scene
    from dpmval.scenes.bed_outputs import write_run_outputs, write_summary

    scene = get_scene("bed")
    overrides: dict[str, Any] = parse_assignments(args.assignments)
    if args.np is not None:
        overrides["np"] = args.np
    velocities = _velocities(args.u_umf) or PROFILE_VELOCITIES[args.profile]
    if overrides.get("inlet_velocity") not in (None, "", "none") and len(velocities) > 1:
        from dpmval.errors import ParameterError

        raise ParameterError("--u-umf", ",".join(map(str, velocities)),
                             "a single value when inlet_velocity is set (it overrides it)")
    runs = []
    for u in velocities:
        params = scene.resolve({**overrides, "u_over_umf": u}, profile=args.profile)
        runs.append((params, run_label(params)))
    if not args.collect_only:  # --collect-only reads a run that may still be going
        from dpmval.lock import hold_folder

        hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    if getattr(args, "executor", "local") == "slurm" and not args.collect_only:
        # the cluster runs every velocity at once, as one job array (chained with
        # --segments for long runs); results come back through the same cache
        from dpmval.executors import CaseJob, get_executor

        jobs = [CaseJob("bed", params, args.out / label / "case", np=params["np"],
                        force=args.force, timeout=args.timeout, label=label)
                for params, label in runs]
        results = get_executor(args).run(jobs)
    else:
        results = [collect_partial(scene, params, args.out / label / "case")
                   if args.collect_only else
                   run_bed(scene, params, args.out / label / "case", resume=args.resume,
                           force=args.force, timeout=args.timeout, progress=args.progress)
                   for params, label in runs]
    rows = []
    for (_, label), result in zip(runs, results, strict=True):
        rows.append(write_run_outputs(result, args.out / label, label=label,
                                      profile=args.profile))
        shown = {k: v for k, v in result.items() if k not in ("arrays", "parameters")}
        log.info("bed %s: %s", label, json.dumps(shown, default=str))
    path = write_summary(rows, args.out / "bed_summary.csv")
    print(f"wrote {path}")
    return 0


PROFILE_VELOCITIES = {"smoke": [2.0], "quick": [2.0], "paper": [1.25, 1.5, 2.0]}


def run_label(params: dict[str, Any]) -> str:
    from dpmval.scenes.bed import inlet_velocity

    if params["inlet_velocity"] is not None:
        return f"U{inlet_velocity(params):g}"
    return f"u{params['u_over_umf']:g}umf"


def _refresh_case(scene: Any, params: dict[str, Any], case: Path) -> None:
    """Re-render the dictionaries into an existing case without touching its results.

    The initial positions stay as they were: they describe how this run started.
    """
    keep = {Path("constant") / "kinematicCloudPositions"}
    with tempfile.TemporaryDirectory(dir=case.parent) as tmp:
        fresh = scene.render(params, Path(tmp) / "case")
        for src in fresh.rglob("*"):
            rel = src.relative_to(fresh)
            if src.is_file() and not (rel in keep and (case / rel).is_file()):
                dest = case / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dest)
                shutil.copymode(src, dest)


def run_bed(scene: Any, params: dict[str, Any], case: Path, *, resume: bool = False,
            force: bool = False, timeout: float | None = None,
            progress: bool = True) -> dict[str, Any]:
    """Render (or refresh, with ``resume``), look up the cache, run with reduction, store.

    Like :func:`dpmval.execute.execute` but an interrupted case is continued instead of
    rendered afresh; a finished run is stored in the result cache under the case's key.
    """
    from dpmval.cache import ResultCache, case_key
    from dpmval.errors import ParameterError
    from dpmval.foam.env import find_foam
    from dpmval.foam.runner import processor_dirs

    cache = ResultCache()
    foam = find_foam()
    np_ranks = params["np"]
    if resume and not case.exists():
        # a fresh machine: continue from a committed state of this run, if there is one
        found, misses = find_state(state_roots(), params)
        if found is not None:
            t = restore_state(found, case, scene, params)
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
        _refresh_case(scene, params, case)
    extra = f"{scene.name}:{scene.result_version}:np={np_ranks}{extra_key}"
    if not existing:
        # render beside the case first: a cache hit must not wipe a finished case
        case.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=case.parent, prefix=".render-") as tmp:
            fresh = scene.render(params, Path(tmp) / "case")
            key = case_key(fresh, foam.build, extra=extra)
            hit = None if force else cache.get(key)
            if hit is not None:
                log.info("bed: cached result %s (case %s left as it is)", key[:12], case)
                return hit
            if case.exists():
                shutil.rmtree(case)
            fresh.rename(case)
    key = case_key(case, foam.build, extra=extra)
    if existing and not force:
        hit = cache.get(key)
        if hit is not None:
            log.info("bed: cached result %s", key[:12])
            return hit
    wall_file = case / "reduced" / "wall_s.json"
    previous = (json.loads(wall_file.read_text())["wall_s"]
                if existing and wall_file.is_file() else 0.0)
    t0 = time.monotonic()
    wall_file.parent.mkdir(parents=True, exist_ok=True)
    # while it runs, a saved state (dpmval bed-state save) adds the time since this start
    write_json_atomic(wall_file, {"wall_s": previous, "running_since": time.time()})
    try:
        scene.run_case(case, params, np=np_ranks, timeout=timeout, progress=progress,
                       resume=existing, on_poll=hook_from_env(case, params))
    finally:  # an interrupted run's cost still counts when it is resumed
        wall_total = previous + time.monotonic() - t0
        wall_file.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(wall_file, {"wall_s": wall_total})
    result, arrays = scene.collect(case, params)
    result = dict(result)
    result.update(key=key, wall_s=wall_total, scene=scene.name, np=np_ranks,
                  backend="openfoam", openfoam=foam.version, parameters=params,
                  case_dir=str(case.resolve()))
    cache.put(key, result, arrays)
    result["cached"] = False
    result["arrays"] = arrays
    return result


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write a small JSON file whole or not at all (a full disk leaves the old one)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(data))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def collect_partial(scene: Any, params: dict[str, Any], case: Path) -> dict[str, Any]:
    """The result of a case as far as it got, from its reduced store (no run, no cache)."""
    from dpmval.errors import HarnessError

    if not (case / "reduced" / "series.csv").is_file():
        raise HarnessError(f"{case}: nothing reduced yet (no reduced/series.csv)")
    wall_file = case / "reduced" / "wall_s.json"
    result, arrays = scene.collect(case, params)
    result = dict(result)
    wall = json.loads(wall_file.read_text())["wall_s"] if wall_file.is_file() else None
    result.update(wall_s=wall, scene=scene.name, np=params["np"], parameters=params,
                  case_dir=str(case.resolve()), partial=True, cached=False, arrays=arrays)
    return result
