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
from typing import Any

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
