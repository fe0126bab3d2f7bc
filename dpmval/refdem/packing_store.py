"""Settled packings stored by content hash: the local cache, then the package's own.

:func:`dpmval.refdem.packing.settle_packing` takes minutes for the Goldschmidt bed, so
:func:`cached_settle_packing` keeps each result under :func:`packing_key`: a hash of the
call's keyword arguments and of the source of every module the settle runs through
(:func:`settle_sources`: ``refdem.packing`` and its imports, read from the import
statements). This module is not among them: how packings are stored can change without
throwing any away. Packings that ``make validate`` needs ship in the package
(``dpmval/packings``, written by ``dpmval cache ship-packing``), so a bare clone or a wheel
reuses them too, each with a manifest (size and SHA-256 of its two files,
:mod:`dpmval.manifest`): a shipped packing that does not verify is refused in one line
naming the file (:class:`~dpmval.errors.CorruptData`), never read. An entry is returned
only when its positions also hash to the digest recorded with them; a local cache entry
that does not is settled anew.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.cache import default_cache_dir
from dpmval.errors import ParameterError
from dpmval.manifest import CorruptData, problems, read_manifest, write_manifest
from dpmval.outdir import write_atomic
from dpmval.refdem import packing
from dpmval.refdem.packing import bed_height, packing_fraction, settle_packing
from dpmval.refdem.sources import module_sources, sources_digest

log = logging.getLogger(__name__)

SHIPPED = "packings"  # the package's folder of settled packings: <key>.npz + <key>.json
SHIPPED_MANIFEST = ".manifest.json"  # + <key>.manifest.json: their sizes and SHA-256


def settle_sources() -> list[Path]:
    """The source files a settle runs through: :mod:`dpmval.refdem.packing` and every
    dpmval module it imports, transitively (:func:`dpmval.refdem.sources.module_sources`:
    the integrator, the contact model, the cell lists, :mod:`dpmval.physics` whose
    restitution rule sets the compaction's damping and whose sub-cycle rule the
    integrator compiles, ...). Read from the import statements, so a new dependency is
    covered without a list to keep up to date, and an edit to a module the settle does
    not use (the collision backend, the pour, this store) does not throw away a packing
    that took minutes."""
    return module_sources(packing.__name__)


def packing_key(kwargs: dict[str, Any]) -> str:
    """Content hash of a settle_packing call: its keyword arguments (as JSON) and the
    source of every module the settling runs through (:func:`settle_sources`: a change
    to the integrator or the contact model changes the packing, so it must change the
    key too)."""
    h = hashlib.sha256(json.dumps(kwargs, sort_keys=True, default=list).encode())
    h.update(sources_digest(settle_sources()).encode())
    return h.hexdigest()


def positions_digest(x: np.ndarray) -> str:
    """SHA-256 of the positions as little-endian float64 (what a stored packing must hash
    to before it is returned)."""
    return hashlib.sha256(np.ascontiguousarray(x, dtype="<f8").tobytes()).hexdigest()


def shipped_dir() -> Path:
    """The package's settled packings."""
    return Path(str(resources.files("dpmval") / SHIPPED))


def _verified(x: np.ndarray, meta: dict[str, Any], key: str, where: Path) -> bool:
    ok = meta.get("key", key) == key and meta.get("sha256") == positions_digest(x)
    if not ok:
        log.warning("packing %s in %s does not verify (no or another digest): settled anew",
                    key[:12], where)
    return ok


def _read_local(root: Path, key: str) -> tuple[np.ndarray, dict[str, Any]] | None:
    path, meta_path = root / f"{key}.npy", root / f"{key}.json"
    if not (path.is_file() and meta_path.is_file()):
        return None
    try:
        x, meta = np.load(path), json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return (x, meta) if _verified(x, meta, key, root) else None


def shipped_keys(root: Path | None = None) -> list[str]:
    """The keys of the packings in the shipped folder (any of a key's files present)."""
    root = Path(root or shipped_dir())
    names = {p.name.split(".", 1)[0] for p in root.glob("*") if p.is_file()
             and not p.name.startswith(".")} if root.is_dir() else set()
    return sorted(n for n in names if len(n) == 64)


def manifest_of(key: str, root: Path | None = None) -> Path:
    """A shipped packing's manifest (:mod:`dpmval.manifest`): ``<key>.manifest.json``
    beside its ``<key>.npz`` and ``<key>.json``, which it lists."""
    return Path(root or shipped_dir()) / f"{key}{SHIPPED_MANIFEST}"


def shipped_problems(key: str, root: Path | None = None) -> list[tuple[str, str]]:
    """What is wrong with a shipped packing's files against its manifest (empty: it
    verifies): each missing, truncated or altered file, or a missing manifest."""
    root = Path(root or shipped_dir())
    try:
        listed = read_manifest(manifest_of(key, root))
    except ValueError as exc:
        return [(manifest_of(key, root).name, str(exc))]
    needed = [f"{key}.npz", f"{key}.json"]
    gaps = [(n, "not in the manifest") for n in needed if n not in listed]
    return gaps + problems(root, listed)


def require_shipped(key: str, root: Path | None = None) -> None:
    """:class:`~dpmval.errors.CorruptData` naming a shipped packing's first file that
    does not verify: a damaged checkout is refused, never settled over in silence."""
    found = shipped_problems(key, root)
    if found:
        name, what = found[0]
        folder = Path(root or shipped_dir())
        raise CorruptData(folder / name, what, f"nothing was run; restore the shipped "
                          f"packing (git checkout -- {folder}) or delete {folder}/{key}.* "
                          "to settle it anew (minutes)")


def seal_shipped(key: str, root: Path | None = None) -> bool:
    """Write the manifest of a packing shipped without one, once its positions hash to
    the digest recorded with them; False if it had one already (left as it is)."""
    root = Path(root or shipped_dir())
    if manifest_of(key, root).is_file():
        require_shipped(key, root)
        return False
    with np.load(root / f"{key}.npz") as z:
        x = np.asarray(z["x"], float)
    meta = json.loads((root / f"{key}.json").read_text(encoding="utf-8"))
    if meta.get("key") != key or meta.get("sha256") != positions_digest(x):
        raise CorruptData(root / f"{key}.npz", "its positions do not hash to the digest "
                          f"in {key}.json", "not sealed")
    write_manifest(manifest_of(key, root), root, [f"{key}.npz", f"{key}.json"])
    return True


def _read_shipped(key: str) -> tuple[np.ndarray, dict[str, Any]] | None:
    root = shipped_dir()
    path, meta_path = root / f"{key}.npz", root / f"{key}.json"
    if not any(p.is_file() for p in (path, meta_path, manifest_of(key, root))):
        return None
    require_shipped(key, root)  # before a byte of it is used
    with np.load(path) as z:
        x = np.asarray(z["x"], float)
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    return (x, {**meta, "source": "shipped"}) if _verified(x, meta, key, root) else None


def cached_settle_packing(cache_dir: Path | None = None,
                          log: Callable[[str], None] | None = None,
                          **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
    """:func:`settle_packing` (keyword arguments only), cached by :func:`packing_key`:
    the local cache first, then the package's shipped packings, each only if its
    positions verify against the digest kept with them.

    Returns the positions and a record: ``key``, ``cached``, ``cpu_s`` / ``wall_s`` of
    the run that settled it, bed ``height_m`` and solid fraction ``phi``.
    """
    key = packing_key(kwargs)
    root = Path(cache_dir or default_cache_dir()) / "packings"
    hit = _read_local(root, key) or _read_shipped(key)
    if hit is not None:
        return hit[0], {**hit[1], "key": key, "cached": True}
    path, meta_path = root / f"{key}.npy", root / f"{key}.json"
    c0, t0 = time.process_time(), time.perf_counter()
    x = np.asarray(settle_packing(log=log, **kwargs), float)
    meta = {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0,
            "height_m": bed_height(x, kwargs["d"]),
            "phi": packing_fraction(x, kwargs["d"], kwargs["box_min"], kwargs["box_max"]),
            "inputs": kwargs, "key": key, "sha256": positions_digest(x)}
    root.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, x)
    meta_path.write_text(json.dumps(meta, indent=2, default=list) + "\n", encoding="utf-8")
    tmp.replace(path)  # last: an entry without its positions is no entry
    return x, {**meta, "cached": False}


def ship_packing(key: str, cache_dir: Path | None = None, dest: Path | None = None) -> Path:
    """Copy a settled packing from the local cache into the package's shipped folder
    (``dest``), with its digest; returns the .npz written. A cached entry without a
    digest (older caches) gets one from its positions as they are."""
    root = Path(cache_dir or default_cache_dir()) / "packings"
    path, meta_path = root / f"{key}.npy", root / f"{key}.json"
    if not path.is_file() or not meta_path.is_file():
        raise ParameterError("key", key, f"a settled packing in {root} (<key>.npy + .json)")
    x = np.load(path)
    meta = {**json.loads(meta_path.read_text(encoding="utf-8")), "key": key,
            "sha256": positions_digest(x)}
    out = Path(dest or shipped_dir())
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{key}.tmp.npz"
    np.savez_compressed(tmp, x=x)
    write_atomic(out / f"{key}.json", json.dumps(meta, indent=2, default=list) + "\n")
    shutil.move(tmp, out / f"{key}.npz")
    # last: until it is written the folder holds the old manifest or none, and does not
    # verify, so a cut ship is refused rather than read
    write_manifest(manifest_of(key, out), out, [f"{key}.npz", f"{key}.json"])
    return out / f"{key}.npz"
