"""Content-hash result cache: a rendered case that did not change is never rerun.

The key hashes every file of the rendered case (path and bytes, in sorted order), the
OpenFOAM build, and the scene's ``result_version``. An entry is a folder holding
``result.json``, any arrays and ``manifest.json`` (size and SHA-256 of every other file).
It is written to a temporary folder and renamed into place only after the run succeeded,
so a failed or interrupted run leaves no entry, and two writers of one key each install
a complete folder (the last rename wins). A read verifies the manifest on the very bytes
it then parses: an entry that does not verify (a disk error, a truncated copy, a hand
edit) is never served but moved to ``quarantine/`` with a warning, and counts as a miss.

Beside the results live the kept-file caches (:data:`KEPT`): blockMesh's meshes
(``meshes/``, :mod:`dpmval.foam.mesh_cache`), rendered case files (``rendered/``,
:mod:`dpmval.scenes.rendered`) and drawn figures (``figures/``,
:func:`dpmval.plotting.kept_figures`), laid out the same way (``<kind>/<key[:2]>/<key>/``
with a manifest). ``dpmval cache info|prune`` shows and trims them all with one policy:
each is only a saving (a pruned mesh is meshed again, a pruned rendering rendered again,
a pruned figure drawn again), and
a cache trimmed only of its results would still grow without bound. An entry is removed
by renaming it to a dot name first (:func:`remove_entry`), so a reader racing with a
prune finds the whole entry or none: a miss, never a part of one.

Where: ``$DPMVAL_CACHE``, else ``$XDG_CACHE_HOME/dpmval``, else ``~/.cache/dpmval``
(never inside the installed package).
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import logging
import os
import shutil
import sys
import tempfile
import time
import uuid
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy at run time only where arrays are read or written
    import numpy as np

from dpmval.manifest import MANIFEST, entry_of, mismatch, read_manifest, read_verified
from dpmval.outdir import removed_on_failure

log = logging.getLogger(__name__)

# Files a run writes into the case; they are not part of what defines it.
_VOLATILE_PREFIXES = ("log.", "processor", "postProcessing", "dynamicCode", "reduced",
                      "live.html", ".live.html")  # the live page (dpmval.live)
QUARANTINE = "quarantine"
# a temporary folder this old belongs to a writer that was killed, not a live one
STALE_TEMP_S = 3600.0
#: what an entry being removed is renamed to first (in its own folder): a dot name no
#: reader takes for an entry; one a removal was cut short in goes at the next prune
GONE = ".gone-"


@dataclass(frozen=True)
class KeptKind:
    """A kept-file cache beside the results: ``<cache>/<name>/<key[:2]>/<key>/``."""

    files: str  # the folder below an entry that its manifest's names are relative to
    what: str  # what its entries hold, for `dpmval cache info`


#: the kept-file caches that `dpmval cache info|prune` show and trim with the results
KEPT = {
    "meshes": KeptKind("", "blockMesh's meshes (dpmval.foam.mesh_cache)"),
    "rendered": KeptKind("files", "rendered case files (dpmval.scenes.rendered)"),
    "figures": KeptKind("files", "drawn figures (dpmval.plotting.kept_figures)"),
}


def default_cache_dir() -> Path:
    """``$DPMVAL_CACHE``, else ``$XDG_CACHE_HOME/dpmval``, else ``~/.cache/dpmval``.

    A relative ``XDG_CACHE_HOME`` is ignored, as the XDG base-directory spec says.
    """
    env = os.environ.get("DPMVAL_CACHE")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and Path(xdg).is_absolute():
        return Path(xdg) / "dpmval"
    return Path.home() / ".cache" / "dpmval"


def _case_files(case_dir: Path) -> Iterable[Path]:
    for path in sorted(case_dir.rglob("*")):
        if not path.is_file():
            continue
        rel = path.relative_to(case_dir)
        top = rel.parts[0]
        if top.startswith(_VOLATILE_PREFIXES):
            continue
        try:
            if float(top) > 0:  # solver output time folders
                continue
        except ValueError:
            pass
        yield path


def case_key(case_dir: Path | str, foam_build: str, extra: str = "") -> str:
    """SHA-256 over the case's defining files, the OpenFOAM build and ``extra``."""
    case_dir = Path(case_dir)
    h = hashlib.sha256()
    h.update(f"foam={foam_build}\nextra={extra}\n".encode())
    for path in _case_files(case_dir):
        rel = path.relative_to(case_dir).as_posix()
        h.update(f"\0{rel}\0".encode())
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


class CorruptEntry(Exception):
    """An entry whose files do not match its manifest (internal: a miss to the caller)."""


@dataclass(frozen=True)
class EntryInfo:
    key: str
    path: Path
    bytes: int
    used: float  # last read or write (mtime of the manifest), seconds since the epoch
    kind: str = "results"  # or a name of KEPT


def remove_entry(entry: Path) -> bool:
    """Remove an entry folder so that no reader ever sees a part of it: it is renamed to
    a :data:`GONE` name in its own folder first (one atomic step, after which a reader
    finds no entry: a miss), then deleted. False: it was gone already (another remover
    came first), or it cannot be renamed (a read-only cache: a damaged entry there stays
    a miss, as before, and the command goes on). A removal cut short leaves only the dot
    folder, which no reader takes for an entry and the next ``dpmval cache prune``
    deletes."""
    gone = entry.with_name(f"{GONE}{entry.name[:12]}-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(entry, gone)
    except FileNotFoundError:
        return False
    except OSError as exc:
        log.warning("cache entry %s cannot be removed (%s): left as it is", entry,
                    exc.strerror or exc)
        return False
    shutil.rmtree(gone, ignore_errors=True)
    return True


def touch_used(entry: Path) -> None:
    """Mark ``entry`` used now (its manifest's mtime): ``dpmval cache prune`` removes by
    last use (``--older-than``), least recent first (``--max-size``)."""
    try:
        os.utime(entry / MANIFEST)
    except OSError:
        pass  # a read-only cache is still a cache


def verify_kept(entry: Path, kind: str) -> str | None:
    """None if a kept-file entry of ``kind`` verifies against its manifest, else why not
    (the check its own cache makes before it copies a byte; nothing is moved)."""
    try:
        listed = read_manifest(entry / MANIFEST)
    except ValueError as exc:
        return f"manifest.json {exc}"
    if not listed:
        return "manifest.json lists no file"
    blobs, problem = read_verified(entry / KEPT[kind].files, listed)
    return None if blobs is not None else problem


def _is_hex(name: str, length: int) -> bool:
    return len(name) == length and all(c in "0123456789abcdef" for c in name)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:  # removed meanwhile (a reader dropped it, another prune)
        return 0


def _tree_bytes(path: Path) -> int:
    if path.is_file():
        return _size(path)
    return sum(_size(p) for p in path.rglob("*") if p.is_file())


def _mtime(path: Path) -> float | None:
    try:
        return path.stat().st_mtime
    except FileNotFoundError:
        return None


class ResultCache:
    """A folder of finished results keyed by :func:`case_key`."""

    def __init__(self, root: Path | str | None = None):
        self.root = Path(root) if root is not None else default_cache_dir()

    def path(self, key: str) -> Path:
        return self.root / key[:2] / key

    # -- reading -----------------------------------------------------------------------
    def get(self, key: str) -> dict[str, Any] | None:
        """The stored result (with arrays under ``"arrays"``), or None on a miss.

        A corrupt entry is a miss: it is moved to ``quarantine/`` and a warning names it.
        """
        entry = self.path(key)
        for attempt in range(2):
            try:
                inode = entry.stat().st_ino
            except FileNotFoundError:
                return None
            try:
                result = self._read_verified(entry)
            except CorruptEntry as exc:
                try:
                    replaced = entry.stat().st_ino != inode
                except FileNotFoundError:
                    return None
                if replaced and attempt == 0:
                    continue  # another writer renamed a new entry in meanwhile: read that
                self.quarantine(key, str(exc))
                return None
            touch_used(entry)
            result["cached"] = True
            return result
        return None  # pragma: no cover - the loop returns

    @staticmethod
    def _read_verified(entry: Path) -> dict[str, Any]:
        """Read every file once, check it against the manifest, parse those same bytes."""
        if not (entry / MANIFEST).is_file():
            raise CorruptEntry("no manifest.json (unverifiable)")
        try:
            listed = read_manifest(entry / MANIFEST)
        except ValueError as exc:
            raise CorruptEntry(f"manifest.json {exc}") from None
        if "result.json" not in listed:
            raise CorruptEntry("manifest.json does not list result.json")
        data: dict[str, bytes] = {}
        for name, want in listed.items():
            try:
                blob = (entry / name).read_bytes()
            except OSError as exc:
                raise CorruptEntry(f"{name}: {exc.strerror or exc}") from None
            what = mismatch(entry_of(blob), want)
            if what is not None:
                raise CorruptEntry(f"{name}: {what}")
            data[name] = blob
        try:
            result = json.loads(data["result.json"])
            if "arrays.npz" in data:
                import numpy as np  # ~0.15 s: not for `doctor`/`cache info`, which read none
                with np.load(io.BytesIO(data["arrays.npz"])) as npz:
                    result["arrays"] = {k: npz[k] for k in npz.files}
        except Exception as exc:  # noqa: BLE001 - verified bytes that still do not parse
            raise CorruptEntry(f"does not parse ({type(exc).__name__}: {exc})") from None
        return result

    def verify(self, key: str) -> str | None:
        """None if the entry verifies, else why not (nothing is moved)."""
        try:
            self._read_verified(self.path(key))
        except CorruptEntry as exc:
            return str(exc)
        return None

    def quarantine(self, key: str, reason: str) -> Path | None:
        """Move a corrupt entry aside (never delete it silently); returns where it went."""
        entry = self.path(key)
        dest = self.root / QUARANTINE / f"{key}-{time.strftime('%Y%m%dT%H%M%S')}-" \
                                        f"{uuid.uuid4().hex[:6]}"
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.rename(entry, dest)
        except FileNotFoundError:
            return None  # another reader moved it first
        try:
            (dest / "QUARANTINED").write_text(reason + "\n", encoding="utf-8")
        except OSError:
            pass  # the reason is in the warning too
        log.warning("cache entry %s is corrupt (%s): moved to %s; the case is recomputed",
                    entry, reason, dest)
        return dest

    # -- writing -----------------------------------------------------------------------
    def put(self, key: str, result: dict[str, Any],
            arrays: dict[str, np.ndarray] | None = None,
            files: dict[str, Path] | None = None) -> Path:
        """Store atomically: write and checksum in a temp folder, then rename into place."""
        entry = self.path(key)
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key[:12]}-", dir=entry.parent))
        with removed_on_failure(tmp):
            meta = dict(result)
            meta.setdefault("key", key)
            meta.setdefault("stored_at", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            (tmp / "result.json").write_text(json.dumps(meta, indent=2, default=_jsonable)
                                             + "\n", encoding="utf-8")
            if arrays:
                import numpy as np  # ~0.15 s: only where arrays are written
                # allow_pickle: numpy's default, named, else mypy matches the ** arrays to it
                np.savez_compressed(tmp / "arrays.npz", allow_pickle=True, **arrays)
            for name, src in (files or {}).items():
                shutil.copyfile(src, tmp / name)
            listed = {}
            for path in sorted(tmp.iterdir()):
                # what is on disk, not what we meant to write
                listed[path.name] = entry_of(path.read_bytes())
                with open(path, "rb+") as fh:
                    os.fsync(fh.fileno())
            (tmp / MANIFEST).write_text(json.dumps({"key": key, "files": listed}, indent=1)
                                        + "\n", encoding="utf-8")
            self._install(tmp, entry)
        return entry

    @staticmethod
    def _install(tmp: Path, entry: Path) -> None:
        """Rename ``tmp`` to ``entry``; an entry already there (an older result, or a
        concurrent writer of the same key) is renamed away first, then removed."""
        for _ in range(20):
            try:
                os.rename(tmp, entry)
                return
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
            old = entry.with_name(f".old-{entry.name[:12]}-{uuid.uuid4().hex[:8]}")
            try:
                os.rename(entry, old)
            except FileNotFoundError:
                continue  # another writer moved it: try again
            shutil.rmtree(old, ignore_errors=True)
        raise OSError(errno.EBUSY, "could not install the cache entry", str(entry))

    def drop(self, key: str) -> None:
        remove_entry(self.path(key))

    # -- housekeeping (dpmval cache info|prune) ----------------------------------------
    def _shards(self, base: Path | None = None) -> Iterator[Path]:
        base = self.root if base is None else base
        if not base.is_dir():
            return
        for shard in sorted(base.iterdir()):
            if shard.is_dir() and len(shard.name) == 2 and _is_hex(shard.name, 2):
                yield shard

    def _entries_in(self, base: Path, kind: str) -> list[EntryInfo]:
        out = []
        for shard in self._shards(base):
            for entry in shard.iterdir():
                if entry.is_dir() and _is_hex(entry.name, 64):
                    used = _mtime(entry / MANIFEST)
                    if used is None:  # no manifest: unverifiable, the folder's own time
                        used = _mtime(entry)
                    if used is not None:  # else removed while we looked
                        out.append(EntryInfo(entry.name, entry, _tree_bytes(entry), used,
                                             kind))
        return out

    def entries(self) -> list[EntryInfo]:
        """The result entries."""
        return self._entries_in(self.root, "results")

    def kept_entries(self, kind: str) -> list[EntryInfo]:
        """The entries of the kept-file cache ``kind`` (a name of :data:`KEPT`)."""
        return self._entries_in(self.root / kind, kind)

    def temporaries(self) -> list[Path]:
        """Half-written folders of writers that are still going or were killed (results
        and kept files), and removals cut short (:data:`GONE`)."""
        bases = [self.root, *(self.root / kind for kind in KEPT)]
        return [p for base in bases for shard in self._shards(base) for p in shard.iterdir()
                if p.name.startswith(".")]

    def quarantined(self) -> list[Path]:
        q = self.root / QUARANTINE
        return sorted(q.iterdir()) if q.is_dir() else []

    def info(self) -> dict[str, Any]:
        entries = self.entries()
        shards = set(self._shards())
        other = [p for p in (sorted(self.root.iterdir()) if self.root.is_dir() else [])
                 if p.name != QUARANTINE and p.name not in KEPT and p not in shards]
        kept = {}
        for kind in KEPT:
            ks = self.kept_entries(kind)
            kept[kind] = {"entries": len(ks), "bytes": sum(e.bytes for e in ks),
                          "oldest_use": min((e.used for e in ks), default=None),
                          "newest_use": max((e.used for e in ks), default=None)}
        return {
            "root": self.root,
            "entries": len(entries),
            "entries_bytes": sum(e.bytes for e in entries),
            "oldest_use": min((e.used for e in entries), default=None),
            "newest_use": max((e.used for e in entries), default=None),
            "kept": kept,
            "quarantined": len(self.quarantined()),
            "quarantined_bytes": sum(_tree_bytes(p) for p in self.quarantined()),
            "temporaries": len(self.temporaries()),
            "other": {p.name: _tree_bytes(p) for p in other},
        }

    def prune(self, *, older_than_s: float | None = None, max_bytes: int | None = None,
              corrupt: bool = False, dry_run: bool = False,
              now: float | None = None) -> list[tuple[Path, int, str]]:
        """Remove entries; returns ``(path, bytes, why)`` of each (``dry_run``: would).

        Results and kept files (:data:`KEPT`) alike, each entry by its own last use.
        Always removes temporaries older than :data:`STALE_TEMP_S` (killed writers) and
        removals cut short. ``older_than_s``: entries not used for that long.
        ``max_bytes``: least recently used entries, of all kinds together, until the
        rest fit. ``corrupt``: verify every entry, then empty the quarantine (what it
        held and what this check moved there); a corrupt kept entry is removed, as its
        own cache would. An entry goes by :func:`remove_entry`: never half there.
        """
        now = time.time() if now is None else now
        removed: list[tuple[Path, int, str]] = []

        def remove(path: Path, why: str) -> None:
            removed.append((path, _tree_bytes(path), why))
            if not dry_run:
                shutil.rmtree(path, ignore_errors=True)

        def remove_one(e: EntryInfo, why: str) -> None:
            if dry_run or remove_entry(e.path):  # listed only if it is gone by this prune
                removed.append((e.path, e.bytes, why))

        for tmp in self.temporaries():
            if tmp.name.startswith(GONE):
                remove(tmp, "left by a removal cut short")
                continue
            mtime = _mtime(tmp)  # None: its writer renamed it into place meanwhile
            if mtime is not None and now - mtime > STALE_TEMP_S:
                remove(tmp, "left by a killed writer")
        if corrupt:
            for e in self.entries():
                reason = self.verify(e.key)
                if reason is not None:
                    if dry_run:
                        removed.append((e.path, e.bytes, f"corrupt: {reason}"))
                    else:
                        self.quarantine(e.key, reason)
            for kind in KEPT:
                for e in self.kept_entries(kind):
                    reason = verify_kept(e.path, kind)
                    if reason is not None:
                        remove_one(e, f"corrupt: {reason}")
            for q in self.quarantined():
                remove(q, "quarantined")
        everything = [*self.entries(), *(e for kind in KEPT for e in self.kept_entries(kind))]
        gone = {p for p, _, _ in removed}
        entries = sorted((e for e in everything if e.path.is_dir() and e.path not in gone),
                         key=lambda e: e.used)
        if older_than_s is not None:
            keep = []
            for e in entries:
                if now - e.used > older_than_s:
                    remove_one(e, f"unused for {(now - e.used) / 86400:.1f} days")
                else:
                    keep.append(e)
            entries = keep
        if max_bytes is not None:
            total = sum(e.bytes for e in entries)
            for e in entries:  # least recently used first
                if total <= max_bytes:
                    break
                remove_one(e, "over the size limit (least recently used)")
                total -= e.bytes
        return removed


def _jsonable(obj: Any) -> Any:
    np = sys.modules.get("numpy")  # a numpy value exists only once numpy was imported
    if np is not None and isinstance(obj, np.generic):
        return obj.item()
    if np is not None and isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
