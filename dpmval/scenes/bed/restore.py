"""Restoring a saved bed state: which one ``dpmval bed --resume`` continues, and how.

:func:`choose_state` picks, among the saved states under ``$DPMVAL_STATE_DIR`` and the
package's ``reference_runs/``, the newest whose dynamics match the run's (or the one
``--state DIR`` names), and refuses it in one line, before anything is rendered, when it
does not verify (:mod:`dpmval.scenes.bed.verify`): the file and what is wrong with it,
and which other matching state verifies, to be named with ``--state`` if wanted (a state
of another time is another run's history; it is never swapped in unasked).
:func:`restore_state` renders the case anew, meshes and decomposes it, then lays the
state's reduced store and restart folders into it, so the run continues from the saved
time exactly. A state of the reference CFD-DEM (``"backend": "refdem"``) is found only
by a refdem run and restores its one restart file instead of processor folders.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import shutil
import tarfile
import tempfile
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError, ParameterError
from dpmval.foam.runner import run_app
from dpmval.manifest import MANIFEST, read_manifest
from dpmval.scenes.bed.reduce import REDUCED, numeric_name
from dpmval.scenes.bed.scene import inlet_velocity
from dpmval.scenes.bed.state import (
    CODE_NAMES,
    RESTORED_FILE,
    STATE_FILE,
    is_state,
    mismatches,
    read_state,
    restart_archives,
    state_backend,
    state_dirs,
)
from dpmval.scenes.bed.verify import (
    first_problem,
    is_restart_archive,
    require_state,
    state_problems,
)

log = logging.getLogger(__name__)


def find_states(roots: list[Path], params: dict[str, Any], allow: Collection[str] = (),
                backend: str = "openfoam") -> tuple[list[tuple[float, Path]], list[str]]:
    """The resumable saved states of ``backend``'s runs under ``roots`` whose dynamics
    match ``params`` but for ``allow``, as (restart time, folder), newest first; with none,
    for the nearest miss the parameters that differ (a state of the other code is never
    one: it is another computation)."""
    found: list[tuple[float, Path]] = []
    misses: list[str] = []
    for folder in state_dirs(roots):
        try:
            state = json.loads((folder / STATE_FILE).read_text(encoding="utf-8"))
            t = float(state["restart_time_s"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if state_backend(state) != backend:
            continue
        diff = mismatches(state.get("parameters", {}), params, allow)
        if diff:
            if not misses or len(diff) < len(misses):
                misses = diff
            continue
        if not restart_archives(folder) and not lists_restart(folder):
            continue  # a folded store only: nothing to resume from
        if t > params["end_time"] + 1e-9:
            continue  # it is past the end asked for: a run from the start is what fits
        found.append((t, folder))
    found.sort(key=lambda x: -x[0])  # stable: the first root wins a tie
    return found, ([] if found else misses)


def lists_restart(folder: Path) -> bool:
    """Whether a state's manifest lists restart archives: a state that had them and lost
    them (a damaged clone; a wheel's copy) is a candidate, refused by its check, not
    skipped for a run from rest."""
    try:
        return any(is_restart_archive(n) for n in read_manifest(folder / MANIFEST))
    except ValueError:
        return False


def find_state(roots: list[Path], params: dict[str, Any], allow: Collection[str] = (),
               backend: str = "openfoam") -> tuple[Path | None, list[str]]:
    """The newest of :func:`find_states` (None if none), and the nearest miss's
    differences when there is none."""
    found, misses = find_states(roots, params, allow, backend)
    return (found[0][1] if found else None), misses


def choose_state(roots: list[Path], params: dict[str, Any], allow: Collection[str] = (),
                 explicit: Path | None = None, backend: str = "openfoam"
                 ) -> tuple[Path | None, list[str]]:
    """The state a fresh ``--resume`` restores (None: none fits; then the nearest miss's
    differences), verified: a state that does not verify is refused
    (:class:`~dpmval.errors.CorruptData`: the file, what is wrong, and the other matching
    states that verify, which ``explicit`` - ``--state DIR`` - may then name)."""
    if explicit is not None:
        explicit = Path(explicit)
        if not is_state(explicit) or not restart_archives(explicit):
            raise ParameterError("--state", str(explicit), "a saved state folder with its "
                                 f"restart archives ({STATE_FILE}, restart-*.tar.xz)")
        saved = read_state(explicit)
        if state_backend(saved) != backend:
            raise ParameterError("--state", str(explicit), f"a state of a "
                                 f"{CODE_NAMES[backend]} run (this one is of a "
                                 f"{CODE_NAMES[state_backend(saved)]} run)")
        t = float(saved["restart_time_s"])
        if t > params["end_time"] + 1e-9:
            raise ParameterError("--state", str(explicit), f"a state saved before end_time "
                                 f"{params['end_time']:g} s (this one is at {t:g} s)")
        require_state(explicit, hint="nothing was started")
        return explicit, []
    found, misses = find_states(roots, params, allow, backend)
    if not found:
        return None, misses
    best = found[0][1]
    problems = state_problems(best)
    if not problems:
        return best, []
    others = [(t, d) for t, d in found[1:] if not state_problems(d)]
    if others:
        t, d = others[0]
        more = f" (and {len(others) - 1} older)" if len(others) > 1 else ""
        hint = (f"nothing was started; another saved state of these settings verifies: "
                f"{d} (t = {t:g} s){more}: add --state {d} to resume from it")
    else:
        hint = ("nothing was started; no other saved state of these settings verifies: "
                f"restore this one (git checkout -- {best}) or drop --resume to start "
                "from rest")
    raise first_problem(best, problems, hint)


def restore_state(state_dir: Path | str, case: Path | str, scene: Any,
                  params: dict[str, Any], allow: Collection[str] = ()) -> float:
    """Build ``case`` from a saved state so that a resumed run continues it.

    Renders the case for ``params`` (which must match the state's dynamics), runs
    blockMesh and decomposePar, then lays the reduced store and the restart folders in.
    Built beside ``case`` and renamed into place: an interruption leaves no half case.
    ``allow``: dynamics parameters that may differ (a lever bench continuing the state
    with another setting; the run is then no continuation of the saved one).
    Returns the restart time.
    """
    state_dir, case = Path(state_dir), Path(case)
    with _held(state_dir) as held:
        found = state_problems(held)  # before any byte is used
        if found:
            raise first_problem(state_dir, found, "nothing was restored")
        return _restore(held, state_dir, case, scene, params, allow)


@contextlib.contextmanager
def _held(state_dir: Path) -> Iterator[Path]:
    """``state_dir`` as the folder it is now: a path through an open descriptor of it
    (Linux ``/proc/self/fd``), so a save swapping a new state in meanwhile cannot mix the
    one verified here with the one read after; the folder's own path elsewhere."""
    try:
        fd = os.open(state_dir, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        yield state_dir  # not there, or not a folder: the check says what is wrong
        return
    try:
        held = Path(f"/proc/self/fd/{fd}")
        yield held if (held / STATE_FILE).is_file() else state_dir
    finally:
        os.close(fd)


def _restore(held: Path, state_dir: Path, case: Path, scene: Any, params: dict[str, Any],
             allow: Collection[str]) -> float:
    """:func:`restore_state` from a verified state, read through ``held``."""
    state = read_state(held)
    diff = mismatches(state["parameters"], params, allow)
    if diff:
        raise ParameterError("--resume", str(state_dir), "a state saved with the same "
                             "settings; these differ: " + "; ".join(diff))
    refdem = state_backend(state) == "refdem"
    if not refdem and state["n_ranks"] != params["np"]:
        raise ParameterError("np", params["np"], f"{state['n_ranks']} to resume from "
                             f"{state_dir} (its restart is decomposed that way)")
    if case.exists():
        raise HarnessError(f"{case} exists: restoring a saved state needs a new case folder")
    case.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=case.parent, prefix=f".{case.name}.restore-"))
    try:
        built = scene.render(params, tmp / "case")
        if not refdem:  # refdem builds its box from the parameters, on one process
            run_app(built, "blockMesh", progress=False)
            if params["np"] > 1:
                run_app(built, "decomposePar", ["-force"], progress=False)
        for item in (REDUCED, "postProcessing"):
            if (held / item).is_dir():
                shutil.copytree(held / item, built / item, dirs_exist_ok=True)
        for archive in restart_archives(held):
            with tarfile.open(archive, "r:xz") as tar:
                tar.extractall(built, filter="data")
        set_restart_inlet(built, params)  # a switched velocity reaches the restart too
        (built / RESTORED_FILE).write_text(json.dumps(
            {"state": str(state_dir), "restart_time_s": state["restart_time_s"],
             "exact": state["exact"], "saved_at": state["saved_at"]}) + "\n", encoding="utf-8")
        built.rename(case)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("restored %s from %s at t = %g s", case, state_dir, state["restart_time_s"])
    return float(state["restart_time_s"])


# the inlet's own entry in a U.air file (ASCII even in a binary-format field: only lists
# are raw, and they are read by their count, so the line may change length)
_INLET = re.compile(rb"(inletVelocity\s+uniform\s+\(\s*0\s+0\s+)([^)\s]+)(\s*\);)")


def set_restart_inlet(case: Path, params: dict[str, Any]) -> list[Path]:
    """Write ``params``' inlet velocity into the U.air of the time folder each part of
    ``case`` restarts from (the newest; the case's own and every ``processor*``).

    Why: DPMFoam reads the inlet's ``interstitialInletVelocity`` from the field of the
    time it starts at, not from ``0/``; re-rendering the dictionaries leaves a restored
    run at its old velocity. Found on the first 1.5 Umf run: switched from the 2.0 Umf
    state at 4.63 s, it ran on at 2.5 m/s (2.0 Umf) for 0.88 s. Only the newest folder
    changes (the older ones are what ran); a file already at the velocity is left
    byte-identical. Returns the files rewritten."""
    want = inlet_velocity(params)
    done: list[Path] = []
    for root in [case, *sorted(case.glob("processor[0-9]*"))]:
        times = [p for p in root.iterdir() if p.is_dir() and numeric_name(p.name)
                 and float(p.name) > 0] if root.is_dir() else []
        if not times:
            continue
        field = max(times, key=lambda p: float(p.name)) / "U.air"
        if not field.is_file():
            continue
        blob = field.read_bytes()
        m = _INLET.search(blob)
        if m is None:
            raise HarnessError(f"{field}: no 'inletVelocity uniform (0 0 w);' entry to set "
                               f"the inlet velocity {want:g} m/s in")
        if math.isclose(float(m.group(2)), want, rel_tol=1e-12):
            continue
        tmp = field.with_name(f".{field.name}.tmp")
        tmp.write_bytes(blob[:m.start(2)] + repr(want).encode() + blob[m.end(2):])
        tmp.replace(field)
        done.append(field)
        log.info("%s: inlet velocity %s -> %g m/s", field, m.group(2).decode(), want)
    return done


def refresh_case(scene: Any, params: dict[str, Any], case: Path) -> None:
    """Re-render the dictionaries into an existing case without touching its results
    (a resumed run picks up ``params``' end time; a lever bench its lever).

    The initial positions stay as they were: they describe how this run started.
    """
    keep = {Path("constant") / "kinematicCloudPositions"}
    with tempfile.TemporaryDirectory(dir=case.parent) as tmp:
        fresh = scene.render(params, Path(tmp) / "case")
        for src in fresh.rglob("*"):
            rel = src.relative_to(fresh)
            if src.is_file() and not (rel in keep and (case / rel).is_file()):
                dest = case / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dest)
                shutil.copymode(src, dest)
    set_restart_inlet(case, params)  # the restart's own field, not only 0/
