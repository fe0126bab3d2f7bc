"""Saving a long bed run's state (``dpmval bed-state save``), atomically.

The state (:mod:`dpmval.scenes.bed.state` says what it holds) is written beside the old
one, in a hidden folder ``.<name>.tmp-<pid>-…`` next to it, listed in its manifest and
checked as a reader would check it (:mod:`dpmval.scenes.bed.verify`: every file against
the manifest, every archive read to its end); only then is it swapped in, in one step
(:func:`dpmval.outdir.replace_dir`). A save killed at any instant (SIGKILL, the machine
stopping) or failing on a full disk therefore leaves the previous state as it was and
verifying; its temporary is removed by the next save. A folder holds one state (a save
replaces it, never adds one), and only of the run it belongs to: a save refuses to put
another run's state (another velocity, other dynamics) over it.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import subprocess
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError, ParameterError
from dpmval.outdir import recover_dir, removed_on_failure, replace_dir
from dpmval.scenes.bed.fold import write_skeleton
from dpmval.scenes.bed.reduce import raw_roots, read_series, time_name, written_times
from dpmval.scenes.bed.scene import run_label
from dpmval.scenes.bed.state import (
    CODE_NAMES,
    KEPT_FILES,
    RECORD_PREFIX,
    REFDEM_DIR,
    REFDEM_FILE,
    RESTART_PREFIX,
    STATE_FILE,
    STATE_VERSION,
    case_backend,
    case_params,
    is_state,
    mismatches,
    read_changes,
    read_state,
    refdem_time,
    restart_archives,
    settings_at,
    spent_wall_s,
    state_backend,
)
from dpmval.scenes.bed.verify import (
    first_problem,
    require_state,
    restorable_problems,
    state_problems,
    write_state_manifest,
)

log = logging.getLogger(__name__)


def restart_time(case: Path) -> float:
    """The newest time that is reduced and present (complete) on every processor; for a
    refdem case the time of its restart file, which must be reduced."""
    series = read_series(case)
    done = {time_name(float(t)) for t in series["time"]}
    if case_backend(case) == "refdem":
        return _reduced_refdem_time(case, case / REFDEM_DIR / REFDEM_FILE, done)
    common: set[str] | None = None
    for root in raw_roots(case):
        names = {time_name(t) for t in written_times(root)}
        common = names if common is None else common & names
    ok = sorted(float(n) for n in (common or set()) if n in done)
    if not ok:
        raise HarnessError(f"{case}: no reduced time folder to save a restart from")
    return ok[-1]


def save_state(case: Path | str, dest: Path | str, *, exact: bool = True,
               note: str = "") -> dict[str, Any]:
    """Write ``case``'s committable state to ``dest``, replacing the state there in one
    step once the new one verifies; returns the provenance written to
    ``dest/state.json``. ``dest`` may hold only this run's state (see
    :func:`previous_state`).

    ``exact=False`` leaves the collision records out (an approximate restart: every
    contact's tangential spring starts from zero), for measuring what they change.

    A refdem case (:func:`~dpmval.scenes.bed.state.case_backend`) saves its one restart
    file as ``restart-refdem.tar.xz``, and its state says ``"backend": "refdem"``: only a
    refdem run resumes from it, and only into a folder of refdem states.
    """
    case = Path(case).resolve()
    dest = Path(dest).resolve()
    params = case_params(case)
    backend = case_backend(case)
    if backend == "refdem" and not exact:
        raise ParameterError("--approximate", str(case), "a DPMFoam case (a refdem restart "
                             "is exact or nothing: its contacts are in one file)")
    dest.parent.mkdir(parents=True, exist_ok=True)
    clean_temporaries(dest)
    previous = previous_state(dest, case, params, backend)
    tmp = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.name}.tmp-{os.getpid()}-"))
    tmp.chmod(0o755)  # mkdtemp's 0700 would reach the repository and the wheel
    with removed_on_failure(tmp):
        if backend == "refdem":
            roots = [case]
            t_restart = _copy_refdem_restart(case, tmp / "raw")
        else:
            roots = raw_roots(case)
            t_restart = _copy_restart(case, roots, tmp / "raw")
        write_skeleton(case, tmp, params, t_restart)
        for folder in sorted((tmp / "raw").iterdir()):
            name = folder.name if folder.name != "." else "case"
            with tarfile.open(tmp / f"{RESTART_PREFIX}{name}.tar.xz", "w:xz", preset=6) as tar:
                for path in sorted(folder.rglob("*")):
                    if not path.is_file():
                        continue
                    if not exact and path.name.startswith(RECORD_PREFIX):
                        empty_collision_records(path)
                    tar.add(path, arcname=str(path.relative_to(tmp / "raw")))
        shutil.rmtree(tmp / "raw")
        wall = spent_wall_s(case)
        state = {
            "state_version": STATE_VERSION,
            "scene": "bed",
            "backend": backend,
            "restart_time_s": t_restart,
            "exact": exact,
            "n_ranks": len(roots) if roots != [case] else 1,
            "wall_s": wall,
            "saved_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "dpmval_commit": _git_commit(Path(__file__).parent),
            "openfoam": _foam_build(case) if backend == "openfoam" else "not used (refdem)",
            "parameters": params,
            "settings_changes": read_changes(case),
            "sessions": previous.get("sessions", []) + [
                {"saved_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                 "restart_time_s": t_restart, "wall_s": wall, "note": note}],
            "restart_bytes": sum(a.stat().st_size for a in restart_archives(tmp)),
        }
        (tmp / STATE_FILE).write_text(json.dumps(state, indent=1, default=str) + "\n",
                                      encoding="utf-8")
        shutil.copyfile(case / "case.json", tmp / "case.json")
        for name in KEPT_FILES:  # measured once about the run, not produced by a save
            if (dest / name).is_file():
                shutil.copyfile(dest / name, tmp / name)
        write_state_manifest(tmp)
        found = state_problems(tmp) + restorable_problems(tmp)  # read back from the disk
        if found:
            raise first_problem(tmp, found, "the new state was not swapped in; the "
                                "previous one is as it was")
        _sync_dir(tmp)
        old = replace_dir(tmp, dest)
        _sync_dir(dest.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    log.info("saved state of %s at t = %g s to %s (restart %.1f MB)", case, t_restart, dest,
             state["restart_bytes"] / 1e6)
    return state



def previous_state(dest: Path, case: Path, params: dict[str, Any],
                   backend: str = "openfoam") -> dict[str, Any]:
    """The state a save into ``dest`` replaces ({} if none), after checking that it may:
    it must be this run's (the same code, the same velocity label, and the dynamics the
    case had at the state's time: a switch the run made later, e.g. of the gas step, is
    the same run), and the files a save keeps from it must verify (they are copied into
    the new one)."""
    if not is_state(dest):
        if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
            raise ParameterError("--to", str(dest), "a new folder or a saved state's (this "
                                 "one holds something else, which a save would replace)")
        return {}
    if (dest / "manifest.json").is_file():  # a state saved before manifests: not checked
        require_state(dest, restart=False, hint="restore it (git checkout) or remove it, "
                      "then save again; nothing was written")
    old = read_state(dest)
    if state_backend(old) != backend:
        raise ParameterError("--to", str(dest), f"a folder for this {CODE_NAMES[backend]} "
                             f"run's state (it holds a {CODE_NAMES[state_backend(old)]} "
                             "run's: the two codes' states are kept apart)")
    old_params = old.get("parameters", {})
    label, old_label = run_label(params), run_label(old_params)
    diff = mismatches(old_params, settings_at(case, float(old["restart_time_s"])))
    if label != old_label or diff:
        why = (f"the {old_label} run's" if label != old_label
               else "a state of other dynamics (" + "; ".join(diff[:3]) + ")")
        raise ParameterError("--to", str(dest), f"a folder for this {label} run's state "
                             f"(it holds {why}; the default is reference_runs/bed-{label})")
    return old


def clean_temporaries(dest: Path) -> None:
    """Put back a state a cut fallback swap left aside (:func:`dpmval.outdir.recover_dir`)
    and remove the temporaries of saves into ``dest`` whose process is gone."""
    if recover_dir(dest):
        log.warning("%s: the previous state was put back (a save was cut mid-swap)", dest)
    for tmp in dest.parent.glob(f".{dest.name}.*"):
        parts = tmp.name[len(dest.name) + 2:].split("-")
        if tmp.is_dir() and parts[0] in ("tmp", "old") and len(parts) > 1 \
                and not _alive(parts[1]):
            shutil.rmtree(tmp, ignore_errors=True)
            log.info("removed %s (left by a save that did not finish)", tmp)


def _alive(pid: str) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True  # another user's process: alive
    return True


def _sync_dir(path: Path) -> None:
    """Flush a folder's entries (the files in it are flushed by their manifest)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def seal_state(state_dir: Path, force: bool = False) -> dict[str, dict[str, Any]]:
    """Write the manifest of a state saved without one, once it restores (every
    archive read to its end, every snapshot loaded: :func:`restorable_problems`).

    A state whose manifest is there and verifies is left as it is; one whose manifest is
    there but does not verify is refused (a damaged file must not be vouched for) unless
    ``force`` (after a deliberate change to a file of the state)."""
    state_dir = Path(state_dir)
    if not is_state(state_dir):
        raise ParameterError("dir", str(state_dir), f"a saved state folder (with {STATE_FILE})")
    found = restorable_problems(state_dir)
    if found:
        raise first_problem(state_dir, found, "not sealed")
    if (state_dir / "manifest.json").is_file() and not force:
        found = state_problems(state_dir)
        if found:
            raise first_problem(state_dir, found, "not sealed: the manifest is left as it "
                                "is (--force rewrites it, if the change was meant)")
        return {}
    listed = write_state_manifest(state_dir)
    log.info("sealed %s: %d files", state_dir, len(listed))
    return listed


def reseal(state_dir: Path, changed: list[str]) -> None:
    """Rewrite a state's manifest after a deliberate change to the files ``changed``
    (``dpmval bed-state noise`` adds one): every other file must verify first."""
    found = [p for p in state_problems(state_dir) if p[0] not in changed]
    if found:
        raise first_problem(state_dir, found, "the manifest was not rewritten")
    write_state_manifest(state_dir)


def _copy_restart(case: Path, roots: list[Path], out: Path, tries: int = 5) -> float:
    """Copy the restart folders of every processor; returns their time.

    The case may be running: its reducer deletes a restart folder once a newer snapshot is
    complete, so a folder vanishing mid-copy means a newer one is there: take that.
    """
    for _ in range(tries):
        t = restart_time(case)
        try:
            for root in roots:
                base = root.name if root != case else "."
                _copy_folder(root / time_name(t), out / base / time_name(t))
            return t
        except FileNotFoundError:
            shutil.rmtree(out, ignore_errors=True)
            time.sleep(1.0)
    raise HarnessError(f"{case}: its restart folders kept changing while being saved; "
                       "pause the run (or let it finish a snapshot) and save again")


def _copy_refdem_restart(case: Path, out: Path) -> float:
    """Copy a refdem case's restart file into ``out/refdem/``; returns its time.

    The runner replaces the file (write-then-rename) at every write time: the copy is one
    whole file, old or new; its own time is read from the copy, and must be reduced."""
    target = out / REFDEM_DIR / REFDEM_FILE
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(case / REFDEM_DIR / REFDEM_FILE, target)
    return _reduced_refdem_time(case, target, {time_name(float(x)) for x in
                                               read_series(case)["time"]})


def _reduced_refdem_time(case: Path, path: Path, done: set[str]) -> float:
    """The time of the refdem restart file ``path`` of ``case``, which must be reduced
    (a restart the store has no snapshot of would resume a run with a gap)."""
    t = refdem_time(path)
    if time_name(t) not in done:
        raise HarnessError(f"{case}: its refdem restart (t = {t:g} s) is not reduced yet; "
                           "save again once the run has written a snapshot")
    return t


def _copy_folder(src: Path, dst: Path) -> None:
    """``shutil.copytree``, but the first error is raised as it is: a vanished source
    stays a FileNotFoundError, a full disk keeps its errno (copytree gathers both into
    one ``shutil.Error``)."""
    for path in sorted(src.rglob("*")):
        target = dst / path.relative_to(src)
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
    dst.mkdir(parents=True, exist_ok=True)


def empty_collision_records(path: Path) -> None:
    """Rewrite a binary ``*CompactField`` collision-record file with no record per particle.

    DPMFoam must read the files (``MUST_READ``), so an approximate restart keeps them with
    every particle's list empty: offsets all 0 and no data, as if no contact had history.
    """
    data = path.read_bytes()
    start = data.index(b"\n", data.index(b"// * * *"))
    body = data[start:]
    k = body.index(b"(")
    n = int(body[:k].split()[-1])  # particles + 1 offsets, int32 (label=32)
    path.write_bytes(data[:start] + b"\n\n\n" + str(n).encode() + b"\n(" + b"\0" * (4 * n)
                     + b")\n0()\n\n\n// " + b"*" * 73 + b" //\n")


def _foam_build(case: Path) -> str:
    for name in ("log.DPMFoam.running", "log.DPMFoam", "log.blockMesh"):
        path = case / name
        if path.is_file():
            with open(path, encoding="utf-8", errors="replace") as fh:
                for line in fh:
                    if line.lstrip().startswith("Build"):
                        return line.split(":", 1)[1].strip()
    return "unknown"


def _git_commit(start: Path) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=start, capture_output=True,
                             text=True, encoding="utf-8", timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"
