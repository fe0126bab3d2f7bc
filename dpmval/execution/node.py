"""Run an already-rendered case on a compute node, by the rules a local run follows.

A batch job cannot call :func:`~dpmval.execution.case.execute` directly: that re-renders
the case, which would wipe the processor folders a chained (resumed) bed run continues
from. This module keys the rendered case as a local run does (:mod:`dpmval.execution.key`),
returns a cache hit untouched, otherwise runs/resumes the solver, collects, and stores the
result under that key (:mod:`dpmval.execution.result`) - so a SLURM result is
indistinguishable from a local one. :func:`run_batch_task` is what ``dpmval exec-case``
runs: the same plus the status file the submitting side watches.
"""

from __future__ import annotations

import inspect
import json
import logging
import os
import signal
import socket
import threading
import time
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.errors import HarnessError, SolverTimeout
from dpmval.execution.case import live_monitor
from dpmval.execution.jobs import dump_json
from dpmval.execution.key import rendered_key
from dpmval.execution.result import cached_result, collect_and_store
from dpmval.foam.runner import (
    TIME_RE,
    latest_time,
    processor_dirs,
    read_end_time,
    read_start_time,
    run_app,
    run_solver,
    signal_app,
)
from dpmval.scenes import get_scene
from dpmval.scenes.base import Scene
from dpmval.scenes.predict import predict

log = logging.getLogger(__name__)

# per-run bookkeeping inside the case; "log." files are not part of the case key
SEGMENTS_FILE = "log.dpmval-segments.json"


def read_case_meta(case_dir: Path) -> dict[str, Any]:
    meta_path = Path(case_dir) / "case.json"
    if not meta_path.is_file():
        raise HarnessError(f"{case_dir}: no case.json; render the case first "
                           "(exec-case runs an already-rendered case)")
    return json.loads(meta_path.read_text(encoding="utf-8"))


def _has_output(case_dir: Path) -> bool:
    """True when a previous segment wrote a time later than the start."""
    try:
        return latest_time(case_dir) > read_start_time(case_dir)
    except OSError:
        return False


def _default_run_case(scene: Any) -> bool:
    """Segmenting replays blockMesh + DPMFoam itself: only for scenes that run just that."""
    return type(scene).run_case is Scene.run_case


def _supports_resume(scene: Any) -> bool:
    """Scenes whose run_case takes ``resume`` restart interrupted runs themselves."""
    return "resume" in inspect.signature(scene.run_case).parameters


def _reached(case_dir: Path) -> float:
    """Latest simulated time of a case, from its solver log (time folders may be reduced)."""
    last = latest_time(case_dir)
    log_path = case_dir / "log.DPMFoam"
    if log_path.is_file():
        for line in log_path.read_text(errors="replace", encoding="utf-8").splitlines():
            m = TIME_RE.match(line)
            if m:
                last = max(last, float(m.group(1)))
    return last


def _run_segment(case_dir: Path, *, np: int, resume: bool, segment_s: float,
                 timeout: float | None, progress: bool) -> bool:
    """Run DPMFoam for ~``segment_s`` seconds; True when it reached endTime.

    The solver gets ``-opt-switch stopAtWriteNowSignal=10``; when the segment is over it
    receives SIGUSR1 (mpirun forwards it to every rank), writes the current time step and
    exits cleanly, so the next segment resumes from a complete time - a hard kill could
    leave a half-written time folder behind.
    """
    if not resume:
        run_app(case_dir, "blockMesh", progress=False, timeout=timeout)
    if np > 1 and not (resume and len(processor_dirs(case_dir)) == np):
        run_app(case_dir, "decomposePar", ["-force"], progress=False, timeout=timeout)
    elif resume:
        log.info("%s: resuming from t=%g", case_dir.name, latest_time(case_dir))
    stopped = threading.Event()

    def stop() -> None:
        stopped.set()
        signal_app("DPMFoam", signal.SIGUSR1)

    timer = threading.Timer(segment_s, stop)
    timer.daemon = True
    timer.start()
    try:
        run_app(case_dir, "DPMFoam", ["-opt-switch", "stopAtWriteNowSignal=10"], np=np,
                timeout=timeout, progress=progress)
    finally:
        timer.cancel()
    end = read_end_time(case_dir)
    reached = latest_time(case_dir)
    return not stopped.is_set() or (end is not None and reached >= end - 1e-12 * max(end, 1))


def execute_rendered(case_dir: Path | str, *, np: int | None = None,
                     cache: ResultCache | None = None, force: bool = False,
                     timeout: float | None = None, segment_s: float | None = None,
                     backend: str = "openfoam", progress: bool = False) -> dict[str, Any]:
    """Run (or resume) the rendered case; returns the result, or ``{"state": "segment"}``.

    ``segment_s`` bounds this call's solver time: when it expires the solver is stopped,
    the case keeps its last written time, and a later call resumes from there (the
    controlDict starts from ``latestTime``). Only the call that reaches the end collects
    and stores the result.
    """
    case_dir = Path(case_dir).resolve()
    cache = cache or ResultCache()
    meta = read_case_meta(case_dir)
    scene = get_scene(meta["scene"])
    params = meta["parameters"]
    if meta.get("result_version", scene.result_version) != scene.result_version:
        raise HarnessError(f"{case_dir} was rendered for {scene.name} result_version "
                           f"{meta.get('result_version')}, this dpmval has "
                           f"{scene.result_version}; render it again")
    np = int(np if np is not None else params.get("np", 1))
    seg_path = case_dir / SEGMENTS_FILE
    state: dict[str, Any] = (json.loads(seg_path.read_text(encoding="utf-8"))
                             if seg_path.is_file() and not force else {})
    # a resumed case keeps the key of its first segment, whatever the scene did to the
    # case files while running (the cache key is that of the rendered case)
    resume = bool(state) and backend == "openfoam"
    key = state["key"] if resume else rendered_key(case_dir, scene, np, backend)
    hit = cached_result(cache, key, force=force, label=case_dir.name)
    if hit is not None:
        return hit
    segments: list[dict[str, float]] = state["segments"] if resume else []
    if segment_s:
        seg_path.write_text(json.dumps({"key": key, "segments": segments}) + "\n", encoding="utf-8")
    t0 = time.monotonic()
    finished = True
    if segment_s and backend == "openfoam" and _default_run_case(scene):
        finished = _run_segment(case_dir, np=np, resume=resume and _has_output(case_dir),
                                segment_s=segment_s, timeout=timeout, progress=progress)
    elif _supports_resume(scene):
        limit = min(t for t in (timeout, segment_s) if t) if (timeout or segment_s) else None
        try:
            scene.run_case(case_dir, params, np=np, timeout=limit, progress=progress,
                           backend=backend, resume=resume,
                           **live_monitor(scene, case_dir, params))
        except SolverTimeout:
            if not segment_s or (timeout is not None and timeout <= segment_s):
                raise
            finished = False
    elif resume and _default_run_case(scene):
        run_solver(case_dir, "DPMFoam", np=np, resume=True, timeout=timeout,
                   progress=progress)
    else:  # no way to resume this scene: run it whole
        scene.run_case(case_dir, params, np=np, timeout=timeout, progress=progress,
                       backend=backend, **live_monitor(scene, case_dir, params))
    if not finished:
        segments.append({"wall_s": time.monotonic() - t0, "reached": _reached(case_dir)})
        seg_path.write_text(json.dumps({"key": key, "segments": segments}) + "\n", encoding="utf-8")
        log.info("%s: segment over at t=%g; the next job resumes", case_dir.name,
                 segments[-1]["reached"])
        return {"state": "segment", "key": key, "reached": segments[-1]["reached"],
                "segments": len(segments)}
    wall = time.monotonic() - t0 + sum(s["wall_s"] for s in segments)
    return collect_and_store(scene, case_dir, params, key=key, wall_s=wall, np=np,
                             backend=backend, predicted=predict(scene.name, params),
                             cache=cache,
                             extra={"segments": len(segments) + 1} if segments else None)


def _status(path: Path | None, **data: Any) -> None:
    """Keep the task's status file: its state, and where and as which SLURM task it runs."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    data.update(host=socket.gethostname(), pid=os.getpid(), at=time.time(),
                slurm_job=os.environ.get("SLURM_JOB_ID"),
                slurm_array=os.environ.get("SLURM_ARRAY_JOB_ID"),
                slurm_task=os.environ.get("SLURM_ARRAY_TASK_ID"))
    dump_json(path, data)


def _terminate(signum: int, frame: object) -> None:
    # scancel/time limit: unwind so the runner kills the solver's process group
    raise SystemExit(128 + signum)


def run_batch_task(case_dir: Path, *, status: Path | None = None,
                   cache: ResultCache | None = None, np: int | None = None,
                   force: bool = False, timeout: float | None = None,
                   segment_s: float | None = None, backend: str = "openfoam",
                   progress: bool = False) -> dict[str, Any]:
    """:func:`execute_rendered` as one batch task: SIGTERM (scancel, the time limit)
    unwinds it, and ``status`` says how it is doing (running, then segment, done or
    failed with the error) to the side that submitted it."""
    signal.signal(signal.SIGTERM, _terminate)
    _status(status, state="running", case_dir=str(case_dir))
    t0 = time.monotonic()
    try:
        result = execute_rendered(case_dir, np=np, cache=cache, force=force,
                                  timeout=timeout, segment_s=segment_s, backend=backend,
                                  progress=progress)
    except BaseException as exc:
        # "message" as a local run would raise it: stress classifies failures by it
        _status(status, state="failed", error=f"{type(exc).__name__}: {exc}"[:4000],
                message=(str(exc) or type(exc).__name__)[:4000], case_dir=str(case_dir))
        raise
    if result.get("state") == "segment":
        _status(status, state="segment", reached=result["reached"],
                segments=result["segments"], key=result["key"], case_dir=str(case_dir))
    else:
        _status(status, state="done", key=result["key"], cached=result.get("cached"),
                wall_s=result.get("wall_s"), elapsed_s=time.monotonic() - t0,
                case_dir=str(case_dir))
    return result
