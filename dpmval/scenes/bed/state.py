"""A long bed run's committable state: what it holds, whose settings, where states live.

A reference run needs tens of hours of both cores, spread over sessions and machines; the
machine it runs on is not kept. What lets another machine continue it is small:

- ``restart-<processor>.tar.xz``: the newest reduced time folder of each processor, as the
  solver wrote it (gas fields, ``uniform/`` time state, and the lagrangian cloud with its
  collision records: the tangential overlaps of every contact, so the restart is the same
  computation as an uninterrupted run, not an approximation). ~3 MB for the paper bed.
- a case skeleton holding the reduced store so far, folded to stay a few MB however long
  the run gets (:mod:`dpmval.scenes.bed.fold`): ``reduced/series.csv`` (every snapshot's
  scalars, unchanged), ``reduced/snap/<t>.npz`` (per-cell means of each full block of
  snapshots), the pressure probes as block means in the solver's own ``postProcessing``
  layout, the particles' vertical momentum per snapshot (the inertia term of the Δp
  balance), and ``state.json`` with the provenance (settings, OpenFOAM build, commit, wall
  time).
- ``manifest.json``: the size and SHA-256 of every other file (:mod:`dpmval.manifest`),
  so that nothing reads a damaged state (:mod:`dpmval.scenes.bed.verify`).

The skeleton reads like a case: :func:`dpmval.scenes.bed.collect.collect_bed` turns it into
Tables 4-5 directly (the report does so). :mod:`dpmval.scenes.bed.save` writes a state
(atomically: beside the old one, swapped in once it verifies),
:mod:`dpmval.scenes.bed.restore` finds the one ``dpmval bed --resume`` continues and lays
it into a new case. This module holds what they share: the layout's names, which settings
a state must share with the run resuming it, the switches a run made, and where states
live.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import time
from collections.abc import Collection
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval.errors import ParameterError
from dpmval.metrics import bed as bm
from dpmval.outdir import write_atomic
from dpmval.scenes.bed.reduce import REDUCED, snapshot_files

log = logging.getLogger(__name__)

STATE_VERSION = 1
STATE_FILE = "state.json"
# one archive per processor folder (restart-processor0.tar.xz, ...; restart-case.tar.xz for
# a serial case): each stays under 2 MB for the paper bed on 2 ranks
RESTART_PREFIX = "restart-"


# the reference CFD-DEM's restart (dpmval.execution.refdem_bed writes it at every write
# time, after the snapshot): the exact state of its particles, contacts and gas, one file.
# A state saved from a refdem case holds it as restart-refdem.tar.xz and says
# "backend": "refdem" in its state.json (a state without the key is DPMFoam's)
REFDEM_DIR = "refdem"
REFDEM_FILE = "state.npz"
CODE_NAMES = {"openfoam": "DPMFoam", "refdem": "refdem"}  # what a message calls each


def case_backend(case: Path | str) -> str:
    """Which code a case's restart is of: ``refdem`` when it holds the reference CFD-DEM's
    restart file, else ``openfoam`` (DPMFoam's processor time folders)."""
    return "refdem" if (Path(case) / REFDEM_DIR / REFDEM_FILE).is_file() else "openfoam"


def state_backend(state: dict[str, Any]) -> str:
    """The code a saved state (its ``state.json``) continues: DPMFoam unless it says."""
    return str(state.get("backend", "openfoam"))


def refdem_time(path: Path | str | Any) -> float:
    """The simulated time of a refdem restart file (a path or an open binary file)."""
    with np.load(path) as z:
        return float(z["t"])


def restart_archives(state_dir: Path) -> list[Path]:
    """A saved state's restart archives (none: not a resumable state)."""
    return sorted(Path(state_dir).glob(f"{RESTART_PREFIX}*.tar.xz"))


MOMENTUM_FILE = "momentum.csv"
# dynamics settings a run switched half-way (``dpmval bed --resume --switch-setting``):
# [{"at_s", "changed": {name: [before, after]}, "recorded_at"}], in the reduced store
CHANGES_FILE = "settings_changes.json"
# settings that change what is written or averaged, not the dynamics: a state saved with
# one value resumes a run asking for another
NEUTRAL_PARAMS = frozenset({"end_time", "average_start", "segment_time", "purge_write",
                            "keep_raw", "particle_store_interval", "field_average",
                            "stop_window_s"})
RESTORED_FILE = "restored_from.json"  # in a case built by restore_state


def restart_key(case: Path) -> str:
    """What a case's cache key must add for how it was started: nothing for a fresh or an
    exactly restored case (the same computation as one uninterrupted run), the restart
    time for an approximate restart (a different computation from there on)."""
    path = case / RESTORED_FILE
    if not path.is_file():
        return ""
    info = json.loads(path.read_text(encoding="utf-8"))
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
    meta = json.loads((Path(case) / "case.json").read_text(encoding="utf-8"))
    return cast(dict[str, Any], meta.get("parameters", meta))


def read_state(dest: Path) -> dict[str, Any]:
    return json.loads((dest / STATE_FILE).read_text(encoding="utf-8"))



def read_changes(case: Path | str) -> list[dict[str, Any]]:
    """The dynamics settings a case (or a saved state) switched half-way, oldest first."""
    path = Path(case) / REDUCED / CHANGES_FILE
    if not path.is_file():
        return []
    return cast(list[dict[str, Any]], json.loads(path.read_text(encoding="utf-8")))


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


def spent_wall_s(case: Path) -> float:
    """Wall time spent on the run so far: the finished segments' total, plus the segment
    that started at ``running_since`` up to its solver log's last write. One rule for a
    segment still running (its log was written just now), one killed outright (SIGKILL,
    a lost node, the machine stopping: it never wrote its total, and its
    ``log.DPMFoam.running`` is left behind looking alive) and a state saved meanwhile."""
    path = case / REDUCED / "wall_s.json"
    if not path.is_file():
        return math.nan
    data = json.loads(path.read_text(encoding="utf-8"))
    total = float(data["wall_s"])
    since = data.get("running_since")
    if since:
        logs = [p.stat().st_mtime for p in case.glob("log.DPMFoam*")]
        total += max(0.0, max(logs, default=float(since)) - float(since))
    return total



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



def read_momentum(case: Path | str) -> list[tuple[float, float]]:
    """(t, vertical particle momentum) rows kept in ``reduced/momentum.csv`` (if any)."""
    path = Path(case) / REDUCED / MOMENTUM_FILE
    if not path.is_file():
        return []
    with open(path, encoding="utf-8") as fh:
        return [(float(r["time"]), float(r["momentum_z_Ns"])) for r in csv.DictReader(fh)]


def momentum_series(case: Path | str, params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The particles' vertical momentum at every snapshot of a case or a saved state."""
    m_p = float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    rows = dict(read_momentum(case))
    rows.update(snapshot_momentum(snapshot_files(case), m_p))
    t = np.array(sorted(rows))
    return t, np.array([rows[k] for k in t])


# -- where states live --------------------------------------------------------------------

def reference_root() -> Path:
    """The package's folder of reference-run states."""
    return Path(str(resources.files("dpmval") / REFERENCE_RUNS))


def state_roots() -> list[Path]:
    """Where ``--resume`` looks for saved states: ``$DPMVAL_STATE_DIR``, then the
    package's reference runs."""
    extra = os.environ.get(STATE_ENV, "")
    return [Path(p) for p in extra.split(os.pathsep) if p] + [reference_root()]


def is_state(folder: Path) -> bool:
    """A saved state's folder: it holds ``state.json``; a hidden folder (a save's
    temporary, or the previous state a save is swapping out) never is one."""
    return not folder.name.startswith(".") and (folder / STATE_FILE).is_file()


def state_dirs(roots: list[Path]) -> list[Path]:
    """Every saved state directly under ``roots``, in order."""
    return [d for root in roots if root.is_dir() for d in sorted(root.iterdir())
            if d.is_dir() and is_state(d)]


def describe(state_dir: Path | str) -> str:
    """One paragraph on a saved state: time, wall, size, settings that differ from stock."""
    state = read_state(Path(state_dir))
    size = sum(f.stat().st_size for f in Path(state_dir).rglob("*") if f.is_file())
    code = ("refdem" if state_backend(state) == "refdem"
            else f"{state['n_ranks']} ranks")
    return (f"{state_dir}: t = {state['restart_time_s']:g} s "
            f"({'exact' if state['exact'] else 'approximate'} restart, "
            f"{code}), wall {state['wall_s'] / 3600:.2f} h, "
            f"{size / 1e6:.1f} MB, saved {state['saved_at']} at commit "
            f"{state['dpmval_commit'][:10]}, OpenFOAM {state['openfoam']}")

