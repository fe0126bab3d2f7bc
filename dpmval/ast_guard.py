"""One thread at a time through ``ast.parse``: a guard against a CPython 3.11 race.

CPython 3.11 converts a parsed tree to Python objects keeping its recursion depth in
state that every thread shares (python/cpython gh-106905). If the converting thread is
suspended mid-tree (a garbage collection inside it runs Python code, which may hand the
GIL over) and another thread parses meanwhile, the first one ends with "SystemError: AST
constructor recursion depth mismatch". dpmval runs the cases of a sweep in threads, and
more than dpmval's own code parses there: numpy reads every ``.npz`` header with
``ast.literal_eval`` (a cached collision trace), numba parses a function's source while
compiling it, and a refdem cache key parses the reference DEM's sources
(:mod:`dpmval.refdem.sources`). Seen twice in the oblique smoke test's refdem cases,
20 Dec 2026: in a clean-clone ``make test``, then in CI after a lock around dpmval's own
parsing alone.

So :func:`install` replaces ``ast.parse`` (which ``ast.literal_eval`` and those
libraries call through the module) by the same function under one re-entrant lock (a
collection inside a parse may itself parse, on the same thread). Every module that
starts threads installs it at import (the local executor, the Ergun suites' pools, the
bed's reducer thread). Parsing is a small part of any case (a trace header, a few dozen
source files per key), so serialising it costs nothing measurable; it is installed on
every interpreter rather than on the releases known to race.
"""

from __future__ import annotations

import ast
import functools
import threading
from typing import Any

#: ``ast.parse`` as the standard library defines it
UNGUARDED = ast.parse
_LOCK = threading.RLock()


@functools.wraps(UNGUARDED)
def guarded_parse(*args: Any, **kwargs: Any) -> Any:
    """``ast.parse``, one thread at a time."""
    with _LOCK:
        return UNGUARDED(*args, **kwargs)


def install() -> None:
    """Route ``ast.parse`` through :func:`guarded_parse` (idempotent)."""
    ast.parse = guarded_parse
