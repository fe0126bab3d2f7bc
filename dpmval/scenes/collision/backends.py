"""The impact scene's trace backends besides DPMFoam, by ``--backend`` name.

:class:`~dpmval.scenes.collision.scene.CollisionScene` runs DPMFoam itself. The reference DEM's
adapter (:mod:`dpmval.execution.refdem`) sits above the scenes, in the execution layer,
so the scene cannot import it; the adapter registers its runners here when it is
imported (``dpmval.execution.key`` imports it for its cache key), and the scene looks a
backend up by name. Each runner maps resolved scene parameters to the trace DPMFoam's
run would have written.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dpmval.errors import ParameterError
from dpmval.metrics.trace import CollisionTrace

TraceRunner = Callable[[dict[str, Any], str], CollisionTrace]

#: backend name -> runner(params, backend name)
RUNNERS: dict[str, TraceRunner] = {}


def register(runner: TraceRunner, *names: str) -> None:
    """Make ``runner`` the trace backend called ``names``."""
    for name in names:
        RUNNERS[name] = runner


def get_runner(name: str) -> TraceRunner:
    """The runner registered as ``name`` (a ParameterError names the known ones)."""
    if name not in RUNNERS:
        known = ", ".join(["openfoam", *sorted(RUNNERS)])
        raise ParameterError("backend", name, f"one of {known} (the reference DEM's "
                             "backends register when dpmval.execution.refdem is imported)")
    return RUNNERS[name]
