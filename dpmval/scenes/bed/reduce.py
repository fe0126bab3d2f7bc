"""Reduce a bed run as it goes: each completed snapshot becomes a few compact arrays.

A 20 s run at 0.01 s writes 2000 snapshots of ~6 MB each (collision records, turbulence
and tracking fields the metrics never read). The reducer reads each snapshot once it is
complete (a later one was started, or the run ended), appends one row of scalars to
``reduced/series.csv``, writes ``reduced/snap/<time>.npz`` with the per-cell sums the maps
need (particle volume, count, velocity: a few tens of kB) and, every
``particle_store_interval``, float32 positions, velocities and angular velocities; then
it deletes the raw time folder, keeping only the newest complete one so the run can be
restarted (``startFrom latestTime``) with its fieldAverage state. After each poll the
reducer calls the hook its caller passed in (``on_poll``): the bed command passes the
live page's refresh (:mod:`dpmval.live`, which reads this module's store: scenes sit
below it and never import it).
"""

from __future__ import annotations

import io
import logging
import math
import shutil
import threading
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval import ast_guard
from dpmval.foam.readers import read_case_cloud, read_postprocessing
from dpmval.metrics import bed as bm
from dpmval.outdir import append_csv_row, appended_text, repair_appended
from dpmval.scenes.bed.budget import BUDGET_COLUMNS, BUDGET_FILE, BudgetReader, budget_row

ast_guard.install()  # the reducer thread runs beside the case's own (see ast_guard)

log = logging.getLogger(__name__)

#: what the reducer calls after each poll: (snapshots reduced, final poll)
PollHook = Callable[[int, bool], None]

SERIES_COLUMNS = ("time", "n_particles", "mass_kg", "mean_height_m", "max_height_m",
                  "E_pot_J", "E_kin_J", "E_conv_J", "E_gran_J", "E_rot_J", "E_tot_J")
REDUCED = "reduced"


def grid_of(params: dict[str, Any]) -> bm.Grid:
    """The blockMesh grid of the bed scene (x depth, y width, z height)."""
    return bm.Grid(lo=(-params["depth"] / 2, -params["width"] / 2, 0.0),
                   hi=(params["depth"] / 2, params["width"] / 2, params["height"]),
                   cells=(params["cells_depth"], params["cells_width"],
                          params["cells_height"]))


def time_name(t: float) -> str:
    return f"{t:.8g}"


def raw_roots(case: Path) -> list[Path]:
    procs = sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))
    return procs or [case]


def written_times(case: Path) -> list[float]:
    """Written times > 0 (of processor0 for a decomposed case, which may hold no particle)."""
    root = raw_roots(case)[0]
    out = []
    for child in root.iterdir():
        if child.is_dir() and not child.name.startswith("."):
            try:
                t = float(child.name)
            except ValueError:
                continue
            if t > 0:
                out.append(t)
    return sorted(out)


def reduce_snapshot(cloud: dict[str, np.ndarray], params: dict[str, Any],
                    grid: bm.Grid) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Scalars (a series row) and per-cell sums of one snapshot's cloud."""
    xyz, v, d = cloud["xyz"], cloud["U"], cloud["d"]
    m = bm.sphere_mass(d, params["particle_density"])
    inertia = bm.sphere_inertia(d, m)
    lmom = cloud.get("angularMomentum")
    omega = (lmom / np.asarray(inertia)[:, None] if lmom is not None and len(lmom)
             else np.zeros_like(v))
    e = bm.energies(xyz, v, omega, m, inertia, params["gravity"], grid)
    row = {"n_particles": float(len(xyz)), "mass_kg": float(np.sum(m)),
           "mean_height_m": bm.mean_height(xyz[:, 2]),
           "max_height_m": float(xyz[:, 2].max()) if len(xyz) else 0.0}
    row.update({f"{k}_J": e[k] for k in ("E_pot", "E_kin", "E_conv", "E_gran", "E_rot",
                                          "E_tot")})
    sums = bm.cell_sums(xyz, v, d, grid)
    arrays = {"volume": sums["volume"].astype(np.float32),
              "count": sums["count"].astype(np.float32),
              "velocity": sums["velocity"].astype(np.float32)}
    return row, {**arrays, "omega": omega}


class BedReducer:
    """Turns the raw snapshots of one case into ``<case>/reduced`` and deletes them."""

    def __init__(self, case: Path | str, params: dict[str, Any], *,
                 delete_raw: bool = True, on_poll: PollHook | None = None):
        self.case = Path(case)
        self.params = params
        self.grid = grid_of(params)
        self.out = self.case / REDUCED
        self.snap_dir = self.out / "snap"
        self.snap_dir.mkdir(parents=True, exist_ok=True)
        self.series_path = self.out / "series.csv"
        self.delete_raw = delete_raw
        self.done = self._reduced_times()
        self.solver_time = -math.inf
        self._lock = threading.Lock()
        # after each poll: (snapshots reduced, final) -> None (e.g. the live page)
        self.on_poll = on_poll
        self.budget = BudgetReader(self.case, params) if params["coupled"] else None

    # -- progress from the solver ------------------------------------------------------
    def on_time(self, t: float) -> None:
        """Runner callback: the solver started step ``t`` (so earlier writes are complete)."""
        self.solver_time = t

    def _store_particles(self, t: float) -> bool:
        every = self.params["particle_store_interval"]
        if every <= 0:
            return False
        k = round(t / every)
        return abs(t - k * every) < 0.5 * self.params["dt"]

    def _reduced_times(self) -> set[str]:
        """The snapshots ``series.csv`` has a whole row of."""
        return {time_name(float(t)) for t in read_series(self.case)["time"]}

    def reduce_time(self, t: float) -> None:
        name = time_name(t)
        if name in self.done:
            return
        cloud = self._read_cloud(t)
        budget = None
        if self.budget is not None:  # the momentum budget while the raw fields exist
            fz = float(cloud["f"][:, 2].sum()) if "f" in cloud and len(cloud["f"]) else 0.0
            budget = self.budget.at(t, fz)
        self.store(t, cloud, budget)

    def store(self, t: float, cloud: dict[str, np.ndarray],
              budget: dict[str, float] | None = None) -> None:
        """Write time ``t``'s snapshot from its cloud (``xyz``, ``U``, ``d``,
        ``angularMomentum``): ``snap/<t>.npz``, the series row, the budget row (a backend
        without raw folders, the reference CFD-DEM, calls this directly)."""
        name = time_name(t)
        if name in self.done:
            return
        row, payload = self._payload(t, cloud)
        self._store_snapshot(name, payload)
        append_csv_row(self.series_path, SERIES_COLUMNS,
                       [name] + [f"{row[c]:.9g}" for c in SERIES_COLUMNS[1:]])
        self.done.add(name)
        # after the series row: a cut between the two leaves a gap in coupling.csv, never
        # a duplicate
        if budget is not None:
            append_csv_row(self.out / BUDGET_FILE, BUDGET_COLUMNS, budget_row(budget, name))

    def _read_cloud(self, t: float) -> dict[str, np.ndarray]:
        """One written time's particles (with their forces where the budget needs them)."""
        with_f = self.params["collisions"] and not self.params["fixed_bed"]
        try:
            cloud = read_case_cloud(self.case, t, fields=("U", "d", "angularMomentum", "f")
                                    if with_f else ("U", "d", "angularMomentum"))
        except FileNotFoundError:  # no particle left anywhere: an empty snapshot
            cloud = {k: np.zeros((0, 3)) for k in ("xyz", "U", "angularMomentum")}
            cloud["d"] = np.zeros(0)
        return cloud

    def _payload(self, t: float, cloud: dict[str, np.ndarray]
                 ) -> tuple[dict[str, float], dict[str, np.ndarray]]:
        """A cloud's series row and snapshot arrays."""
        row, arrays = reduce_snapshot(cloud, self.params, self.grid)
        payload: dict[str, np.ndarray] = {
            "time": np.array(t), "volume": arrays["volume"], "count": arrays["count"],
            "velocity": arrays["velocity"]}
        if self._store_particles(t):
            payload.update(xyz=cloud["xyz"].astype(np.float32),
                           U=cloud["U"].astype(np.float32),
                           omega=arrays["omega"].astype(np.float32))
        return row, payload

    def _store_snapshot(self, name: str, payload: dict[str, np.ndarray]) -> None:
        tmp = self.snap_dir / f".{name}.tmp.npz"
        # (cast: mypy holds every value of a **dict to savez's allow_pickle: bool as well)
        np.savez_compressed(tmp, **cast("dict[str, Any]", payload))
        tmp.replace(self.snap_dir / f"{name}.npz")

    def _delete(self, t: float) -> None:
        for root in raw_roots(self.case):
            folder = root / time_name(t)
            if not folder.is_dir():
                matches = [p for p in root.iterdir() if p.is_dir() and _is_time(p.name, t)]
                folder = matches[0] if matches else folder
            if folder.is_dir():
                shutil.rmtree(folder, ignore_errors=True)

    def poll(self, final: bool = False) -> int:
        """Reduce every complete, unreduced snapshot; returns how many were reduced."""
        with self._lock:
            times = written_times(self.case)
            dt = self.params["dt"]
            complete = [t for t in times if final or t + 1.5 * dt <= self.solver_time]
            count = 0
            for t in complete:
                if time_name(t) not in self.done:
                    self.reduce_time(t)
                    count += 1
            if self.delete_raw and complete:
                keep = complete[-1]  # the restart point
                for t in complete[:-1]:
                    self._delete(t)
                if final:
                    for t in times:
                        if t != keep:
                            self._delete(t)
        if self.on_poll is not None:
            try:
                self.on_poll(count, final)
            except Exception as exc:  # a watcher must never stop the run
                log.warning("bed reducer: on_poll hook: %s", exc)
        return count

    def repair(self) -> list[str]:
        """Before a restart: what a kill, a full disk or a lost node can have left
        half-written in the store is dropped or redone, never read as data, with a log
        line each (returned too):

        - a reduced CSV's partial last row is cut (:func:`dpmval.outdir.repair_appended`);
        - a snapshot that does not open (truncated, zeros) is moved to
          ``reduced/damaged/``; if its raw folder is still there (the restart point) it
          is reduced again from it, else its maps lack that snapshot (its row stays);
        - a raw folder the reducer had reduced (its snapshot is there and whole) but whose
          row was cut is reduced again, so the run restarts from it and not earlier.
        """
        notes = []
        for path in sorted(self.out.glob("*.csv")):
            what = repair_appended(path)
            if what:
                notes.append(f"{path}: {what}")
        self.done = self._reduced_times()
        for tmp in self.snap_dir.glob(".*.tmp.npz"):  # a snapshot write that was cut
            tmp.unlink(missing_ok=True)
        raw = set(self._complete_raw())
        for t, path in snapshot_files(self.case):
            why = _unreadable(path)
            if why is None:
                continue
            name = time_name(t)
            aside = self.out / "damaged" / path.name
            aside.parent.mkdir(exist_ok=True)
            path.replace(aside)
            if name in raw and name in self.done:
                self._store_snapshot(name, self._payload(t, self._read_cloud(t))[1])
                notes.append(f"{path}: {why}: reduced again from its raw folder "
                             f"(the damaged file is in {aside.parent})")
            else:
                notes.append(f"{path}: {why}: moved to {aside.parent}; the maps lack this "
                             "snapshot (its raw folder is gone; its series row is kept)")
        for t in written_times(self.case):
            name = time_name(t)
            snap = self.snap_dir / f"{name}.npz"
            if name in raw and name not in self.done and snap.is_file() \
                    and _unreadable(snap) is None:
                self.reduce_time(t)
                notes.append(f"{self.series_path}: the row of {name} s was cut: reduced "
                             "again from its raw folder")
        for note in notes:
            log.warning("bed reducer: %s", note)
        return notes

    def _complete_raw(self) -> list[str]:
        """Time names whose raw folder exists on every processor."""
        roots = raw_roots(self.case)
        return [time_name(t) for t in written_times(self.case)
                if all((r / time_name(t)).is_dir() for r in roots)]

    def prepare_resume(self) -> float:
        """Before a restart: repair the store (:meth:`repair`), then drop raw folders
        newer than the newest reduced one.

        A folder newer than the last reduced snapshot may have been cut off mid-write
        by the interruption; restarting from the reduced one is always safe. Returns
        the restart time (0 when nothing was reduced).
        """
        self.repair()
        done = sorted(float(n) for n in self.done)
        restart = 0.0
        for t in sorted(written_times(self.case)):
            if done and t <= done[-1] + 1e-12 and time_name(t) in self.done:
                restart = t
        for t in written_times(self.case):
            if t > restart + 1e-12:
                self._delete(t)
        return restart


def _unreadable(path: Path) -> str | None:
    """Why a snapshot file would not load (None: it opens). Its zip directory sits at the
    end, so a truncated or zero-filled file fails here without reading every array."""
    try:
        with zipfile.ZipFile(path) as zf:
            zf.infolist()
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as exc:
        return f"does not open ({type(exc).__name__}: {exc})"
    return None


def _is_time(name: str, t: float) -> bool:
    try:
        return abs(float(name) - t) < 1e-9
    except ValueError:
        return False


class ReducerThread:
    """Polls a :class:`BedReducer` every ``every_s`` seconds while the solver runs."""

    def __init__(self, reducer: BedReducer, every_s: float = 5.0):
        self.reducer = reducer
        self.every_s = every_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="bed-reducer", daemon=True)
        self.error: BaseException | None = None

    def _loop(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                self.reducer.poll()
            except Exception as exc:  # keep the solver going; reported at the end
                log.warning("bed reducer: %s", exc)
                self.error = exc

    def __enter__(self) -> ReducerThread:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


# -- reading the reduced store back -------------------------------------------------------

def read_series(case: Path | str) -> dict[str, np.ndarray]:
    """``reduced/series.csv`` as sorted, de-duplicated column arrays."""
    path = Path(case) / REDUCED / "series.csv"
    if not path.is_file():
        return {c: np.zeros(0) for c in SERIES_COLUMNS}
    text = appended_text(path)  # a row still being written (or cut) is not data
    if text.count("\n") < 2:
        return {c: np.zeros(0) for c in SERIES_COLUMNS}
    data = np.genfromtxt(io.StringIO(text), delimiter=",", names=True, ndmin=1)
    t = np.asarray(data["time"], float)
    _, first = np.unique(np.round(t, 9), return_index=True)
    return {c: np.asarray(data[c], float)[first] for c in SERIES_COLUMNS}


def snapshot_files(case: Path | str) -> list[tuple[float, Path]]:
    snap = Path(case) / REDUCED / "snap"
    out = []
    for p in snap.glob("*.npz"):
        if not p.name.startswith("."):
            out.append((float(p.stem), p))
    return sorted(out)


# probe rows (every step) as 1 ms means (50 steps of 2e-5 s): what a saved state keeps, and
# the form every window statistic reads (:func:`read_pressure_blocks`)
PRESSURE_BLOCK_S = 1e-3


def read_pressure_blocks(case: Path | str, width: float = PRESSURE_BLOCK_S
                         ) -> dict[str, np.ndarray]:
    """:func:`read_pressure` as means over time blocks of ``width``: what window means and
    their SEs take, so that they weigh time, not rows. A case's rows are not evenly
    spaced in time: a case restored from a saved state holds the state's 1 ms means
    before its restart and one row per step after (measured on the reference run's case,
    1.0-3.37 s: the row mean 2221 Pa against the time mean 2306 Pa, the rows after 2.22 s
    outnumbering the earlier ones 20 to 1), and a gas-step switch changes the rows per
    second. A saved state's rows are these blocks, so a case and its state give the same
    statistics."""
    return pressure_blocks(read_pressure(case), width)


def pressure_blocks(p: dict[str, np.ndarray], width: float = PRESSURE_BLOCK_S
                    ) -> dict[str, np.ndarray]:
    """Probes already read (:func:`read_pressure`'s dict) as means over blocks of
    ``width`` ({} stays {})."""
    if not p:
        return p
    t, (pb, pt) = bm.block_means(p["time"], [p["p_bottom"], p["p_top"]], width)
    return {"time": t, "p_bottom": pb, "p_top": pt}


def read_pressure(case: Path | str) -> dict[str, np.ndarray]:
    """Inlet/outlet areaAverage(p) every step, stitched across restarts (kinematic p)."""
    case = Path(case)
    cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, key in (("pressureDrop", "p_bottom"), ("pressureTop", "p_top")):
        root = case / "postProcessing" / name
        files = []  # every restart writes a new file (<start>/x.dat or <start>/x_<t>.dat)
        if root.is_dir():
            for folder in root.iterdir():
                if folder.is_dir() and numeric_name(folder.name):
                    files += [(float(folder.name), f.stat().st_mtime, f)
                              for f in folder.glob("*.dat")]
        chunks = []
        for _, _, path in sorted(files, key=lambda x: (x[0], x[1])):
            frame = read_postprocessing(path)
            if frame.shape[1] >= 2 and len(frame):
                chunks.append((frame.iloc[:, 0].to_numpy(float),
                               frame.iloc[:, 1].to_numpy(float)))
        stitched = stitch_restarts(chunks)
        if stitched is not None:
            cols[key] = stitched
    return pair_probes(cols)


def stitch_restarts(chunks: list[tuple[np.ndarray, np.ndarray]]
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """One probe's (t, p) files in start order as one series: a restart rewrites
    everything from its start time, so a later file replaces what it overlaps."""
    t_all = np.zeros(0)
    p_all = np.zeros(0)
    for t, pv in chunks:
        if not len(t):
            continue
        keep = t_all < t[0] - 1e-12
        t_all = np.concatenate([t_all[keep], t])
        p_all = np.concatenate([p_all[keep], pv])
    return (np.round(t_all, 9), p_all) if len(t_all) else None


def pair_probes(cols: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """The inlet and outlet probes on the steps both hold ({} unless both are there)."""
    if len(cols) < 2:
        return {}
    (tb, pb), (tt, pt) = cols["p_bottom"], cols["p_top"]
    if np.array_equal(tb, tt) and (len(tb) < 2 or np.all(np.diff(tb) > 0)):
        return {"time": tb, "p_bottom": pb, "p_top": pt}  # the usual case: same steps
    common, ib, it = np.intersect1d(tb, tt, return_indices=True)
    return {"time": common, "p_bottom": pb[ib], "p_top": pt[it]}


def numeric_name(name: str) -> bool:
    try:
        float(name)
        return True
    except ValueError:
        return False
