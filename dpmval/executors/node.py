"""Run an already-rendered case on a compute node with :func:`dpmval.execute.execute`'s rules.

A batch job cannot call ``execute()`` directly: that re-renders the case, which would wipe
the processor folders a chained (resumed) bed run continues from. This module keys the
rendered case exactly as ``execute()`` does (same :func:`~dpmval.cache.case_key` inputs),
returns a cache hit untouched, otherwise runs/resumes the solver, collects, and stores the
result under that key - so a SLURM result is indistinguishable from a local one.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache, case_key
from dpmval.errors import HarnessError, SolverTimeout

log = logging.getLogger(__name__)

# per-run bookkeeping inside the case; "log." files are not part of the case key
SEGMENTS_FILE = "log.dpmval-segments.json"


def read_case_meta(case_dir: Path) -> dict[str, Any]:
    meta_path = Path(case_dir) / "case.json"
    if not meta_path.is_file():
        raise HarnessError(f"{case_dir}: no case.json; render the case first "
                           "(exec-case runs an already-rendered case)")
    return json.loads(meta_path.read_text())


def rendered_key(case_dir: Path, scene_name: str, result_version: str, np: int,
                 backend: str = "openfoam") -> str:
    """The key ``execute()`` would compute for this case right after rendering it."""

    from dpmval.execute import producer_id

    build = producer_id(backend)
    return case_key(case_dir, build, extra=f"{scene_name}:{result_version}:np={np}")


def _has_output(case_dir: Path) -> bool:
    """True when a previous segment wrote a time later than the start."""
    from dpmval.foam.runner import latest_time, read_start_time

    try:
        return latest_time(case_dir) > read_start_time(case_dir)
    except OSError:
        return False


def _default_run_case(scene: Any) -> bool:
    """Segmenting replays blockMesh + DPMFoam itself: only for scenes that run just that."""
    from dpmval.scenes.base import Scene

    return type(scene).run_case is Scene.run_case


def _supports_resume(scene: Any) -> bool:
    """Scenes whose run_case takes ``resume`` restart interrupted runs themselves."""
    import inspect

    return "resume" in inspect.signature(scene.run_case).parameters


def _reached(case_dir: Path) -> float:
    """Latest simulated time of a case, from its solver log (time folders may be reduced)."""
    from dpmval.foam.runner import TIME_RE, latest_time

    last = latest_time(case_dir)
    log_path = case_dir / "log.DPMFoam"
    if log_path.is_file():
        for line in log_path.read_text(errors="replace").splitlines():
            m = TIME_RE.match(line)
            if m:
                last = max(last, float(m.group(1)))
    return last


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _run_segment(case_dir: Path, *, np: int, resume: bool, segment_s: float,
                 timeout: float | None, progress: bool) -> bool:
    """Run DPMFoam for ~``segment_s`` seconds; True when it reached endTime.

    The solver gets ``-opt-switch stopAtWriteNowSignal=10``; when the segment is over it
    receives SIGUSR1 (mpirun forwards it to every rank), writes the current time step and
    exits cleanly, so the next segment resumes from a complete time - a hard kill could
    leave a half-written time folder behind.
    """
    import os
    import signal
    import threading

    from dpmval.foam.runner import (
        latest_time,
        processor_dirs,
        read_end_time,
        run_app,
    )

    if not resume:
        run_app(case_dir, "blockMesh", progress=False, timeout=timeout)
    if np > 1 and not (resume and len(processor_dirs(case_dir)) == np):
        run_app(case_dir, "decomposePar", ["-force"], progress=False, timeout=timeout)
    elif resume:
        log.info("%s: resuming from t=%g", case_dir.name, latest_time(case_dir))
    stopped = threading.Event()

    def stop() -> None:
        stopped.set()
        for child in _children(os.getpid()):
            try:
                cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
            except OSError:
                continue
            if b"DPMFoam" in cmdline:
                os.kill(child, signal.SIGUSR1)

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
    from dpmval.foam.env import find_foam
    from dpmval.foam.runner import run_solver
    from dpmval.scenes import get_scene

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
    state = json.loads(seg_path.read_text()) if seg_path.is_file() and not force else None
    # a resumed case keeps the key of its first segment, whatever the scene did to the
    # case files while running (the cache key is that of the rendered case)
    resume = bool(state) and backend == "openfoam"
    key = state["key"] if resume else rendered_key(case_dir, scene.name,
                                                   scene.result_version, np, backend)
    if not force:
        hit = cache.get(key)
        if hit is not None:
            log.info("%s: cached result %s", case_dir.name, key[:12])
            return hit
    segments: list[dict[str, float]] = state["segments"] if resume else []
    if segment_s:
        seg_path.write_text(json.dumps({"key": key, "segments": segments}) + "\n")
    t0 = time.monotonic()
    finished = True
    if segment_s and backend == "openfoam" and _default_run_case(scene):
        finished = _run_segment(case_dir, np=np, resume=resume and _has_output(case_dir),
                                segment_s=segment_s, timeout=timeout, progress=progress)
    elif _supports_resume(scene):
        limit = min(t for t in (timeout, segment_s) if t) if (timeout or segment_s) else None
        try:
            scene.run_case(case_dir, params, np=np, timeout=limit, progress=progress,
                           backend=backend, resume=resume)
        except SolverTimeout:
            if not segment_s or (timeout is not None and timeout <= segment_s):
                raise
            finished = False
    elif resume and _default_run_case(scene):
        run_solver(case_dir, "DPMFoam", np=np, resume=True, timeout=timeout,
                   progress=progress)
    else:  # no way to resume this scene: run it whole
        scene.run_case(case_dir, params, np=np, timeout=timeout, progress=progress,
                       backend=backend)
    if not finished:
        segments.append({"wall_s": time.monotonic() - t0, "reached": _reached(case_dir)})
        seg_path.write_text(json.dumps({"key": key, "segments": segments}) + "\n")
        log.info("%s: segment over at t=%g; the next job resumes", case_dir.name,
                 segments[-1]["reached"])
        return {"state": "segment", "key": key, "reached": segments[-1]["reached"],
                "segments": len(segments)}
    wall = time.monotonic() - t0 + sum(s["wall_s"] for s in segments)
    result, arrays = scene.collect(case_dir, params, backend=backend)
    foam = find_foam() if backend == "openfoam" else None
    result = dict(result)
    from dpmval.scenes.predict import predict

    result.update(key=key, wall_s=wall, scene=scene.name, np=np, backend=backend,
                  openfoam=foam.version if foam else None, parameters=params,
                  case_dir=str(case_dir),
                  predicted=[w.as_dict() for w in predict(scene.name, params)])
    if segments:
        result["segments"] = len(segments) + 1
    cache.put(key, result, arrays)
    result["cached"] = False
    if arrays:
        result["arrays"] = arrays
    return result
