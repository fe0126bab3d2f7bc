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
from dpmval.foam.env import find_foam
from dpmval.refdem.sources import PACKAGE_ROOT, sources_digest

# the reference DEM's source digest by the state of the package's sources it was found
# in (refdem_digest)
_REFDEM_DIGESTS: dict[str, str] = {}


def producer_id(backend: str) -> str:
    """What produced a result: the OpenFOAM build, or for the reference DEM a digest of
    its own source (a change to its contact model invalidates what it computed)."""
    if backend == "openfoam":
        return find_foam().build
    return f"backend={backend}:{refdem_digest()}"


def package_fingerprint(root: Path = PACKAGE_ROOT) -> str:
    """SHA-256 of every ``.py`` file's path and content below ``root``: everything the
    reference DEM's digest is found from (which files exist, what they import, what
    they hold)."""
    return sources_digest(root.rglob("*.py"), root)


def refdem_digest() -> str:
    """:func:`~dpmval.execution.refdem.source_digest`, found once per state of the sources.

    Finding it parses the two dozen modules the reference DEM runs through (their imports
    decide which files count): 85-130 ms per call (measured 20 Dec 2026, one core beside
    the reference run), paid by each of the 576 refdem impacts of the quick oblique sweep.
    Reading and hashing all 136 source files takes 9 ms and decides the answer completely,
    so the parse runs again only when a file changed (and is safe in a sweep's threads by
    :mod:`dpmval.ast_guard`)."""
    # the adapter imports numba (~1-2 s): only a refdem result's key needs it, and
    # importing it registers the refdem backends the run then looks up
    from dpmval.execution import refdem_bed  # noqa: F401 - registers the bed's refdem backend
    from dpmval.execution.refdem import source_digest  # heavy (numba): refdem keys only

    fingerprint = package_fingerprint()
    digest = _REFDEM_DIGESTS.get(fingerprint)
    if digest is None:
        digest = _REFDEM_DIGESTS[fingerprint] = source_digest()
    return digest


def rendered_key(case_dir: Path | str, scene: Any, np: int, backend: str = "openfoam",
                 suffix: str = "") -> str:
    """The key of ``scene``'s case in ``case_dir`` right after rendering it: its files,
    the producer, the scene's name and ``result_version``, the rank count, and
    ``suffix`` for what the files do not say (a bed resumed from an approximate restart,
    :func:`dpmval.scenes.bed.state.restart_key`); a scene whose backends differ in more
    than the reference DEM's core (the bed's CFD-DEM) adds their digest (``key_suffix``)."""
    # the producer first: for a reference-code backend it imports the adapters, which
    # register the backends the scene's key_suffix looks up
    producer = producer_id(backend)
    if hasattr(scene, "key_suffix"):
        suffix += scene.key_suffix(backend)
    return case_key(case_dir, producer,
                    extra=f"{scene.name}:{scene.result_version}:np={np}{suffix}")
