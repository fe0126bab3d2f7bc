"""dpmval: validate OpenFOAM's CFD-DEM solver DPMFoam against Fernandes et al. (2018).

The library's entry points, importable from here::

    from dpmval import get_scene, run_case        # any scene, one case (cached)
    from dpmval import run_collisions, run_ergun, run_oblique   # the validation suites
    from dpmval import build_report, main         # the report; the CLI in-process

Each name is imported from its module when first used (PEP 562): ``import dpmval``
itself stays cheap and imports no layer of the package (the CLI's ``--version``, the
report's repository paths and a cluster node's start read only ``__version__`` and
``__file__``).
"""

from __future__ import annotations

import importlib
import os
from typing import Any

# One BLAS thread unless the caller asks for more, set before anything imports numpy: the
# package's linear algebra is small (the reference CFD-DEM's banded pressure solves on
# 5 400 cells), and on cores shared with the solver runs OpenBLAS's idle threads spin:
# measured on the paper bed, refdem's gas step took 1.04 s of CPU per step with them and
# 0.05 s without (docs/refdem-cfd.md). Not OMP_NUM_THREADS: every child inherits it and
# GNU nproc honours it (tools/slurm-single-node then gave the SLURM node 1 CPU, and a
# 2-rank job waited for ever)
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"

# public name -> the module that defines it
_HOMES = {
    "build_report": "dpmval.report.build",
    "get_scene": "dpmval.scenes",
    "main": "dpmval.cli",
    "run_case": "dpmval.execution",
    "run_collisions": "dpmval.suites.collisions",
    "run_ergun": "dpmval.suites.ergun",
    "run_oblique": "dpmval.suites.oblique",
}

__all__ = ["__version__", *_HOMES]


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        value = getattr(importlib.import_module(_HOMES[name]), name)
        globals()[name] = value  # once imported, a plain attribute
        return value
    raise AttributeError(f"module 'dpmval' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})
