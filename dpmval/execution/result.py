"""Result assembly: what every stored result carries besides the scene's own metrics.

A result computed on this machine and one computed by a batch task on a cluster node go
into the same cache under the same key, so they must be built the same way; both
:func:`dpmval.execution.case.execute` and :func:`dpmval.execution.node.execute_rendered`
end here, after both looked the key up with :func:`cached_result`.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.foam.env import find_foam
from dpmval.stability import StabilityWarning

log = logging.getLogger(__name__)


def cached_result(cache: ResultCache, key: str, *, force: bool, label: str
                  ) -> dict[str, Any] | None:
    """The stored result under ``key`` (logged with ``label``), or None: a miss, or
    ``force`` (rerun whatever is stored)."""
    if force:
        return None
    hit = cache.get(key)
    if hit is not None:
        log.info("%s: cached result %s", label, key[:12])
    return hit


def collect_and_store(scene: Any, case_dir: Path | str, params: dict[str, Any], *,
                      key: str, wall_s: float, np: int, backend: str,
                      predicted: Iterable[StabilityWarning] | None, cache: ResultCache,
                      extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Collect the finished case's metrics, add the run's provenance, store it under
    ``key`` and return it as a fresh result (``cached`` false, arrays under ``"arrays"``).

    Provenance: ``key``, ``wall_s`` (solver wall time), ``scene``, ``np``, ``backend``,
    ``openfoam`` (version, None for another backend), ``parameters``, ``case_dir``,
    ``predicted`` (the pre-run stability warnings; left out when None: not predicted) and
    whatever ``extra`` adds.
    """
    case_dir = Path(case_dir)
    metrics, arrays = scene.collect(case_dir, params, backend=backend)
    result = dict(metrics)
    result.update(key=key, wall_s=wall_s, scene=scene.name, np=np, backend=backend,
                  openfoam=find_foam().version if backend == "openfoam" else None,
                  parameters=params, case_dir=str(case_dir.resolve()))
    if predicted is not None:
        result["predicted"] = [w.as_dict() for w in predicted]
    result.update(extra or {})
    cache.put(key, result, arrays)
    result["cached"] = False
    if arrays:
        result["arrays"] = arrays
    return result
