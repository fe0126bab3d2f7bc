"""dpmval.ast_guard: concurrent parsing in a sweep's threads (CPython gh-106905).

The race needs a thread switch in the middle of building a parsed tree. A garbage
collection callback that yields the GIL (``time.sleep(0)``) at every collection, with a
low collection threshold, makes that switch happen in every parse, so the unguarded
failure is reproduced on demand (10 of 10 runs at these sizes on the 3.11 interpreter, in
0.5 s beside a running bed case), not left to luck.
"""

from __future__ import annotations

import ast
import gc
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dpmval import ast_guard

SOURCE = Path(ast.__file__).read_text(encoding="utf-8")


@contextmanager
def switching_inside_collections() -> Iterator[None]:
    """Every garbage collection hands the GIL to another thread."""
    def yield_gil(phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            time.sleep(0)

    old = gc.get_threshold()
    gc.callbacks.append(yield_gil)
    gc.set_threshold(1000)
    try:
        yield
    finally:
        gc.callbacks.remove(yield_gil)
        gc.set_threshold(*old)


def parse_in_threads(works: list[Callable[[], object]], repeats: int = 3
                     ) -> list[BaseException]:
    """Run each of ``works`` ``repeats`` times on a thread of its own, each thread at its
    own stack depth (the mismatch compares depths); the exceptions raised."""
    errors: list[BaseException] = []

    def at_depth(depth: int, work: Callable[[], object]) -> None:
        if depth:
            at_depth(depth - 1, work)
            return
        for _ in range(repeats):
            try:
                work()
            except Exception as exc:  # noqa: BLE001 - what a worker thread would raise
                errors.append(exc)

    threads = [threading.Thread(target=at_depth, args=(3 * i, w)) for i, w in enumerate(works)]
    with switching_inside_collections():
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    return errors


@pytest.mark.skipif(sys.version_info >= (3, 12), reason="the race is CPython 3.11's")
def test_the_race_is_real_without_the_guard() -> None:
    """The standard library's parse, from 4 threads with forced switches: the error the
    clean-clone make test met (the guard below has something to prevent)."""
    errors = parse_in_threads([lambda: ast_guard.UNGUARDED(SOURCE)] * 4)
    assert errors and all("recursion depth mismatch" in str(e) for e in errors)


def test_guarded_parse_survives_the_race() -> None:
    errors = parse_in_threads([lambda: ast_guard.guarded_parse(SOURCE)] * 4)
    assert errors == []


def test_the_executor_installs_it_for_every_parser(tmp_path: Path) -> None:
    """Once the local executor is imported, ``ast.parse`` is the guarded one, so what
    parses through the module is covered too: numpy's .npz header reader
    (``ast.literal_eval``) and the reference DEM's cache key, side by side in threads,
    the mix of the failing oblique sweep."""
    import dpmval.execution.local  # noqa: F401 - installs the guard at import
    from dpmval.execution.key import producer_id

    assert ast.parse is ast_guard.guarded_parse
    npz = tmp_path / "trace.npz"
    np.savez_compressed(npz, x=np.arange(10.0))
    expected = producer_id("refdem")
    keys: list[str] = []

    def load() -> None:
        with np.load(npz) as z:
            assert z["x"][-1] == 9.0

    def key() -> None:
        keys.append(producer_id("refdem"))

    errors = parse_in_threads([load, key, load, key])
    assert errors == []
    assert keys == [expected] * 6
