"""Bytes kept by content hash beside the result cache: what a pure function of known
inputs produced once, handed back from its verified copy instead of produced again.

Two kinds keep their output here: rendered case files (``rendered/``,
:mod:`dpmval.scenes.rendered`: Jinja's output for a template folder and a context) and
drawn figures (``figures/``, :func:`dpmval.plotting.kept_figures`: matplotlib's PNGs of
the data they plot). The caller's key must cover everything its function reads; this
module only stores and verifies. An entry ``<cache>/<kind>/<key[:2]>/<key>/`` holds the
files under ``files/`` and a manifest (size and SHA-256 of each, :mod:`dpmval.manifest`),
written to a temporary folder and renamed into place whole, so a reader sees a whole
entry or none. Bytes are handed back only when every listed file verifies; an entry that
does not is removed with a warning and the caller produces its bytes again (a miss). A
read marks its entry used (the manifest's mtime): ``dpmval cache prune`` trims these by
last use with the results (:data:`dpmval.cache.KEPT`); an entry pruned while it is read
is a plain miss.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dpmval.cache import default_cache_dir, remove_entry, touch_used
from dpmval.manifest import MANIFEST, entry_of, read_manifest, read_verified

log = logging.getLogger(__name__)

#: each kind's words for the warning when an entry does not verify: (entry, then)
WORDS = {"rendered": ("rendered-files", "the case is rendered"),
         "figures": ("kept-figures", "the figures are drawn")}


def plain(value: Any) -> str | None:
    """An exact text of ``value`` if it is plain data (None, bool, int, float, str, and
    lists, tuples and str-keyed dicts of them), else None: a numpy value or any other
    object, whose repr need not say all it holds, has none (a key of it would not be a
    key of what it holds)."""
    kind = type(value)
    if value is None or kind in (bool, int, float, str):
        return repr(value)
    if kind in (list, tuple):
        parts = [plain(v) for v in value]
        if any(p is None for p in parts):
            return None
        body = ",".join(p or "" for p in parts)
        return f"[{body}]" if kind is list else f"({body},)"
    if kind is dict:
        if not all(type(k) is str for k in value):
            return None
        items = [(repr(k), plain(v)) for k, v in sorted(value.items())]
        if any(v is None for _, v in items):
            return None
        return "{" + ",".join(f"{k}:{v}" for k, v in items) + "}"
    return None


def entry_path(kind: str, key: str) -> Path:
    """Where the entry of ``key`` of ``kind`` lives (whether or not it exists)."""
    return default_cache_dir() / kind / key[:2] / key


def restore(kind: str, key: str) -> dict[str, bytes] | None:
    """The kept files of ``key`` (relative name -> bytes), all verified; None: a miss."""
    entry = entry_path(kind, key)
    try:
        listed = read_manifest(entry / MANIFEST)
    except ValueError:
        if entry.exists():  # a writer never leaves one without its manifest
            _drop(kind, entry, "its manifest is missing or unreadable")
        return None
    blobs, problem = read_verified(entry / "files", listed)
    if blobs is None:
        _drop(kind, entry, problem)
        return None
    touch_used(entry)
    return blobs


def keep(kind: str, key: str, blobs: Mapping[str, bytes]) -> None:
    """Keep ``blobs`` (relative name -> bytes) under ``key`` (an entry there stays; a
    cache that cannot be written keeps nothing)."""
    entry = entry_path(kind, key)
    if entry.exists() or not blobs:  # an entry lists at least one file (verify_kept)
        return
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key[:12]}-", dir=entry.parent))
    except OSError:
        return
    try:
        listed = {}
        for name, blob in blobs.items():
            dest = tmp / "files" / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(blob)
            listed[name] = entry_of(blob)
        (tmp / MANIFEST).write_text(json.dumps({"files": listed}, indent=1) + "\n",
                                    encoding="utf-8")
        os.rename(tmp, entry)
    except OSError:  # a full cache, or another writer of the same key kept it first
        pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _drop(kind: str, entry: Path, why: str) -> None:
    """Remove a damaged entry; one already gone was pruned (or dropped by another reader)
    while this one read it: a miss, not damage."""
    name, then = WORDS.get(kind, (kind, "they are made again"))
    if remove_entry(entry):
        log.warning("%s entry %s does not verify (%s): removed; %s", name, entry, why, then)
    else:
        log.debug("%s entry %s went while it was read: %s", name, entry, then)
