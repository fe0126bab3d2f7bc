"""numba's ``njit`` for the reference DEM, with an on-disk cache keyed by what it compiles.

numba caches each compiled function beside its source file and keys it by that file's
timestamp alone, while it compiles every jitted callee into its caller: a cached
``collide`` (cells.py) would keep an old contact law after an edit to contact.py, and the
integrator an old sub-cycle rule after an edit to :mod:`dpmval.physics`, and a packing
settled with them would be stored under the new sources' key. So the cache lives in a
folder named after the digest of every source the jitted modules run through
(:func:`dpmval.refdem.sources.module_sources`): an edit anywhere there compiles afresh,
unchanged sources reuse the compiled code. Every jitted refdem module imports ``njit``
from here, so the folder is set before the first function is decorated.
"""

from __future__ import annotations

import os
from pathlib import Path

import numba
from numba import njit

from dpmval.refdem.sources import module_sources, sources_digest

#: the modules with jitted functions (their imports are followed from here)
JIT_MODULES = ("dpmval.refdem.integrate", "dpmval.refdem.verify")


def jit_cache_dir() -> Path:
    """``numba-<digest>`` under ``$NUMBA_CACHE_DIR``, else under refdem's ``__pycache__``
    (where numba itself would cache; a read-only install falls back to numba's own
    user-wide folder)."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(root) if root else Path(__file__).resolve().parent / "__pycache__"
    return base / f"numba-{sources_digest(module_sources(*JIT_MODULES))[:16]}"


# numba.config sets its options into globals() at import (reload_config), so they are
# not visible to a type checker
numba.config.CACHE_DIR = str(jit_cache_dir())  # type: ignore[attr-defined]

__all__ = ["jit_cache_dir", "njit"]
