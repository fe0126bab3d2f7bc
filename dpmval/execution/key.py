"""The cache key of a rendered case: one recipe for every way a case is run.

A local run (:func:`dpmval.execution.case.execute`), a SLURM submission
(:mod:`dpmval.execution.slurm`, which keys cases before queueing them) and a batch task on
the node (:mod:`dpmval.execution.node`) must agree on the key, or a result computed on
one would be a miss on the other. The storage and the file hashing are
:mod:`dpmval.cache`'s; what produced the result and which scene version read it are
added here, because finding them needs the OpenFOAM installation and the reference DEM.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dpmval.cache import case_key
from dpmval.execution.refdem import source_digest
from dpmval.foam.env import find_foam


def producer_id(backend: str) -> str:
    """What produced a result: the OpenFOAM build, or for the reference DEM a digest of
    its own source (a change to its contact model invalidates what it computed; the
    digest parses those sources, safe in a sweep's threads by :mod:`dpmval.ast_guard`)."""
    if backend == "openfoam":
        return find_foam().build
    return f"backend={backend}:{source_digest()}"


def rendered_key(case_dir: Path | str, scene: Any, np: int, backend: str = "openfoam",
                 suffix: str = "") -> str:
    """The key of ``scene``'s case in ``case_dir`` right after rendering it: its files,
    the producer, the scene's name and ``result_version``, the rank count, and
    ``suffix`` for what the files do not say (a bed resumed from an approximate restart,
    :func:`dpmval.scenes.bed_state.restart_key`)."""
    return case_key(case_dir, producer_id(backend),
                    extra=f"{scene.name}:{scene.result_version}:np={np}{suffix}")
