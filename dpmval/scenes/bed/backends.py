"""The bed scene's backends besides DPMFoam, by ``--backend`` name.

:class:`~dpmval.scenes.bed.scene.BedScene` runs DPMFoam itself. The reference CFD-DEM's
adapter (:mod:`dpmval.execution.refdem_bed`) sits above the scenes, so the scene cannot
import it; the adapter registers its runner here when it is imported (the execution
layer's key module imports it), with the digest of the code its results come from (part
of their cache key: :func:`key_suffix`). A runner takes the rendered case folder and the
resolved parameters and leaves the same reduced store as a DPMFoam run
(``reduced/series.csv``, ``reduced/snap/*.npz``, the pressure probes' tables).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dpmval.errors import ParameterError


@dataclass(frozen=True)
class BedBackend:
    """``run(case_dir, params, resume=, on_poll=, timeout=, progress=)``; ``digest()``
    the SHA-256 of the sources its results are computed with."""

    run: Callable[..., None]
    digest: Callable[[], str]


BACKENDS: dict[str, BedBackend] = {}


def register(name: str, backend: BedBackend) -> None:
    BACKENDS[name] = backend


def get_backend(name: str) -> BedBackend:
    """The backend registered as ``name`` (a ParameterError names the known ones)."""
    if name not in BACKENDS:
        known = ", ".join(["openfoam", *sorted(BACKENDS)])
        raise ParameterError("backend", name, f"one of {known} for the bed (the reference "
                             "CFD-DEM registers when dpmval.execution.refdem_bed is imported)")
    return BACKENDS[name]


def key_suffix(backend: str) -> str:
    """What a bed result's cache key adds for ``backend``: nothing for DPMFoam (its keys
    are unchanged), the runner's source digest otherwise."""
    if backend == "openfoam":
        return ""
    return f":bed-{backend}={get_backend(backend).digest()}"


def names() -> list[str]:
    return ["openfoam", *sorted(BACKENDS)]


def run(name: str, case_dir: Any, params: dict[str, Any], **kw: Any) -> None:
    get_backend(name).run(case_dir, params, **kw)
