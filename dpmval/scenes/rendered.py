"""Rendered case files kept by content hash: a case rendered before is written again
without Jinja.

Rendering a template folder is a pure function of its files, the shared includes, the
context and the renderer (Jinja's version, :mod:`dpmval.scenes.templating`'s options and
:mod:`dpmval.scenes.base`'s filter and file layout), so :func:`render_key` hashes all of
them; importing Jinja and loading a scene's compiled templates is ~28 ms of CPU of a
one-impact run's ~0.36 s (measured 21 Dec 2026), paid again by every rerun of the same
impact and every case of a suite run before. A context that is not plain data (None,
bool, int, float, str, and lists, tuples and str-keyed dicts of them; a numpy value or
any other object, whose repr need not say all it holds) has no key: it is rendered.

The entries are :mod:`dpmval.kept`'s (kind ``rendered``): files are written into a case
only from bytes that verify, an entry that does not verify is removed with a warning (the
case is then rendered), and ``dpmval cache prune`` trims them by last use.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dpmval import kept
from dpmval.kept import plain

#: where these entries live in the cache (:mod:`dpmval.kept`)
KIND = "rendered"


def render_key(sources: Iterable[Path], root: Path, renderer: str,
               context: Mapping[str, Any]) -> str | None:
    """The key of rendering ``sources`` (files below ``root``) with ``context`` by
    ``renderer`` (None: the context is not plain data)."""
    text = plain(dict(context))
    if text is None:
        return None
    h = hashlib.sha256(f"rendered 1\0{renderer}\0{text}\0".encode())
    for src in sources:
        blob = src.read_bytes()
        h.update(f"{src.relative_to(root).as_posix()}\0{os.access(src, os.X_OK)}\0"
                 f"{len(blob)}\0".encode() + blob)
    return h.hexdigest()


def entry_path(key: str) -> Path:
    return kept.entry_path(KIND, key)


def restore(key: str) -> dict[str, bytes] | None:
    """The kept files of ``key`` (relative name -> bytes), all verified; None: a miss."""
    return kept.restore(KIND, key)


def keep(key: str, case_dir: Path, names: Iterable[str]) -> None:
    """Keep the files ``names`` (relative to ``case_dir``) just rendered under ``key``
    (an entry there stays; a cache that cannot be written keeps nothing)."""
    if kept.entry_path(KIND, key).exists():
        return
    try:
        blobs = {name: (case_dir / name).read_bytes() for name in names}
    except OSError:
        return
    kept.keep(KIND, key, blobs)
