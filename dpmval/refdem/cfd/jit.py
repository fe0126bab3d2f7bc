"""numba's ``njit`` for :mod:`dpmval.refdem.cfd`, cached under a digest of what it compiles.

The same reason as :mod:`dpmval.refdem.jit` (numba keys a cached function by its own
file's timestamp, while it compiles every jitted callee into it): the coupled kernels
call refdem's contact model and cell lists and each other across files, so each
module's kernels are cached in a folder named after the digest of every source that
module runs through (its imports, transitively): an edit to the gas kernels recompiles
those, not the cloud's. The folder is set only while this module's decorator runs (numba
fixes a function's cache path when it is decorated), so refdem's own kernels keep theirs,
and :mod:`dpmval.refdem.jit`, whose source the shipped packing's key covers, is not
touched.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba

from dpmval.refdem import jit as refdem_jit
from dpmval.refdem.sources import module_sources, sources_digest

_DIRS: dict[str, str] = {}


def jit_cache_dir(module: str) -> Path:
    """``numba-cfd-<digest of module's sources>`` under ``$NUMBA_CACHE_DIR``, else under
    this package's ``__pycache__``."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(root) if root else Path(__file__).resolve().parent / "__pycache__"
    return base / f"numba-cfd-{sources_digest(module_sources(module))[:16]}"


def njit(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit`` (``@njit`` or ``@njit(...)``) with the cache folder above."""
    def decorate(func: Callable[..., Any]) -> Any:
        module = func.__module__
        if module not in _DIRS:
            _DIRS[module] = str(jit_cache_dir(module))
        old = numba.config.CACHE_DIR  # type: ignore[attr-defined]
        numba.config.CACHE_DIR = _DIRS[module]  # type: ignore[attr-defined]
        try:
            return numba.njit(**kwargs)(func)
        finally:
            numba.config.CACHE_DIR = old  # type: ignore[attr-defined]

    if len(args) == 1 and callable(args[0]) and not kwargs:
        return decorate(args[0])
    return decorate


__all__ = ["jit_cache_dir", "njit", "refdem_jit"]
