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

An entry holds the rendered files and a manifest (size and SHA-256 of each,
:mod:`dpmval.manifest`), written to a temporary folder and renamed into place whole;
files are written into a case only from bytes that verify, and an entry that does not
verify is removed with a warning (the case is then rendered). A read marks its entry used
(the manifest's mtime), so ``dpmval cache prune`` trims these by last use with the
results (:mod:`dpmval.cache`); an entry pruned while it is read is a plain miss.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dpmval.cache import default_cache_dir, remove_entry, touch_used
from dpmval.manifest import MANIFEST, entry_of, read_manifest, read_verified

log = logging.getLogger(__name__)


def plain(value: Any) -> str | None:
    """An exact text of ``value`` if it is plain data (see the module), else None."""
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
    return default_cache_dir() / "rendered" / key[:2] / key


def restore(key: str) -> dict[str, bytes] | None:
    """The kept files of ``key`` (relative name -> bytes), all verified; None: a miss."""
    entry = entry_path(key)
    try:
        listed = read_manifest(entry / MANIFEST)
    except ValueError:
        if entry.exists():  # a writer never leaves one without its manifest
            _drop(entry, "its manifest is missing or unreadable")
        return None
    blobs, problem = read_verified(entry / "files", listed)
    if blobs is None:
        _drop(entry, problem)
        return None
    touch_used(entry)
    return blobs


def keep(key: str, case_dir: Path, names: Iterable[str]) -> None:
    """Keep the files ``names`` (relative to ``case_dir``) just rendered under ``key``
    (an entry there stays; a cache that cannot be written keeps nothing)."""
    entry = entry_path(key)
    if entry.exists():
        return
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key[:12]}-", dir=entry.parent))
    except OSError:
        return
    try:
        listed = {}
        for name in names:
            blob = (case_dir / name).read_bytes()
            dest = tmp / "files" / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(blob)
            listed[name] = entry_of(blob)
        (tmp / MANIFEST).write_text(json.dumps({"files": listed}, indent=1) + "\n",
                                    encoding="utf-8")
        os.rename(tmp, entry)
    except OSError:  # a full cache, or another render of the same key kept it first
        pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _drop(entry: Path, why: str) -> None:
    """Remove a damaged entry; one already gone was pruned (or dropped by another render)
    while this one read it: a miss, not damage."""
    if remove_entry(entry):
        log.warning("rendered-files entry %s does not verify (%s): removed; the case is "
                    "rendered", entry, why)
    else:
        log.debug("rendered-files entry %s went while it was read: rendered", entry)
