"""Is a saved bed state whole? Checked before any byte of it is used.

A state is hours of both cores and often the only copy of them (a checkout, a wheel, a
folder copied between machines). Two checks, for two moments:

- :func:`state_problems`: every file against the state's ``manifest.json`` (size and
  SHA-256, :mod:`dpmval.manifest`), and no file the manifest does not list (a reader
  globbing ``reduced/snap/*.npz`` would read it as data). Milliseconds for the reference
  run's 7 MB; ``dpmval bed --resume``, the report, the Ergun suite's fluidized windows and
  ``dpmval bed-state verify`` run it every time. ``restart=False`` leaves the restart
  archives out: readers of the folded store do not read them, and a wheel does not ship
  them.
- :func:`restorable_problems`: what a manifest cannot tell, that the files are what a
  restore needs: every restart archive decompresses to its end and holds the restart
  time of its processor, every snapshot loads, the series reaches the restart time with
  no partial row. A save runs it on the new state before swapping it in; ``dpmval
  bed-state seal`` before writing the manifest of a state saved without one.
"""

from __future__ import annotations

import io
import lzma
import tarfile
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.manifest import (
    MANIFEST,
    CorruptData,
    files_under,
    problems,
    read_manifest,
    write_manifest,
)
from dpmval.outdir import appended_text
from dpmval.scenes.bed.reduce import REDUCED, read_pressure, read_series, time_name
from dpmval.scenes.bed.state import (
    REFDEM_DIR,
    REFDEM_FILE,
    RESTART_PREFIX,
    STATE_FILE,
    read_state,
    restart_archives,
    state_backend,
)

Problems = list[tuple[str, str]]  # (file relative to the state, what is wrong with it)


def is_restart_archive(name: str) -> bool:
    """A top-level ``restart-*.tar.xz`` (what a wheel leaves out)."""
    return "/" not in name and name.startswith(RESTART_PREFIX) and name.endswith(".tar.xz")


def write_state_manifest(state_dir: Path) -> dict[str, dict[str, Any]]:
    """List every file of ``state_dir`` in its ``manifest.json`` as it is now."""
    return write_manifest(state_dir / MANIFEST, state_dir, files_under(state_dir),
                          written_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))


def state_problems(state_dir: Path, *, restart: bool = True) -> Problems:
    """What does not match the state's manifest (empty: it verifies); ``restart=False``:
    the folded store only (the restart archives are neither checked nor required)."""
    state_dir = Path(state_dir)
    try:
        listed = read_manifest(state_dir / MANIFEST)
    except ValueError as exc:
        return [(MANIFEST, f"{exc}; `dpmval bed-state seal {state_dir}` writes it once "
                           "the state restores")]
    skip = (lambda name: False) if restart else is_restart_archive
    unlisted = [n for n in files_under(state_dir) if n not in listed]
    return problems(state_dir, listed, skip, unlisted)


def first_problem(state_dir: Path, found: Problems, hint: str = "") -> CorruptData:
    """The one-line refusal of a state: its first problem, and how many more."""
    name, what = found[0]
    more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
    return CorruptData(Path(state_dir) / name, what + more, hint)


def require_state(state_dir: Path, *, restart: bool = True, hint: str = "") -> None:
    """:class:`~dpmval.errors.CorruptData` naming the first file of ``state_dir`` that
    does not verify (see :func:`state_problems`)."""
    found = state_problems(state_dir, restart=restart)
    if found:
        raise first_problem(state_dir, found, hint)


def require_store(folder: Path) -> None:
    """Before a reader uses a folder's reduced store: a saved state's must verify (its
    restart archives aside); a case's own (no ``state.json``) is the running writer's."""
    if (Path(folder) / STATE_FILE).is_file():
        require_state(folder, restart=False)


def restorable_problems(state_dir: Path) -> Problems:
    """What keeps ``state_dir`` from restoring, whatever its manifest says (empty: it
    restores): state.json, the restart archives read to their end, the snapshots, the
    series and the other reduced files parsed."""
    state_dir = Path(state_dir)
    try:
        state = read_state(state_dir)
        t = float(state["restart_time_s"])
        n_ranks = int(state["n_ranks"])
        dict(state["parameters"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return [(STATE_FILE, f"unreadable ({type(exc).__name__}: {exc})")]
    found: Problems = []
    refdem = state_backend(state) == "refdem"
    bases = ([REFDEM_DIR] if refdem else [f"processor{i}" for i in range(n_ranks)]
             if n_ranks > 1 else ["case"])
    names = {a.name for a in restart_archives(state_dir)}
    for base in bases:
        name = f"{RESTART_PREFIX}{base}.tar.xz"
        if name not in names:
            found.append((name, f"missing (a {n_ranks}-rank state has one per processor)"))
            continue
        what = (_refdem_archive_problem(state_dir / name, t) if refdem
                else _archive_problem(state_dir / name, base, t))
        if what:
            found.append((name, what))
    found += _store_problems(state_dir, t)
    return found


def _archive_problem(path: Path, base: str, t: float) -> str | None:
    """Why a restart archive would not restore (it must read to its end: xz checks its
    own CRC there) or lacks its processor's restart time; None if it is fine."""
    folder = f"{base}/{time_name(t)}/" if base != "case" else f"{time_name(t)}/"
    holds = False
    try:
        with tarfile.open(path, "r:xz") as tar:
            for member in tar:
                holds = holds or member.name.startswith(folder)
                data = tar.extractfile(member) if member.isfile() else None
                if data is not None:
                    while data.read(1 << 20):
                        pass
    except (tarfile.TarError, EOFError, OSError, lzma.LZMAError) as exc:
        return f"does not read to its end ({type(exc).__name__}: {exc})"
    return None if holds else f"holds no {folder} (the restart time {t:g} s)"


def _refdem_archive_problem(path: Path, t: float) -> str | None:
    """Why a refdem restart archive would not restore: it must read to its end and hold
    ``refdem/state.npz`` of the restart time, every array loading (zip checks each one's
    CRC); None if it is fine."""
    want = f"{REFDEM_DIR}/{REFDEM_FILE}"
    try:
        with tarfile.open(path, "r:xz") as tar:
            found = None
            for member in tar:
                data = tar.extractfile(member) if member.isfile() else None
                if data is None:
                    continue
                blob = data.read()
                if member.name == want:
                    found = blob
    except (tarfile.TarError, EOFError, OSError, lzma.LZMAError) as exc:
        return f"does not read to its end ({type(exc).__name__}: {exc})"
    if found is None:
        return f"holds no {want}"
    try:
        with np.load(io.BytesIO(found)) as z:
            for key in z.files:
                z[key]
            at = float(z["t"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        return f"its {want} does not load ({type(exc).__name__}: {exc})"
    if abs(at - t) > 1e-9 * max(1.0, abs(t)):
        return f"its {want} is at t = {at:g} s, not the restart time {t:g} s"
    return None


def _store_problems(state_dir: Path, t: float) -> Problems:
    red = state_dir / REDUCED
    found: Problems = []
    series = red / "series.csv"
    try:
        if len(appended_text(series)) != series.stat().st_size:
            found.append((f"{REDUCED}/series.csv", "its last row is partial"))
        times = read_series(state_dir)["time"]
        if not len(times) or abs(float(times[-1]) - t) > 1e-9:
            found.append((f"{REDUCED}/series.csv", "does not end at the restart time "
                          f"{t:g} s (it ends at {times[-1] if len(times) else 'no row'})"))
    except (OSError, ValueError) as exc:
        found.append((f"{REDUCED}/series.csv", f"unreadable ({type(exc).__name__}: {exc})"))
    for path in sorted((red / "snap").glob("*.npz")):
        try:
            with np.load(path) as z:  # every array read: zip checks each one's CRC
                for key in z.files:
                    z[key]
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            found.append((path.relative_to(state_dir).as_posix(),
                          f"does not load ({type(exc).__name__}: {exc})"))
    for path in sorted(red.glob("*.csv")):
        try:
            np.genfromtxt(io.StringIO(path.read_text(encoding="utf-8")), delimiter=",", names=True,
                          ndmin=1, invalid_raise=True)
        except (OSError, ValueError) as exc:
            found.append((path.relative_to(state_dir).as_posix(),
                          f"unreadable ({type(exc).__name__}: {exc})"))
    try:
        read_pressure(state_dir)
    except (OSError, ValueError, IndexError) as exc:
        found.append(("postProcessing", f"unreadable ({type(exc).__name__}: {exc})"))
    return found


__all__ = ["state_problems", "require_state", "require_store", "restorable_problems",
           "write_state_manifest", "first_problem", "is_restart_archive"]
