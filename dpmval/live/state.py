"""What the live page and the terminal table show, computed from a case's reduced store.

Only the store is read (``reduced/series.csv``, the newest ``reduced/snap/*.npz``, the
pressure function objects, ``reduced/wall_s.json``, ``case.json``): it is what a run
leaves on a SLURM node's shared file system, and what survives an interruption.

Wall time per simulated second comes from the snapshots' file times: the reducer writes
each ``snap/<t>.npz`` within seconds of the solver writing time ``t`` (it polls every
5 s, so a fast run's snapshots arrive in bunches), so Σ Δ file time / Σ Δ t over the
newest ``RATE_INTERVALS`` snapshot intervals is the current speed; an interval longer
than 3 x the median + 60 s (a resume, a queue wait) is left out.
``wall_s.json`` (the wall time of the run so far, :func:`wall_so_far`) is the fallback for
a case whose file times were lost in a copy.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.foam.runner import duration
from dpmval.live.pressure import PressureTail
from dpmval.live.stats import window_stats
from dpmval.metrics import bed as bm
from dpmval.metrics.stationarity import projected_end, stationary_window
from dpmval.scenes.bed.collect import bed_weight_pa, read_stopped
from dpmval.scenes.bed.outputs import paper_setup, paper_values
from dpmval.scenes.bed.reduce import (
    REDUCED,
    SERIES_COLUMNS,
    grid_of,
    read_series,
    snapshot_files,
)
from dpmval.scenes.bed.state import read_changes

RATE_INTERVALS = 20
GAP_FACTOR, GAP_MIN_S = 3.0, 60.0  # an interval > 3 x the median + 60 s is a stop
STALL_FACTOR = 3.0      # no snapshot for 3 expected intervals: not running
STALL_MIN_S = 300.0     # ... and never sooner than 5 min (a restart, a slow first write)
MAX_SERIES_ROWS = 5000  # rows embedded in the page (20 s at 0.01 s is 2000)
BED_SCENES = ("bed", "bed-overlap")
FLOAT_DIGITS = 9        # series.csv keeps 9 significant digits; the page's JSON too


@dataclass
class LiveState:
    """``data``: JSON-able numbers of the page; ``solid_fraction``: the newest map."""

    data: dict[str, Any]
    solid_fraction: np.ndarray | None


def resolve_case(path: Path | str) -> Path:
    """The case folder: ``path`` itself, ``path/case``, or the one ``path/*/case``."""
    path = Path(path)
    for cand in (path, path / "case"):
        if (cand / "case.json").is_file():
            return cand
    found = sorted(p.parent for p in path.glob("*/case/case.json")) if path.is_dir() else []
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise ParameterError("DIR", str(path), "one case folder; this holds "
                             + ", ".join(str(p) for p in found))
    raise ParameterError("DIR", str(path), "a bed case folder (with case.json)")


def load_params(case: Path) -> dict[str, Any]:
    try:
        meta = json.loads((case / "case.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ParameterError("DIR", str(case), f"a readable case.json ({exc})") from None
    if meta.get("scene") not in BED_SCENES or "parameters" not in meta:
        raise ParameterError("DIR", str(case), f"a bed case (case.json scene is "
                             f"{meta.get('scene')!r})")
    return meta["parameters"]


def _plain(a: np.ndarray) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in np.asarray(a, float).tolist()]


def _round(a: np.ndarray) -> list[float | None]:
    return [float(f"{v:.{FLOAT_DIGITS}g}") if math.isfinite(v) else None for v in a]


def wall_rate(snaps: list[tuple[float, Path]], t_solver: float = math.nan,
              beat: float = math.nan, solver_start: float = math.inf) -> tuple[float, float]:
    """(wall s per simulated s now, file time of the newest snapshot) from file times.

    The interval still open (from the newest snapshot to the solver's last step,
    ``t_solver`` at file time ``beat``) counts too when the running solver started
    before that snapshot (``solver_start``, the start time of the newest probe file: no
    restart, so no pause, inside it), so a run that slowed down shows it before its next
    snapshot.
    """
    if not snaps:
        return math.nan, math.nan
    recent = snaps[-(RATE_INTERVALS + 1):]
    times = np.array([t for t, _ in recent])
    mtimes = np.array([p.stat().st_mtime for _, p in recent])
    is_open = (t_solver > times[-1] and beat > mtimes[-1]
               and solver_start < times[-1] - 1e-9)
    if is_open:
        times, mtimes = np.append(times, t_solver), np.append(mtimes, beat)
    dt, dw = np.diff(times), np.diff(mtimes)
    ok = dt > 0
    if ok.any():  # a resume gap or a queue wait is not the run's speed
        ok &= dw <= GAP_FACTOR * float(np.median(dw[ok])) + GAP_MIN_S
        ok[-1] |= is_open
    span = float(dt[ok].sum())
    rate = float(dw[ok].sum()) / span if span > 0 and dw[ok].sum() > 0 else math.nan
    return rate, float(mtimes[-1])


def last_invocation(case: Path) -> dict[str, float]:
    """Where and when the newest ``dpmval bed`` invocation on the case started
    (``restart_s``: the simulated time it restarted from, 0 for a fresh run; ``since``:
    its unix start), from ``reduced/wall_s.json``; NaN where a case predates them."""
    try:
        meta = json.loads((case / REDUCED / "wall_s.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = {}
    def num(key: str) -> float:
        try:
            return float(meta[key])
        except (KeyError, TypeError, ValueError):
            return math.nan
    since = num("running_since")
    return {"restart_s": num("restart_s"),
            "since": since if math.isfinite(since) else num("resumed_at")}


def rate_since_restart(snaps: list[tuple[float, Path]], run: dict[str, float],
                       t_solver: float = math.nan, beat: float = math.nan,
                       solver_start: float = math.inf) -> float:
    """Wall s per simulated s of the newest invocation: :func:`wall_rate` over the
    snapshots it wrote (after its restart). The ones before were written by another run,
    or all at once by a restore (``dpmval bed-state``), so their file times say nothing
    of this run's speed: counted in, a resumed run stopped after 10 snapshots read
    17 s per simulated second for a run at 2.6 h. A case without a restart record is
    measured over all its snapshots, as before."""
    restart = run["restart_s"]
    if math.isfinite(restart):
        snaps = [(t, p) for t, p in snaps if t > restart + 1e-9]
    return wall_rate(snaps, t_solver, beat, solver_start)[0]


def interval_means(t_snap: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mean of the per-step ``x`` over each snapshot interval (t_{i-1}, t_i] (NaN: none)."""
    if not len(t) or not len(t_snap):
        return np.full(len(t_snap), math.nan)
    cs = np.concatenate([[0.0], np.cumsum(x)])
    hi = np.searchsorted(t, t_snap + 1e-12, side="right")
    lo = np.concatenate([[0], hi[:-1]])
    n = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (cs[hi] - cs[lo]) / np.maximum(n, 1), math.nan)


def _status(t_last: float, params: dict[str, Any], rate: float, newest: float,
            beat: float, now: float, n: int) -> tuple[str, str]:
    """running | finished | stalled | waiting, and why.

    The pressure probes are appended every step, so their file time is the solver's
    heartbeat (a step takes seconds at most, even on crowded cores); without them the
    snapshots' rhythm is the clue.
    """
    if n and t_last >= params["end_time"] - 0.5 * params["dt"]:
        return "finished", f"reached end_time = {params['end_time']:g} s"
    if math.isfinite(beat):
        age = _age(now, beat)
        if age <= STALL_MIN_S:
            return "running", (f"last step {age:.0f} s ago" if n else
                               "solver running; no snapshot reduced yet")
        return ("stalled", f"no solver step for {duration(age)}: interrupted, or waiting "
                "in a queue")
    if n == 0:
        return "waiting", "no snapshot reduced yet"
    age = _age(now, newest)
    expected = rate * params["write_interval"] if math.isfinite(rate) else math.nan
    limit = max(STALL_FACTOR * expected, STALL_MIN_S) if math.isfinite(expected) else STALL_MIN_S
    if age <= limit:
        return "running", f"last snapshot {age:.0f} s ago"
    return "stalled", (f"no new snapshot for {duration(age)} (expected every "
                       f"{duration(expected)}): interrupted, or waiting in a queue")


def wall_so_far(case: Path, status: str, beat: float, now: float) -> float:
    """Wall time of the run so far from ``reduced/wall_s.json`` (NaN without it).

    ``wall_s`` is the total of finished invocations; ``running_since`` (unix time), when
    present, is the start of one that has not finished: it counts up to now while the
    run goes, and up to its last solver step when it was interrupted.
    """
    try:
        meta = json.loads((case / REDUCED / "wall_s.json").read_text(encoding="utf-8"))
        wall = float(meta["wall_s"])
        since = float(meta["running_since"]) if meta.get("running_since") else math.nan
    except (OSError, ValueError, KeyError, TypeError):
        return math.nan
    if math.isfinite(since):
        end = now if status == "running" else (beat if math.isfinite(beat) else since)
        wall += max(end - since, 0.0)
    return wall


def _age(now: float, mtime: float) -> float:
    """Seconds since a file time (>= 0: a file server's clock may run a little ahead)."""
    return max(now - mtime, 0.0) if math.isfinite(mtime) else math.nan


def since_text(d: dict[str, Any]) -> str:
    """' since the restart at t = 4.63 s' when the rate is a resumed run's own."""
    t = d.get("rate_since_s")
    return f" (since the restart at t = {t:.6g} s)" if t else ""


def ago(s: float) -> str:
    """'3 min ago', or '–' when unknown."""
    return f"{duration(s)} ago" if s is not None and math.isfinite(s) else "–"


def live_state(case: Path | str, params: dict[str, Any] | None = None,
               pressure: PressureTail | None = None, now: float | None = None) -> LiveState:
    """Every number of the page, from the reduced store (and the pressure probes) only."""
    case = Path(case)
    params = params if params is not None else load_params(case)
    pressure = pressure if pressure is not None else PressureTail(case)
    now = time.time() if now is None else now
    series = read_series(case)
    t = series["time"]
    n = len(t)
    t_last = float(t[-1]) if n else 0.0
    snaps = snapshot_files(case)
    p = pressure.read()
    t_solver = float(p["time"][-1]) if p else t_last  # the step the solver is at
    run = last_invocation(case)
    rate = rate_since_restart(snaps, run, t_solver, pressure.mtime, pressure.start)
    newest = snaps[-1][1].stat().st_mtime if snaps else math.nan
    status, why = _status(t_last, params, rate, newest, pressure.mtime, now, n)
    wall_total = wall_so_far(case, status, pressure.mtime, now)
    if not math.isfinite(rate) and math.isfinite(run["since"]):
        # fewer than two snapshots of this run: from its start to its newest step
        end = ((now, t_solver) if status == "running" else
               max(((p.stat().st_mtime, t) for t, p in snaps if t > run["restart_s"]),
                   default=(math.nan, math.nan)))
        if end[1] > run["restart_s"]:
            rate = (end[0] - run["since"]) / (end[1] - run["restart_s"])
    if not math.isfinite(rate) and math.isfinite(wall_total) and t_last > 0:
        rate = wall_total / t_last
    n0 = params["n_particles"]
    # the one window rule (metrics.stationarity): after the last switch, from MSER-5's cut
    rule = stationary_window(t, series["mean_height_m"], read_changes(case))
    # where it ends: end_time, or where stop_window_s is expected to stop it
    stopped = read_stopped(case)
    if stopped is not None:
        status, why = "finished", f"stopped at t = {stopped['at_s']:g} s: {stopped['reason']}"
        end_s, end_note = float(stopped["at_s"]), "stopped (stop_window_s)"
    else:
        end_s, end_note = projected_end(rule, float(params.get("stop_window_s") or 0.0),
                                        params["end_time"])
    remaining = max(end_s - max(t_solver, t_last), 0.0)
    eta = rate * remaining if status != "finished" else 0.0
    w0, w1 = (rule.start, rule.end) if rule.n else (0.0, t_last)
    note = "" if rule.decided else rule.status

    data: dict[str, Any] = {
        "case": str(case.resolve()), "generated_utc": _iso(now), "generated_unix": now,
        "status": status, "status_reason": why,
        "u_over_umf": params["u_over_umf"], "np": params["np"],
        "width_m": params["width"], "height_m": params["height"],
        "end_time_s": params["end_time"], "dt_s": params["dt"],
        "write_interval_s": params["write_interval"],
        "simulated_s": t_last, "progress": t_last / params["end_time"],
        "solver_time_s": t_solver,
        "last_step_age_s": _age(now, pressure.mtime),
        "n_snapshots": n, "n_particles_initial": n0,
        "particles_in_box": int(series["n_particles"][-1]) if n else None,
        "wall_per_simulated_s": rate,
        # the rate's origin: the restart of the newest invocation (None: the whole store)
        "rate_since_s": run["restart_s"] if math.isfinite(run["restart_s"]) else None,
        "wall_per_step_s": rate * params["dt"],
        "wall_s_json": wall_total,
        "remaining_simulated_s": remaining, "eta_s": eta,
        "expected_end_s": end_s, "expected_end_note": end_note,
        "eta_utc": _iso(now + eta) if status == "running" and math.isfinite(eta) else None,
        "last_snapshot_age_s": _age(now, newest),
        "window": [w0, w1], "window_note": note, "window_rule": rule.as_dict(),
    }
    data["particles_lost"] = (n0 - data["particles_in_box"]
                              if data["particles_in_box"] is not None else None)
    data["bed_weight_Pa"] = bed_weight_pa(params)

    # pressure drop: per step (thinned for the plot) and per snapshot interval (statistics)
    dp_snap = np.full(n, math.nan)
    if p:
        dp = bm.pressure_drop(p["p_bottom"], p["p_top"], params["gas_density"])
        dp_snap = interval_means(t, p["time"], dp)
        data["pressure_steps"] = int(len(dp))
        data["pressure_last_Pa"] = float(dp[-1])
        data["_pressure"] = (p["time"], dp)

    tot = series["E_tot_J"]
    traces = [("mean_bed_height", "<h_p>", "m", series["mean_height_m"]),
              ("pressure_drop", "Δp (per snapshot interval)", "Pa", dp_snap),
              ("E_tot", "E_tot", "J", tot), ("E_gran", "E_gran", "J", series["E_gran_J"])]
    data["stats"] = [{"key": key, **window_stats(label, unit, t, x, w0, w1).as_dict()}
                     for key, label, unit, x in traces]
    means = {k: bm.time_average(t, series[f"{k}_J"], w0, w1)
             for k in (*bm.ENERGY_TERMS, "E_tot")} if n else {}
    data["energy_shares_pct"] = bm.energy_percentages(means) if n else {}
    data["paper"] = _paper(params)
    step = max(1, math.ceil(n / MAX_SERIES_ROWS))
    # series.csv's own values (9 digits: their repr is short), and Δp per interval
    data["series"] = {c: _plain(series[c][::step]) for c in SERIES_COLUMNS}
    data["series"]["dp_interval_Pa"] = _round(dp_snap[::step])
    data["series_stride"] = step

    plane = None
    if snaps:
        ts, path = snaps[-1]
        with np.load(path) as z:  # a folded block keeps its first snapshot apart
            first = z["snapshot_volume"] if "snapshot_volume" in z.files else z["volume"]
            plane = bm.solid_fraction_plane(first, grid_of(params))
        data["snapshot_time_s"] = ts
        data["snapshot_max_solid_fraction"] = float(plane.max())
    return LiveState(data=data, solid_fraction=plane)


def _paper(params: dict[str, Any]) -> dict[str, float]:
    """The paper's Table 4-5 row when this is the paper's bed at one of its velocities."""
    return paper_values(params["u_over_umf"]) if paper_setup(params) != "no" else {}


def _iso(unix: float) -> str:
    return datetime.fromtimestamp(unix, timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
