"""Render -> cache lookup -> run -> collect -> store: the one path every scene run takes.

:func:`execute` runs one case in this thread; :func:`run_case` sends it through an
executor (:mod:`dpmval.execution.local`, :mod:`dpmval.execution.slurm`) or, with none,
straight to :func:`execute`.
"""

from __future__ import annotations

import inspect
import logging
import time
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.execution.jobs import CaseJob, Executor
from dpmval.execution.key import rendered_key
from dpmval.execution.result import cached_result, collect_and_store
from dpmval.scenes import get_scene
from dpmval.scenes.base import Scene
from dpmval.scenes.predict import predict
from dpmval.stability import enforce

log = logging.getLogger(__name__)


def execute(
    scene: Scene,
    params: dict[str, Any],
    case_dir: Path | str,
    *,
    np: int = 1,
    force: bool = False,
    cache: ResultCache | None = None,
    timeout: float | None = None,
    progress: bool = True,
    backend: str = "openfoam",
    strict: bool = False,
) -> dict[str, Any]:
    """Run one case of ``scene`` (or return its cached result) and return the result dict.

    The result carries ``key`` (the content hash), ``wall_s`` (solver wall time of the
    run that produced it), ``cached``, ``stored_at`` and ``predicted`` (the pre-run
    stability warnings). Settings predicted unstable or inaccurate are logged before the
    run; with ``strict`` they raise :class:`~dpmval.stability.PredictedUnstable` instead.
    """
    warnings = enforce(predict(scene.name, params), strict=strict, logger=log)
    cache = cache or ResultCache()
    case_dir = Path(case_dir)
    scene.render(params, case_dir)
    key = rendered_key(case_dir, scene, np, backend)
    hit = cached_result(cache, key, force=force, label=scene.name)
    if hit is not None:
        return hit
    t0 = time.monotonic()
    scene.run_case(case_dir, params, np=np, timeout=timeout, progress=progress,
                   backend=backend, **live_monitor(scene, case_dir, params))
    return collect_and_store(scene, case_dir, params, key=key, wall_s=time.monotonic() - t0,
                             np=np, backend=backend, predicted=warnings, cache=cache)


def run_case(executor: Executor | None, scene: Any, params: dict[str, Any],
             case_dir: Path | str, *, np: int = 1, force: bool = False,
             timeout: float | None = None, backend: str = "openfoam", progress: bool = False,
             cache: Any = None, strict: bool = False) -> dict[str, Any]:
    """One case through ``executor``; with None straight through :func:`execute` in this
    thread (``cache`` included).

    ``scene`` is a scene object or a registered name; an executor needs it registered
    (:data:`dpmval.scenes.SCENES`): a SLURM node builds it from its name.
    """
    if isinstance(scene, str):
        scene = get_scene(scene)
    if executor is None:
        return execute(scene, params, case_dir, np=np, force=force, cache=cache,
                       timeout=timeout, progress=progress, backend=backend, strict=strict)
    if strict:  # refuse here, before anything is queued
        enforce(predict(scene.name, params), strict=True)
    return executor.using(cache).run_one(CaseJob(scene.name, params, Path(case_dir), np=np,
                                                 force=force, timeout=timeout,
                                                 backend=backend))


def live_monitor(scene: Any, case_dir: Path, params: dict[str, Any]) -> dict[str, Any]:
    """``on_poll=`` the live page's hook for scenes whose run takes one (the bed's reducer),
    else nothing: the scenes sit below :mod:`dpmval.live` and cannot reach it themselves,
    so whoever runs a case hands it in, and every bed run keeps its ``case/live.html``."""
    if "on_poll" not in inspect.signature(scene.run_case).parameters:
        return {}
    # the live page pulls in the bed's scene, figures and statistics (~0.5 s of imports):
    # only a scene that takes the hook (the bed) pays for it
    from dpmval.live.page import hook_from_env  # heavy: only scenes with a live page

    return {"on_poll": hook_from_env(case_dir, params)}
