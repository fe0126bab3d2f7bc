"""Content-hash result cache: a rendered case that did not change is never rerun.

The key hashes every file of the rendered case (path and bytes, in sorted order), the
OpenFOAM build, and the scene's ``result_version``. An entry is a folder holding
``result.json`` and any arrays; it is written to a temporary folder and renamed into
place only after the run succeeded, so a failed or interrupted run leaves no entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

# Files a run writes into the case; they are not part of what defines it.
_VOLATILE_PREFIXES = ("log.", "processor", "postProcessing", "dynamicCode", "reduced")


def default_cache_dir() -> Path:
    env = os.environ.get("DPMVAL_CACHE")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / ".dpmval-cache"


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


class ResultCache:
    """A folder of finished results keyed by :func:`case_key`."""

    def __init__(self, root: Path | str | None = None):
        self.root = Path(root) if root is not None else default_cache_dir()

    def path(self, key: str) -> Path:
        return self.root / key[:2] / key

    def get(self, key: str) -> dict[str, Any] | None:
        """The stored result (with arrays under ``"arrays"``), or None on a miss."""
        entry = self.path(key)
        meta = entry / "result.json"
        if not meta.is_file():
            return None
        result = json.loads(meta.read_text())
        arrays = entry / "arrays.npz"
        if arrays.is_file():
            with np.load(arrays) as npz:
                result["arrays"] = {k: npz[k] for k in npz.files}
        result["cached"] = True
        return result

    def put(self, key: str, result: dict[str, Any],
            arrays: dict[str, np.ndarray] | None = None,
            files: dict[str, Path] | None = None) -> Path:
        """Store atomically: write to a temp folder, then rename into place."""
        entry = self.path(key)
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key[:12]}-", dir=entry.parent))
        try:
            meta = dict(result)
            meta.setdefault("key", key)
            meta.setdefault("stored_at", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            (tmp / "result.json").write_text(json.dumps(meta, indent=2, default=_jsonable)
                                             + "\n")
            if arrays:
                np.savez_compressed(tmp / "arrays.npz", **arrays)
            for name, src in (files or {}).items():
                shutil.copyfile(src, tmp / name)
            if entry.exists():
                shutil.rmtree(entry)
            os.replace(tmp, entry)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return entry

    def drop(self, key: str) -> None:
        shutil.rmtree(self.path(key), ignore_errors=True)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
