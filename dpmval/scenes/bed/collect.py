"""Turn a bed case's reduced store into the Sect. 4.2 metrics (Tables 4-5, Figs. 7-9)."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval.foam.readers import _parse_header, _read_list, read_vol_field
from dpmval.metrics import bed as bm
from dpmval.metrics.ergun import bed_weight_dp_from_particles
from dpmval.metrics.stationarity import (
    StationaryWindow,
    projected_end,
    stationary_window,
    trailing_windows,
)
from dpmval.outdir import write_atomic
from dpmval.scenes.bed.reduce import (
    REDUCED,
    SERIES_COLUMNS,
    grid_of,
    numeric_name,
    pressure_blocks,
    read_pressure,
    read_pressure_blocks,
    read_series,
    snapshot_files,
)
from dpmval.scenes.bed.state import momentum_series, read_changes

log = logging.getLogger(__name__)

# the paper bed's start-up at 2.0 Umf: the packed bed lifts as a plug, collapses (0.61 s)
# and bubbles from ~0.6 s on (docs/bed.md); fluidized-state statistics start after it
STARTUP_S = 1.0
MAX_PRESSURE_SAMPLES = 200_000  # every step of 20 s is 1e6 rows: thin for the cache


def run_window(case_dir: Path | str, series: dict[str, np.ndarray] | None = None
               ) -> StationaryWindow:
    """The run's window by the one rule (:func:`dpmval.metrics.stationarity.
    stationary_window`): after its last recorded switch, from MSER-5's cut on ⟨h_p⟩."""
    series = series if series is not None else read_series(case_dir)
    return stationary_window(series["time"], series["mean_height_m"], read_changes(case_dir))


STOPPED_FILE = "stopped.json"  # in the reduced store: where and why a run stopped early


def _stop_rule(case_dir: Path | str, params: dict[str, Any]
               ) -> tuple[float, StationaryWindow | None]:
    """``stop_window_s`` and the run's window by the one rule (None: no stop asked for,
    or nothing reduced yet)."""
    want = float(params.get("stop_window_s") or 0.0)
    if want <= 0 or not (Path(case_dir) / REDUCED / "series.csv").is_file():
        return want, None
    return want, run_window(case_dir)


def stop_reason(case_dir: Path | str, params: dict[str, Any], t: float) -> str:
    """Why a run at ``t`` should stop before its ``end_time`` ("" : it goes on): its
    stationary window by the one rule (:func:`run_window`) holds ``stop_window_s``. The
    first time, the reason is kept in ``reduced/stopped.json`` (the result says it), so
    that a resumed run asking for the same stops at once and one asking for more goes on.

    Why stop there: a bed's statistics are decided once that window holds 3 s
    (``bed_min_window_s``); what is simulated after it only narrows their SEs, at
    8 000-11 000 s of wall per simulated second for the paper's bed on DPMFoam."""
    want, rule = _stop_rule(case_dir, params)
    path = Path(case_dir) / REDUCED / STOPPED_FILE
    if rule is None or rule.verdict != "stationary" or rule.length < want - 1e-9:
        path.unlink(missing_ok=True)  # a stop asked for before: this run goes on
        return ""
    reason = (f"its stationary window {rule.start:.2f}–{rule.end:.2f} s holds "
              f"{rule.length:.2f} s ≥ stop_window_s {want:g} s ({rule.reason})")
    write_atomic(path, json.dumps({"at_s": t, "stop_window_s": want, "reason": reason,
                                   "window": [rule.start, rule.end]}) + "\n")
    log.info("bed: %s stops at t = %g s: %s", case_dir, t, reason)
    return reason


def expected_end(case_dir: Path | str, params: dict[str, Any]) -> float:
    """Where the run is expected to end (its progress log's ETA is to it): ``end_time``,
    or with ``stop_window_s`` where the window would hold it if MSER-5's cut stays
    (:func:`~dpmval.metrics.stationarity.projected_end`)."""
    want, rule = _stop_rule(case_dir, params)
    if rule is None:
        return float(params["end_time"])
    return projected_end(rule, want, params["end_time"])[0]


def read_stopped(case_dir: Path | str) -> dict[str, Any] | None:
    """Where and why a run stopped before its end_time (None: it did not)."""
    path = Path(case_dir) / REDUCED / STOPPED_FILE
    if not path.is_file():
        return None
    return cast(dict[str, Any], json.loads(path.read_text(encoding="utf-8")))


def window_span(rule: StationaryWindow, t_last: float) -> tuple[float, float]:
    """[start, end] of a rule's window ([0, t_last] before any sample)."""
    return (rule.start, rule.end) if rule.n else (0.0, t_last)


def bed_weight_pa(params: dict[str, Any]) -> float:
    """The bed's weight less buoyancy per unit area (Eq. 40 from the particle inventory):
    what a fluidized bed's pressure drop must carry."""
    return bed_weight_dp_from_particles(
        params["n_particles"], params["particle_diameter"], params["width"] * params["depth"],
        params["particle_density"], params["gas_density"], params["gravity"])


def gas_weight_n(params: dict[str, Any]) -> float:
    """The gas column's weight ρ g A H [N]: DPMFoam's gas equation carries g over the whole
    volume, so Δp·A holds it beside the drag (0.24 % of the Goldschmidt bed's weight)."""
    return (params["gas_density"] * params["gravity"] * params["width"] * params["depth"]
            * params["height"])


def _read_decomposed_mean(case: Path, field: str) -> np.ndarray | None:
    """Internal field of ``field`` at the newest time, serial or reassembled from ranks."""
    def newest(root: Path) -> Path | None:
        times = sorted((float(p.name), p) for p in root.iterdir()
                       if p.is_dir() and numeric_name(p.name) and (p / field).is_file())
        return times[-1][1] if times else None

    procs = sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))
    if not procs:
        folder = newest(case)
        if folder is None:
            return None
        return np.asarray(read_vol_field(folder / field).internal, float)
    parts = []
    for proc in procs:
        folder = newest(proc)
        addr = proc / "constant" / "polyMesh" / "cellProcAddressing"
        if folder is None or not addr.is_file():
            return None
        values = np.asarray(read_vol_field(folder / field).internal, float)
        parts.append((_read_labels(addr), values))
    n = sum(len(a) for a, _ in parts)
    first = parts[0][1]
    out = np.zeros((n,) + np.shape(first)[1:]) if np.ndim(first) else np.zeros(n)
    for labels, values in parts:
        out[labels] = values
    return out


def _read_labels(path: Path) -> np.ndarray:
    """A ``labelList`` file (e.g. cellProcAddressing), ascii or binary."""
    data = path.read_bytes()
    header, pos = _parse_header(data)
    arr, _ = _read_list(data, pos, header, "label")
    return np.asarray(arr, np.int64)


def collect_bed(case_dir: Path | str, params: dict[str, Any],
                window: tuple[float, float] | None = None
                ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Result dict (JSON-able) and arrays (series, pressure, maps) of one bed run, over
    its window by the one rule (:func:`run_window`) unless ``window`` is given; Tables
    4-5 with their standard errors and the window's verdict beside them."""
    case = Path(case_dir)
    grid = grid_of(params)
    series = read_series(case)
    t = series["time"]
    t_last = float(t[-1]) if len(t) else 0.0
    rule = run_window(case, series)
    w0, w1 = window if window is not None else window_span(rule, t_last)
    m_p = float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    n0 = params["n_particles"]
    result: dict[str, Any] = {
        "simulated_s": t_last, "n_snapshots": int(len(t)), "n_particles": n0,
        "window_start_s": w0, "window_end_s": w1,
        "window_verdict": rule.verdict, "window_decided": rule.decided,
        "window_status": rule.status, "window_reason": rule.reason,
        "last_switch_s": rule.switch_at,
        "n_particles_end": int(series["n_particles"][-1]) if len(t) else 0,
        "stopped_early": (read_stopped(case) or {}).get("reason", ""),
    }
    result.update(bm.mass_balance(n0, series["n_particles"], series["mass_kg"], n0 * m_p))
    result.update(bm.height_statistics(t, series["mean_height_m"], w0, w1))
    means = {k: bm.time_average(t, series[f"{k}_J"], w0, w1)
             for k in ("E_pot", "E_kin", "E_conv", "E_gran", "E_rot", "E_tot")}
    result.update({f"{k}_J": v for k, v in means.items()})
    result.update(bm.energy_percentages(means))
    if len(t):  # the standard errors of Tables 4-5 (the same window, batch means)
        se = table_se(series, w0, w1)
        result.update({k: v for k, v in se.items() if k.endswith(("_se_m", "_se_Hz",
                                                                  "_se_J", "_se_pct"))})

    arrays: dict[str, np.ndarray] = {f"series_{c}": series[c] for c in SERIES_COLUMNS}
    arrays["times"], arrays["mean_height"] = t, series["mean_height_m"]  # short names
    pressure = read_pressure(case)
    if pressure:
        dp = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"], params["gas_density"])
        stride = max(1, math.ceil(len(dp) / MAX_PRESSURE_SAMPLES))
        arrays["pressure_time"] = pressure["time"][::stride]
        arrays["pressure_drop_Pa"] = dp[::stride]
        blocks = pressure_blocks(pressure)  # a time mean, however the rows are spaced
        dpb = bm.pressure_drop(blocks["p_bottom"], blocks["p_top"], params["gas_density"])
        psel = bm.window(blocks["time"], w0, w1)
        result["pressure_drop_mean_Pa"] = float(dpb[psel].mean()) if psel.any() else math.nan
    result["bed_weight_pressure_Pa"] = bed_weight_pa(params)

    snaps = snapshot_files(case)
    snap_t = np.array([s for s, _ in snaps])
    planes = []
    vol_sum = np.zeros(grid.n_cells)
    cnt_sum = np.zeros(grid.n_cells)
    vel_sum = np.zeros((grid.n_cells, 3))
    n_win = 0.0
    particle_times = []
    for ts, path in snaps:
        with np.load(path) as z:
            # a folded block of a saved state (dpmval.scenes.bed.fold): the means of
            # ``weight`` snapshots from ts to t_last, and its first snapshot for the planes
            weight = float(z["weight"]) if "weight" in z.files else 1.0
            t_end = float(z["t_last"]) if "t_last" in z.files else ts
            first = z["snapshot_volume"] if "snapshot_volume" in z.files else z["volume"]
            planes.append(bm.solid_fraction_plane(first, grid).astype(np.float32))
            if w0 - 1e-12 <= ts and t_end <= w1 + 1e-12:
                vol_sum += weight * z["volume"]
                cnt_sum += weight * z["count"]
                vel_sum += weight * z["velocity"]
                n_win += weight
            if "xyz" in z.files:
                particle_times.append(ts)
    arrays["snapshot_time"] = snap_t
    if planes:
        arrays["solid_fraction_snapshots"] = np.stack(planes)
    if n_win:
        arrays["solid_fraction_mean"] = bm.solid_fraction_plane(vol_sum, grid, n_win)
        arrays["particle_velocity_mean"] = bm.velocity_plane(vel_sum, cnt_sum, grid)
    result["n_window_snapshots"] = int(round(n_win))
    result["particle_store_times"] = len(particle_times)
    result["case_disk_MB"] = sum(f.stat().st_size for f in case.rglob("*")
                                 if f.is_file()) / 1e6
    result["reduced_disk_MB"] = sum(f.stat().st_size for f in (case / "reduced").rglob("*")
                                    if f.is_file()) / 1e6
    gas = _read_decomposed_mean(case, "alpha.airMean")
    if gas is not None and gas.size == grid.n_cells:
        nx = grid.cells[0]
        arrays["solid_fraction_mean_solver"] = 1.0 - bm.to_plane(gas, grid) / nx
    ugas = _read_decomposed_mean(case, "U.airMean")
    if ugas is not None and ugas.shape == (grid.n_cells, 3):
        arrays["gas_velocity_mean_solver"] = bm.to_plane(ugas, grid) / grid.cells[0]
    return result, arrays


def table_se(series: dict[str, np.ndarray], t_start: float, t_end: float
              ) -> dict[str, Any]:
    """Tables 4-5 over [t_start, t_end] of a reduced series, each with its SE."""
    t = series["time"]
    out: dict[str, Any] = {}
    out.update(bm.height_statistics_se(t, series["mean_height_m"], t_start, t_end))
    out.update(bm.energy_statistics_se(
        t, {k: series[f"{k}_J"] for k in ("E_pot", "E_conv", "E_gran", "E_rot", "E_tot")},
        t_start, t_end))
    return out


def window_study(series: dict[str, np.ndarray], rule: StationaryWindow
                 ) -> list[dict[str, Any]]:
    """Tables 4-5 with their SEs over the one rule's window and over the last 1, 2, 3
    and 5 s that fit after the run's last switch (:func:`~dpmval.metrics.stationarity.
    trailing_windows`): what the window does to each column. Each row says whether its
    window lies inside the stationary one (it starts at or after the MSER-5 cut) or
    reaches back into what the rule calls transient."""
    t = series["time"]
    if not len(t) or not rule.n:
        return []
    t_last = float(t[-1])
    rows = [{"label": "the one rule (MSER-5)", "start": rule.start, "end": rule.end,
             "inside": True, "rule": True, "stats": table_se(series, rule.start, rule.end)}]
    for t0, t1 in trailing_windows(rule.search_start, t_last):
        rows.append({"label": f"last {t1 - t0:g} s", "start": t0, "end": t1,
                     "inside": t0 >= rule.start - 1e-9, "rule": False,
                     "stats": table_se(series, t0, t1)})
    return rows


def statistics_with_se(case_dir: Path | str, params: dict[str, Any], t_start: float,
                       t_end: float) -> dict[str, Any]:
    """Tables 4-5, Δp and its balance over [t_start, t_end], each with its batch-means SE.

    Δp is also given less the particles' momentum change over the window (what the gas
    carries beyond the bed's weight while the bed as a whole accelerates), next to the
    bed weight less buoyancy per area (Fig. 12's plateau).
    """
    case = Path(case_dir)
    series = read_series(case)
    t = series["time"]
    out: dict[str, Any] = {"window_start_s": t_start, "window_end_s": t_end,
                           "window_s": t_end - t_start,
                           "n_samples": int(bm.window(t, t_start, t_end).sum())}
    out.update(table_se(series, t_start, t_end))
    area = params["width"] * params["depth"]
    weight = bed_weight_pa(params)
    out["bed_weight_pressure_Pa"] = weight
    pressure = read_pressure_blocks(case)
    if pressure:
        dp = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"], params["gas_density"])
        s = bm.mean_se(pressure["time"], dp, t_start, t_end)
        out["pressure_drop_Pa"], out["pressure_drop_se_Pa"] = s["mean"], s["se"]
        tp, pz = momentum_series(case, params)
        if len(tp) >= 2:
            p0, p1 = np.interp([t_start, t_end], tp, pz)
            out["momentum_rate_Pa"] = float((p1 - p0) / (t_end - t_start) / area)
            out["pressure_drop_corrected_Pa"] = s["mean"] - out["momentum_rate_Pa"]
            out["pressure_drop_vs_weight_pct"] = 100 * (out["pressure_drop_corrected_Pa"]
                                                        / weight - 1)
    return out
