"""Render -> cache lookup -> run -> collect -> store: the one path every scene run takes."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache, case_key
from dpmval.foam.env import find_foam
from dpmval.scenes.base import Scene

log = logging.getLogger(__name__)


def producer_id(backend: str) -> str:
    """What produced a result, for its cache key: the OpenFOAM build, or for the
    reference DEM a digest of its own source."""
    if backend == "openfoam":
        return find_foam().build
    from dpmval.execution.refdem import source_digest

    return f"backend={backend}:{source_digest()}"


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
    from dpmval.scenes.predict import predict
    from dpmval.stability import enforce

    warnings = enforce(predict(scene.name, params), strict=strict, logger=log)
    cache = cache or ResultCache()
    case_dir = Path(case_dir)
    foam = find_foam() if backend == "openfoam" else None
    scene.render(params, case_dir)
    build = producer_id(backend)
    key = case_key(case_dir, build, extra=f"{scene.name}:{scene.result_version}:np={np}")
    if not force:
        hit = cache.get(key)
        if hit is not None:
            log.info("%s: cached result %s", scene.name, key[:12])
            return hit
    t0 = time.monotonic()
    scene.run_case(case_dir, params, np=np, timeout=timeout, progress=progress,
                   backend=backend)
    wall = time.monotonic() - t0
    result, arrays = scene.collect(case_dir, params, backend=backend)
    result = dict(result)
    result.update(key=key, wall_s=wall, scene=scene.name, np=np, backend=backend,
                  openfoam=foam.version if foam else None, parameters=params,
                  case_dir=str(case_dir.resolve()),
                  predicted=[w.as_dict() for w in warnings])
    cache.put(key, result, arrays)
    result["cached"] = False
    if arrays:
        result["arrays"] = arrays
    return result
