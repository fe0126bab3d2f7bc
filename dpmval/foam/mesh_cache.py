"""blockMesh's output kept by content hash: cases that share a geometry mesh it once.

The collision suite's 37 two-particle cases are one-cell boxes of 20 distinct sizes, and
blockMesh costs ~55 ms of CPU per case (a quarter of the solver's own CPU in a one-impact
run, measured 21 Dec 2026). :func:`block_mesh` gives a case the ``constant/polyMesh``
blockMesh would write, copied from ``<cache>/meshes/<key>/`` when an identical mesh was
made before, else by running blockMesh and keeping its output there.

The key is everything blockMesh reads: the OpenFOAM build, the blockMesh executable
(path, size, modification time), the project directory (its ``etc/controlDict``
defaults), ``system/blockMeshDict`` and ``system/controlDict`` (its write format and
precision shape the mesh files; cases of one box share it whole, since the box is sized
from the step and the run's length). A dictionary with a ``#`` directive (``#include``,
``#calc``, ...) reads more than its own bytes: such a case, and one that already holds a
``constant/polyMesh``, is meshed by blockMesh every time.

An entry holds the mesh files, blockMesh's log and a manifest (size and SHA-256 of each
file, :mod:`dpmval.manifest`); it is written to a temporary folder and renamed into place
whole. A copy is made only from bytes that verify against the manifest; an entry that
does not verify is removed with a warning and the case is meshed by blockMesh. The case
stays runnable by hand: its ``Allrun`` still runs blockMesh; ``log.blockMesh`` says where
the copy came from, followed by the log of the blockMesh run that made it.

A copy marks its entry used (the manifest's mtime), so ``dpmval cache prune`` trims the
meshes by last use with the results (:mod:`dpmval.cache`); a prune renames an entry
away before deleting it, and a copy that finds its entry gone meanwhile is a plain miss.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path

from dpmval.cache import default_cache_dir, remove_entry, touch_used
from dpmval.foam.env import FoamEnv, find_foam
from dpmval.foam.runner import run_app
from dpmval.manifest import MANIFEST, entry_of, read_manifest, read_verified

log = logging.getLogger(__name__)

MESH_DIR = Path("constant") / "polyMesh"
LOG = "log.blockMesh"
#: bump when what an entry holds or how its key is made changes
VERSION = "1"


def mesh_key(case: Path, foam: FoamEnv) -> str | None:
    """The key of ``case``'s mesh (None: not cacheable, blockMesh runs)."""
    if (case / MESH_DIR).exists():
        return None
    try:
        block = (case / "system" / "blockMeshDict").read_bytes()
        control = (case / "system" / "controlDict").read_bytes()
        exe = os.path.realpath(foam.app_path("blockMesh"))
        st = os.stat(exe)
    except OSError:
        return None
    if b"#" in block or b"#" in control:
        return None
    h = hashlib.sha256()
    for part in (f"mesh-cache {VERSION}", foam.build, str(foam.project_dir),
                 f"{exe} {st.st_size} {st.st_mtime_ns}"):
        h.update(part.encode() + b"\0")
    for blob in (block, control):
        h.update(len(blob).to_bytes(8, "little") + blob)
    return h.hexdigest()


def mesh_root() -> Path:
    """Where the kept meshes are: ``meshes/`` beside the result cache's entries."""
    return default_cache_dir() / "meshes"


def block_mesh(case: Path | str, *, timeout: float | None = None,
               foam: FoamEnv | None = None) -> bool:
    """Give ``case`` its ``constant/polyMesh``: a verified copy of an identical mesh
    made before, else blockMesh's (kept for the next case). True: it was a copy."""
    case = Path(case).resolve()
    foam = foam or find_foam()
    key = mesh_key(case, foam)
    entry = mesh_root() / key[:2] / key if key else None
    if entry is not None and _restore(entry, case):
        return True
    run_app(case, "blockMesh", progress=False, timeout=timeout, foam=foam)
    if entry is not None:
        try:
            _store(entry, case)
        except OSError as exc:  # a full or read-only cache: the next case meshes again
            log.debug("mesh not kept in %s: %s", entry, exc)
    return False


def _restore(entry: Path, case: Path) -> bool:
    """Copy ``entry``'s mesh into ``case`` if every file verifies (False: a miss)."""
    try:
        listed = read_manifest(entry / MANIFEST)
    except ValueError:
        if entry.exists():  # killed writers never leave one: the entry is damaged
            _drop(entry, "its manifest is missing or unreadable")
        return False
    blobs, problem = read_verified(entry, listed)
    if blobs is None:
        _drop(entry, problem)
        return False
    if LOG not in blobs or not any(n.startswith("polyMesh/") for n in blobs):
        _drop(entry, "no mesh or no log listed")
        return False
    touch_used(entry)
    for name, blob in blobs.items():
        dest = case / LOG if name == LOG else case / "constant" / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        if name == LOG:
            blob = (f"dpmval: {MESH_DIR} copied from the mesh cache, {entry} (blockMesh's "
                    "output for this blockMeshDict, controlDict and build; SHA-256 "
                    "verified). The log of the blockMesh run that made it:\n\n"
                    ).encode() + blob
        dest.write_bytes(blob)
    return True


def _store(entry: Path, case: Path) -> None:
    """Keep ``case``'s fresh mesh and log under ``entry`` (an entry there stays)."""
    if entry.exists():
        return
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{entry.name[:12]}-", dir=entry.parent))
    try:
        listed = {}
        sources = [(f"polyMesh/{p.relative_to(case / MESH_DIR).as_posix()}", p)
                   for p in sorted((case / MESH_DIR).rglob("*")) if p.is_file()]
        for name, src in [*sources, (LOG, case / LOG)]:
            blob = src.read_bytes()
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_bytes(blob)
            listed[name] = entry_of(blob)
        (tmp / MANIFEST).write_text(json.dumps({"files": listed}, indent=1) + "\n",
                                    encoding="utf-8")
        try:
            os.rename(tmp, entry)
        except OSError:  # another case of the same mesh kept it first
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _drop(entry: Path, why: str) -> None:
    """Remove a damaged entry; one already gone was pruned (or dropped by another case)
    while this one read it: a miss, not damage."""
    if remove_entry(entry):
        log.warning("mesh cache entry %s does not verify (%s): removed; blockMesh runs",
                    entry, why)
    else:
        log.debug("mesh cache entry %s went while it was read: blockMesh runs", entry)
