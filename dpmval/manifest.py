"""A folder's manifest: the size and SHA-256 of every file it holds.

The project's most expensive data ship as plain files: a long bed run's saved state
(hours of both cores) and the settled packings (minutes each). A damaged copy - a
truncated checkout, a disk error, a half-finished copy, a hand edit - must be told from a
whole one before any byte of it is used, and named: which file, and whether it is
missing, truncated or altered. The manifest is what makes that possible; the result
cache's entries carry the same one (:mod:`dpmval.cache`: ``{"files": {name: {"size",
"sha256"}}}``), so one format and one check serve both.

Names are paths relative to the folder the manifest describes (POSIX separators). A
manifest is written last and atomically: a folder whose writer was killed has none, or
the previous one, and does not verify.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError
from dpmval.outdir import write_atomic

MANIFEST = "manifest.json"
CHUNK = 1 << 20


class CorruptData(HarnessError):
    """Shipped or saved data (a bed state, a settled packing, a reduced store) that does
    not match its manifest, or is damaged where no cut write explains it: never used
    (exit 3). The message names the file and what is wrong with it.

    (Here rather than in :mod:`dpmval.errors`: that module is among the sources the
    settled packings' cache key hashes, and a new exception must not throw them away.)
    """

    def __init__(self, path: object, what: str, hint: str = ""):
        self.path = path
        self.what = what
        self.hint = hint
        super().__init__(f"{path}: {what}" + (f"; {hint}" if hint else ""))


def entry_of(blob: bytes) -> dict[str, Any]:
    """A manifest entry of bytes already read."""
    return {"size": len(blob), "sha256": hashlib.sha256(blob).hexdigest()}


def file_entry(path: Path) -> dict[str, Any]:
    """A manifest entry of a file on disk, read in chunks (a restart archive is MBs)."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(CHUNK), b""):
            h.update(chunk)
            size += len(chunk)
    return {"size": size, "sha256": h.hexdigest()}


def files_under(root: Path, exclude: Iterable[str] = (MANIFEST,)) -> list[str]:
    """Every file below ``root`` as a relative POSIX name, sorted (but ``exclude``)."""
    skip = set(exclude)
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                  if p.is_file() and p.relative_to(root).as_posix() not in skip)


def write_manifest(path: Path, root: Path, names: Iterable[str], **extra: Any
                   ) -> dict[str, dict[str, Any]]:
    """Write ``path`` listing ``names`` (relative to ``root``) as they are on disk now, and
    ``extra`` keys beside ``files``; returns the listing. Each listed file is flushed to
    the disk first, so a manifest never describes bytes that exist only in memory."""
    listed = {}
    for name in sorted(names):
        listed[name] = file_entry(root / name)
        with open(root / name, "rb+") as fh:
            os.fsync(fh.fileno())
    write_atomic(path, json.dumps({**extra, "files": listed}, indent=1) + "\n")
    return listed


def read_manifest(path: Path) -> dict[str, dict[str, Any]]:
    """The ``files`` of a manifest; :class:`ValueError` naming what is wrong with it."""
    try:
        data = json.loads(path.read_bytes())
        files = data["files"]
        if not isinstance(files, dict) or not all(
                isinstance(v, dict) and isinstance(v.get("size"), int)
                and isinstance(v.get("sha256"), str) for v in files.values()):
            raise TypeError("entries without size and sha256")
    except FileNotFoundError:
        raise ValueError("missing (the folder cannot be verified)") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"unreadable ({type(exc).__name__}: {exc})") from None
    return files


def mismatch(actual: dict[str, Any], want: dict[str, Any]) -> str | None:
    """What differs between a file's entry and the manifest's (None: it verifies)."""
    if actual["size"] < want["size"]:
        return f"truncated ({actual['size']} bytes, the manifest says {want['size']})"
    if actual["size"] != want["size"]:
        return f"{actual['size']} bytes, the manifest says {want['size']}"
    if actual["sha256"] != want["sha256"]:
        return "SHA-256 differs from the manifest (same size: altered or damaged)"
    return None


def read_verified(root: Path, listed: dict[str, dict[str, Any]]
                  ) -> tuple[dict[str, bytes] | None, str]:
    """Every listed file's bytes under ``root``, each as the manifest lists it, or None and
    the first file's problem (the kept-files caches return only what verifies)."""
    blobs = {}
    for name, want in listed.items():
        try:
            blob = (root / name).read_bytes()
        except OSError as exc:
            return None, f"{name}: {exc.strerror or exc}"
        what = mismatch(entry_of(blob), want)
        if what is not None:
            return None, f"{name}: {what}"
        blobs[name] = blob
    return blobs, ""


def problems(root: Path, listed: dict[str, dict[str, Any]],
             skip: Callable[[str], bool] = lambda name: False,
             unlisted: Iterable[str] = ()) -> list[tuple[str, str]]:
    """``(name, what is wrong)`` for every listed file (but those ``skip`` says) that is
    missing or differs, and for each of ``unlisted`` (files present that the manifest
    does not name: data no writer vouched for). Empty: the folder verifies."""
    out = []
    for name, want in sorted(listed.items()):
        if skip(name):
            continue
        path = root / name
        if not path.is_file():
            out.append((name, f"missing (the manifest lists {want['size']} bytes)"))
            continue
        what = mismatch(file_entry(path), want)
        if what is not None:
            out.append((name, what))
    out += [(name, "not in the manifest (no save wrote it)") for name in sorted(unlisted)
            if not skip(name)]
    return out


__all__ = ["MANIFEST", "CorruptData", "entry_of", "file_entry", "files_under", "write_manifest",
           "read_manifest", "mismatch", "problems"]
