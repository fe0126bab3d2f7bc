"""A long bed run's committable state: resume it on a machine that has only the repository.

A reference run needs tens of hours of both cores, spread over sessions and machines; the
machine it runs on is not kept. What lets another machine continue it is small:

- ``restart-<processor>.tar.xz``: the newest reduced time folder of each processor, as the
  solver wrote it (gas fields, ``uniform/`` time state, and the lagrangian cloud with its
  collision records: the tangential overlaps of every contact, so the restart is the same
  computation as an uninterrupted run, not an approximation). ~3 MB for the paper bed.
- a case skeleton holding the reduced store so far, folded to stay a few MB however long
  the run gets: ``reduced/series.csv`` (every snapshot's scalars, unchanged),
  ``reduced/snap/<t>.npz`` where every full block of :data:`BLOCK_S` seconds of snapshots
  is one file of per-cell means with a ``weight`` (the snapshots it holds) and the block's
  first solid-fraction field for the snapshot figures, the pressure probes as
  :data:`PRESSURE_BLOCK_S` means in the solver's own ``postProcessing`` layout, the
  particles' vertical momentum per snapshot (the inertia term of the Δp balance), and
  ``state.json`` with the provenance (settings, OpenFOAM build, commit, wall time).

The skeleton reads like a case: :func:`dpmval.scenes.bed.collect.collect_bed` turns it into
Tables 4-5 directly (the report does so), and :func:`restore_state` renders the case anew,
meshes and decomposes it, then lays the skeleton and the restart folders into it, so that
``dpmval bed --resume`` continues from the committed time.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import shutil
import subprocess
import tarfile
import tempfile
import time
from collections.abc import Collection
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval.errors import HarnessError, ParameterError
from dpmval.foam.runner import run_app
from dpmval.metrics import bed as bm
from dpmval.outdir import write_atomic
from dpmval.scenes.bed.budget import BUDGET_FILE
from dpmval.scenes.bed.reduce import (
    PRESSURE_BLOCK_S,
    REDUCED,
    pressure_blocks,
    raw_roots,
    read_pressure,
    read_series,
    snapshot_files,
    time_name,
    written_times,
)

log = logging.getLogger(__name__)

STATE_VERSION = 1
STATE_FILE = "state.json"
# one archive per processor folder (restart-processor0.tar.xz, ...; restart-case.tar.xz for
# a serial case): each stays under 2 MB for the paper bed on 2 ranks
RESTART_PREFIX = "restart-"


def restart_archives(state_dir: Path) -> list[Path]:
    """A saved state's restart archives (none: not a resumable state)."""
    return sorted(Path(state_dir).glob(f"{RESTART_PREFIX}*.tar.xz"))


BLOCK_S = 0.1  # snapshots [k BLOCK_S, (k+1) BLOCK_S) fold into one weighted file
PRESSURE_PATCHES = (("pressureDrop", "p_bottom"), ("pressureTop", "p_top"))
MOMENTUM_FILE = "momentum.csv"
# dynamics settings a run switched half-way (``dpmval bed --resume --switch-setting``):
# [{"at_s", "changed": {name: [before, after]}, "recorded_at"}], in the reduced store
CHANGES_FILE = "settings_changes.json"
PARTICLE_ARRAYS = ("xyz", "U", "omega")  # a snapshot's particles: not kept in a state
# settings that change what is written or averaged, not the dynamics: a state saved with
# one value resumes a run asking for another
NEUTRAL_PARAMS = frozenset({"end_time", "average_start", "segment_time", "purge_write",
                            "keep_raw", "particle_store_interval", "field_average"})
RESTORED_FILE = "restored_from.json"  # in a case built by restore_state


def restart_key(case: Path) -> str:
    """What a case's cache key must add for how it was started: nothing for a fresh or an
    exactly restored case (the same computation as one uninterrupted run), the restart
    time for an approximate restart (a different computation from there on)."""
    path = case / RESTORED_FILE
    if not path.is_file():
        return ""
    info = json.loads(path.read_text())
    return "" if info.get("exact", True) else f":approximate-restart@{info['restart_time_s']}"


# the quick bed's tolerance against the reference run: the round-off noise of an ensemble,
# per quantity and time, kept with the reference run (dpmval.scenes.bed.regression)
NOISE_FILE = "regression_noise.csv"
# files about the run that a later save keeps
KEPT_FILES = (NOISE_FILE,)
STATE_ENV = "DPMVAL_STATE_DIR"  # more saved states to resume from, searched first
# the project's reference runs: their reduced stores ship in the package (the report reads
# them); their restart archives only in the repository (a clone resumes them)
REFERENCE_RUNS = "reference_runs"
REFERENCE_BED = "bed-u2umf"  # the reference bed run: 2.0 Umf, the paper's bed (docs/bed.md)
# collision records: the per-contact tangential overlap history an exact restart needs
RECORD_PREFIX = "collisionRecords"


def dynamics(params: dict[str, Any]) -> dict[str, Any]:
    """The parameters that decide the computation (all but :data:`NEUTRAL_PARAMS`)."""
    return {k: v for k, v in params.items() if k not in NEUTRAL_PARAMS}


def changed_settings(saved: dict[str, Any], wanted: dict[str, Any]
                     ) -> dict[str, list[Any]]:
    """``{name: [saved, wanted]}`` for every dynamics parameter that differs."""
    a, b = dynamics(saved), dynamics(wanted)
    return {k: [a.get(k), b.get(k)] for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


def mismatches(saved: dict[str, Any], wanted: dict[str, Any], allow: Collection[str] = ()
               ) -> list[str]:
    """``name: saved -> wanted`` for every dynamics parameter that differs, but ``allow``."""
    return [f"{k}: {v[0]!r} -> {v[1]!r}" for k, v in changed_settings(saved, wanted).items()
            if k not in allow]


def case_params(case: Path) -> dict[str, Any]:
    """The parameters a case was rendered with (``case.json``; a saved state keeps it)."""
    meta = json.loads((Path(case) / "case.json").read_text())
    return cast(dict[str, Any], meta.get("parameters", meta))


def block_of(t: float) -> int:
    return int(math.floor(t / BLOCK_S + 1e-6))


def _git_commit(start: Path) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=start, capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


# -- folding the reduced store ------------------------------------------------------------

def fold_snapshots(snaps: list[tuple[float, Path]], t_last: float, dest: Path) -> int:
    """Write ``snaps`` (reduced snapshot files, some maybe already folded) into ``dest``.

    Every block before the one holding ``t_last`` becomes one file of weighted means; the
    snapshots of that last block, which the run is still filling, are copied as they are
    (a later save folds them). Returns the number of files written.
    """
    dest.mkdir(parents=True, exist_ok=True)
    by_block: dict[int, list[tuple[float, Path]]] = {}
    for ts, path in snaps:
        if ts <= t_last + 1e-9:
            by_block.setdefault(block_of(ts), []).append((ts, path))
    last_block = block_of(t_last)  # still filling: folded by a later save
    written = 0
    for k, members in sorted(by_block.items()):
        if k >= last_block or (len(members) == 1 and _weight(members[0][1]) > 1):
            for _, path in members:  # an open block, or one already folded: as it is,
                with np.load(path) as z:  # less particle arrays (the restart has them)
                    kept = {k: z[k] for k in z.files if k not in PARTICLE_ARRAYS}
                    if len(kept) == len(z.files):
                        shutil.copyfile(path, dest / path.name)
                    else:
                        np.savez_compressed(dest / path.name, **kept)
                written += 1
            continue
        total = 0.0
        acc: dict[str, np.ndarray] = {}
        first_volume = None
        t_first, t_end = members[0][0], members[-1][0]
        for _, path in members:
            with np.load(path) as z:
                w = float(z["weight"]) if "weight" in z.files else 1.0
                if first_volume is None:
                    first_volume = np.asarray(z["snapshot_volume"] if "snapshot_volume"
                                              in z.files else z["volume"], np.float32)
                for name in ("volume", "count", "velocity"):
                    acc[name] = acc.get(name, 0.0) + w * np.asarray(z[name], float)
                total += w
        assert first_volume is not None  # set by the first of members (never empty)
        # (typed Any: some numpy stubs hold every value of a **dict to savez's
        # allow_pickle: bool as well)
        payload: dict[str, Any] = {name: (arr / total).astype(np.float32)
                                   for name, arr in acc.items()}
        payload.update(time=np.array(t_first), t_last=np.array(t_end),
                       weight=np.array(total), snapshot_volume=first_volume)
        np.savez_compressed(dest / f"{time_name(t_first)}.npz", **payload)
        written += 1
    return written


def _weight(path: Path) -> float:
    with np.load(path) as z:
        return float(z["weight"]) if "weight" in z.files else 1.0


def snapshot_momentum(snaps: list[tuple[float, Path]], particle_mass: float
                      ) -> list[tuple[float, float]]:
    """(t, vertical particle momentum) of every unfolded snapshot: m_p * sum of v_z."""
    out = []
    for ts, path in snaps:
        with np.load(path) as z:
            if "weight" in z.files:
                continue
            out.append((ts, particle_mass * float(np.sum(z["velocity"][:, 2]))))
    return out


def _write_probe(path: Path, t: np.ndarray, p: np.ndarray, note: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fh.write(f"# {note}\n# Time          \tareaAverage(p)\n")
        for ti, pi in zip(t, p, strict=True):
            fh.write(f"{ti:.9g}\t{pi:.9g}\n")


# -- saving --------------------------------------------------------------------------------

def restart_time(case: Path) -> float:
    """The newest time that is reduced and present (complete) on every processor."""
    series = read_series(case)
    done = {time_name(float(t)) for t in series["time"]}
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
    """Write ``case``'s committable state to ``dest`` (replaced atomically); returns the
    provenance written to ``dest/state.json``.

    ``exact=False`` leaves the collision records out (an approximate restart: every
    contact's tangential spring starts from zero), for measuring what they change.
    """
    case = Path(case).resolve()
    dest = Path(dest).resolve()
    params = case_params(case)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.name}.tmp-"))
    tmp.chmod(0o755)  # mkdtemp's 0700 would reach the repository and the wheel
    try:
        roots = raw_roots(case)
        t_restart = _copy_restart(case, roots, tmp / "raw")
        _write_skeleton(case, tmp, params, t_restart)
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
        previous = _read_state(dest) if (dest / STATE_FILE).is_file() else {}
        state = {
            "state_version": STATE_VERSION,
            "scene": "bed",
            "restart_time_s": t_restart,
            "exact": exact,
            "n_ranks": len(roots) if roots != [case] else 1,
            "wall_s": wall,
            "saved_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "dpmval_commit": _git_commit(Path(__file__).parent),
            "openfoam": _foam_build(case),
            "parameters": params,
            "settings_changes": read_changes(case),
            "sessions": previous.get("sessions", []) + [
                {"saved_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                 "restart_time_s": t_restart, "wall_s": wall, "note": note}],
            "restart_bytes": sum(a.stat().st_size for a in restart_archives(tmp)),
        }
        (tmp / STATE_FILE).write_text(json.dumps(state, indent=1, default=str) + "\n")
        shutil.copyfile(case / "case.json", tmp / "case.json")
        for name in KEPT_FILES:  # measured once about the run, not produced by a save
            if (dest / name).is_file():
                shutil.copyfile(dest / name, tmp / name)
        old = None
        if dest.exists():
            old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
            dest.rename(old)
        tmp.rename(dest)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("saved state of %s at t = %g s to %s (restart %.1f MB)", case, t_restart, dest,
             state["restart_bytes"] / 1e6)
    return state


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
                shutil.copytree(root / time_name(t), out / base / time_name(t))
            return t
        except (FileNotFoundError, shutil.Error):
            shutil.rmtree(out, ignore_errors=True)
            time.sleep(1.0)
    raise HarnessError(f"{case}: its restart folders kept changing while being saved; "
                       "pause the run (or let it finish a snapshot) and save again")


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


def spent_wall_s(case: Path) -> float:
    """Wall time spent on the run so far: the finished segments' total, plus the segment
    that started at ``running_since`` up to its solver log's last write. One rule for a
    segment still running (its log was written just now), one killed outright (SIGKILL,
    a lost node, the machine stopping: it never wrote its total, and its
    ``log.DPMFoam.running`` is left behind looking alive) and a state saved meanwhile."""
    path = case / REDUCED / "wall_s.json"
    if not path.is_file():
        return math.nan
    data = json.loads(path.read_text())
    total = float(data["wall_s"])
    since = data.get("running_since")
    if since:
        logs = [p.stat().st_mtime for p in case.glob("log.DPMFoam*")]
        total += max(0.0, max(logs, default=float(since)) - float(since))
    return total


def _foam_build(case: Path) -> str:
    for name in ("log.DPMFoam.running", "log.DPMFoam", "log.blockMesh"):
        path = case / name
        if path.is_file():
            with open(path, errors="replace") as fh:
                for line in fh:
                    if line.lstrip().startswith("Build"):
                        return line.split(":", 1)[1].strip()
    return "unknown"


def _read_state(dest: Path) -> dict[str, Any]:
    return json.loads((dest / STATE_FILE).read_text())


def _copy_rows_until(src: Path, dest: Path, t_last: float) -> None:
    """Copy a CSV whose first column is the time: its header and the rows to ``t_last``."""
    with open(src) as fin, open(dest, "w", newline="") as fout:
        rows = csv.reader(fin)
        w = csv.writer(fout)
        w.writerow(next(rows))
        for row in rows:
            if row and float(row[0]) <= t_last + 1e-9:
                w.writerow(row)


def _write_skeleton(case: Path, out: Path, params: dict[str, Any], t_last: float) -> None:
    red = out / REDUCED
    red.mkdir(parents=True)
    # one row per snapshot (the series; the momentum budget, if the run kept one): to t_last
    for name in ("series.csv", BUDGET_FILE):
        if (case / REDUCED / name).is_file():
            _copy_rows_until(case / REDUCED / name, red / name, t_last)
    snaps = snapshot_files(case)
    fold_snapshots(snaps, t_last, red / "snap")
    (red / "wall_s.json").write_text(json.dumps({"wall_s": spent_wall_s(case)}))
    if (case / REDUCED / CHANGES_FILE).is_file():
        shutil.copyfile(case / REDUCED / CHANGES_FILE, red / CHANGES_FILE)
    # the particles' vertical momentum per snapshot: kept rows plus the new snapshots
    m_p = float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    mom = dict(read_momentum(case))
    mom.update(snapshot_momentum(snaps, m_p))
    with open(red / MOMENTUM_FILE, "w") as fh:
        fh.write("time,momentum_z_Ns\n")
        for ts in sorted(mom):
            if ts <= t_last + 1e-9:
                fh.write(f"{time_name(ts)},{mom[ts]:.9g}\n")
    pressure = read_pressure(case)
    if pressure:
        sel = pressure["time"] <= t_last + 1e-9
        blocks = pressure_blocks({k: v[sel] for k, v in pressure.items()})
        for name, key in PRESSURE_PATCHES:
            _write_probe(out / "postProcessing" / name / "0" / "surfaceFieldValue.dat",
                         blocks["time"], blocks[key],
                         f"dpmval state: means over {PRESSURE_BLOCK_S:g} s of solver steps")


def read_changes(case: Path | str) -> list[dict[str, Any]]:
    """The dynamics settings a case (or a saved state) switched half-way, oldest first."""
    path = Path(case) / REDUCED / CHANGES_FILE
    return cast(list[dict[str, Any]], json.loads(path.read_text())) if path.is_file() else []


def settings_at(case: Path | str, t: float) -> dict[str, Any]:
    """The parameters a case (or a saved state) ran with at time ``t``: its own, with
    every switch made after ``t`` undone (a run's first 0.1 s had the settings it started
    with, whatever it was resumed with later)."""
    params = dict(case_params(Path(case)))
    for change in reversed(read_changes(case)):
        if float(change["at_s"]) > t:
            params.update({k: v[0] for k, v in change["changed"].items()})
    return params


def switched_settings(before: dict[str, Any], after: dict[str, Any],
                      allowed: Collection[str]) -> dict[str, list[Any]]:
    """The dynamics settings that differ between a run's parameters and the ones it is
    resumed with: ``{name: [before, after]}``; a ParameterError naming any not in
    ``allowed`` (a resumed run silently mixing two computations is the fault refused)."""
    refused = mismatches(before, after, allowed)
    if refused:
        raise ParameterError("--resume", "; ".join(refused),
                             "the run's own settings (or name each with --switch-setting "
                             "to continue with it from the restart time on)")
    return changed_settings(before, after)


def record_change(case: Path, at_s: float, changed: dict[str, list[Any]]) -> None:
    """Append a switch of settings at ``at_s`` to the case's reduced store (a saved
    state carries it, and its ``state.json`` lists it)."""
    if not changed:
        return
    rows = read_changes(case)
    rows.append({"at_s": at_s, "changed": changed,
                 "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    write_atomic(case / REDUCED / CHANGES_FILE, json.dumps(rows, indent=1, default=str) + "\n")
    log.info("%s: from t = %g s on with %s", case, at_s,
             ", ".join(f"{k} {v[0]!r} -> {v[1]!r}" for k, v in changed.items()))


def read_momentum(case: Path | str) -> list[tuple[float, float]]:
    """(t, vertical particle momentum) rows kept in ``reduced/momentum.csv`` (if any)."""
    path = Path(case) / REDUCED / MOMENTUM_FILE
    if not path.is_file():
        return []
    with open(path) as fh:
        return [(float(r["time"]), float(r["momentum_z_Ns"])) for r in csv.DictReader(fh)]


def momentum_series(case: Path | str, params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The particles' vertical momentum at every snapshot of a case or a saved state."""
    m_p = float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    rows = dict(read_momentum(case))
    rows.update(snapshot_momentum(snapshot_files(case), m_p))
    t = np.array(sorted(rows))
    return t, np.array([rows[k] for k in t])


# -- restoring -----------------------------------------------------------------------------

def reference_root() -> Path:
    """The package's folder of reference-run states."""
    return Path(str(resources.files("dpmval") / REFERENCE_RUNS))


def state_roots() -> list[Path]:
    """Where ``--resume`` looks for saved states: ``$DPMVAL_STATE_DIR``, then the
    package's reference runs."""
    extra = os.environ.get(STATE_ENV, "")
    return [Path(p) for p in extra.split(os.pathsep) if p] + [reference_root()]


def find_state(roots: list[Path], params: dict[str, Any], allow: Collection[str] = ()
               ) -> tuple[Path | None, list[str]]:
    """The saved state under ``roots`` whose dynamics match ``params`` but for ``allow``
    (newest restart time first), and for the nearest miss the parameters that differ."""
    best: tuple[float, Path] | None = None
    misses: list[str] = []
    for root in roots:
        if not root.is_dir():
            continue
        for sf in sorted(root.glob(f"*/{STATE_FILE}")):
            try:
                state = json.loads(sf.read_text())
            except (OSError, ValueError):
                continue
            diff = mismatches(state.get("parameters", {}), params, allow)
            if diff:
                if not misses or len(diff) < len(misses):
                    misses = diff
                continue
            if not restart_archives(sf.parent):
                continue
            if float(state["restart_time_s"]) > params["end_time"] + 1e-9:
                continue  # it is past the end asked for: a run from the start is what fits
            if best is None or state["restart_time_s"] > best[0]:
                best = (float(state["restart_time_s"]), sf.parent)
    return (best[1] if best else None), ([] if best else misses)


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
    state = _read_state(state_dir)
    diff = mismatches(state["parameters"], params, allow)
    if diff:
        raise ParameterError("--resume", str(state_dir), "a state saved with the same "
                             "settings; these differ: " + "; ".join(diff))
    if state["n_ranks"] != params["np"]:
        raise ParameterError("np", params["np"], f"{state['n_ranks']} to resume from "
                             f"{state_dir} (its restart is decomposed that way)")
    if case.exists():
        raise HarnessError(f"{case} exists: restoring a saved state needs a new case folder")
    case.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=case.parent, prefix=f".{case.name}.restore-"))
    try:
        built = scene.render(params, tmp / "case")
        run_app(built, "blockMesh", progress=False)
        if params["np"] > 1:
            run_app(built, "decomposePar", ["-force"], progress=False)
        for item in (REDUCED, "postProcessing"):
            if (state_dir / item).is_dir():
                shutil.copytree(state_dir / item, built / item, dirs_exist_ok=True)
        for archive in restart_archives(state_dir):
            with tarfile.open(archive, "r:xz") as tar:
                tar.extractall(built, filter="data")
        (built / RESTORED_FILE).write_text(json.dumps(
            {"state": str(state_dir), "restart_time_s": state["restart_time_s"],
             "exact": state["exact"], "saved_at": state["saved_at"]}) + "\n")
        built.rename(case)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("restored %s from %s at t = %g s", case, state_dir, state["restart_time_s"])
    return float(state["restart_time_s"])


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


def describe(state_dir: Path | str) -> str:
    """One paragraph on a saved state: time, wall, size, settings that differ from stock."""
    state = _read_state(Path(state_dir))
    size = sum(f.stat().st_size for f in Path(state_dir).rglob("*") if f.is_file())
    return (f"{state_dir}: t = {state['restart_time_s']:g} s "
            f"({'exact' if state['exact'] else 'approximate'} restart, "
            f"{state['n_ranks']} ranks), wall {state['wall_s'] / 3600:.2f} h, "
            f"{size / 1e6:.1f} MB, saved {state['saved_at']} at commit "
            f"{state['dpmval_commit'][:10]}, OpenFOAM {state['openfoam']}")


__all__ = ["save_state", "restore_state", "find_state", "restart_key", "state_roots",
           "reference_root", "describe", "fold_snapshots", "momentum_series", "dynamics",
           "mismatches"]
