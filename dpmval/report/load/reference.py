"""The reference bed runs: one saved state per velocity of the paper (1.25, 1.5, 2.0 Umf).

A state is found by its parameters, not its folder name: every ``*/state.json`` under
:func:`~dpmval.scenes.bed.state.state_roots` (``$DPMVAL_STATE_DIR`` first, then the
package's ``dpmval/reference_runs/``) whose run is the paper's bed at one of its
velocities; per velocity the first root that has one, and in it the newest restart. Each
is averaged over its window by the one rule (:func:`dpmval.scenes.bed.collect.run_window`:
after its last switch, from MSER-5's cut) and every Tables 4-5 column gets its verdict
(:mod:`dpmval.metrics.tables45`); a velocity with no state is "not run yet".
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from dpmval import paper as paper_data
from dpmval.metrics import bed as bm
from dpmval.metrics.coupling import budget_split
from dpmval.metrics.tables45 import TREND_KEYS, VELOCITIES, trend_check, verdicts
from dpmval.metrics.two_runs import compare_tables45
from dpmval.report.checks import MIN_WINDOW_S
from dpmval.scenes.bed.collect import (
    STARTUP_S,
    bed_weight_pa,
    collect_bed,
    gas_weight_n,
    run_window,
    statistics_with_se,
    window_span,
    window_study,
)
from dpmval.scenes.bed.compare import compare_beds
from dpmval.scenes.bed.coupling import read_budget
from dpmval.scenes.bed.outputs import paper_setup
from dpmval.scenes.bed.reduce import read_pressure_blocks, read_series
from dpmval.scenes.bed.state import (
    REFERENCE_BED,
    STATE_FILE,
    case_params,
    momentum_series,
    read_changes,
    reference_root,
    state_backend,
    state_roots,
)
from dpmval.scenes.bed.verify import require_store

REFERENCE_U_OVER_UMF = 2.0  # the first reference run's velocity (its quick-bed checks)


def reference_dir(root: Path | None = None) -> Path:
    """The 2.0 Umf reference run's saved state (the package's, unless ``root`` is given)."""
    return (root or reference_root()) / REFERENCE_BED


def _velocity_of(state: dict[str, Any], backend: str = "openfoam") -> float | None:
    """The paper velocity a saved state ran at, if it is ``backend``'s run of the paper's
    bed at one (a refdem state is the protocol table's, never a velocity's reference)."""
    params = state.get("parameters") or {}
    u = params.get("u_over_umf")
    if state.get("scene") != "bed" or not isinstance(u, int | float) \
            or state_backend(state) != backend:
        return None
    try:
        if paper_setup(params) == "no":
            return None
    except KeyError:  # a state of an older parameter set: not one of these runs
        return None
    return next((v for v in VELOCITIES if math.isclose(float(u), v)), None)


def find_states(roots: list[Path] | None = None, backend: str = "openfoam"
                ) -> dict[float, Path]:
    """Velocity -> the saved state of ``backend``'s runs the report reads (module
    docstring)."""
    out: dict[float, Path] = {}
    for root in roots if roots is not None else state_roots():
        best: dict[float, tuple[float, Path]] = {}
        for sf in sorted(Path(root).glob(f"*/{STATE_FILE}")) if Path(root).is_dir() else []:
            try:
                state = json.loads(sf.read_text(encoding="utf-8"))
                t = float(state["restart_time_s"])
            except (OSError, ValueError, KeyError, TypeError):
                continue
            u = _velocity_of(state, backend)
            if u is None or not (sf.parent / "reduced" / "series.csv").is_file():
                continue
            if u not in best or t > best[u][0]:
                best[u] = (t, sf.parent)
        for u, (_, path) in best.items():
            out.setdefault(u, path)
    return out


def paper_rows(u_over_umf: float) -> dict[str, dict[str, str]]:
    """Table 4 and 5 rows at one velocity by source (values as printed)."""
    out: dict[str, dict[str, str]] = {}
    for key in ("table4", "table5"):
        for r in paper_data.table(key):
            if abs(float(r["u_over_umf"]) - u_over_umf) < 1e-6:
                out.setdefault(r["source"], {}).update(r)
    return out


def reference_paper_rows() -> dict[str, dict[str, str]]:
    """Table 4 and 5 rows at the first reference run's 2.0 Umf."""
    return paper_rows(REFERENCE_U_OVER_UMF)


def load_state(sdir: Path) -> dict[str, Any] | None:
    """One velocity's statistics over its window, verdicts, maps and provenance (None
    for a state without samples)."""
    require_store(sdir)  # its folded store verifies, or nothing of it is read
    state = json.loads((sdir / STATE_FILE).read_text(encoding="utf-8"))
    params = dict(state["parameters"])
    series = read_series(sdir)
    if not len(series["time"]):
        return None
    u = float(params["u_over_umf"])
    t_last = float(series["time"][-1])
    rule = run_window(sdir, series)
    w0, w1 = window_span(rule, t_last)
    stats = statistics_with_se(sdir, params, w0, w1)
    result, arrays = collect_bed(sdir, params, window=(w0, w1))
    return {"dir": sdir, "state": state, "params": params, "u": u, "stats": stats,
            "window": rule.as_dict(), "decided": rule.decided,
            "changes": read_changes(sdir),  # the record the window rule read
            "verdicts": [v.as_dict() for v in verdicts(stats, u, rule.decided,
                                                       rule.status)],
            "budget": reference_budget(sdir, params, w0, w1),
            "windows": window_study(series, rule),
            "t_last": t_last, "series": series, "arrays": arrays,
            "particles_lost": result.get("particles_lost"),
            "mass_error_rel": result.get("mass_error_rel"),
            "paper_rows": paper_rows(u), "min_window_s": MIN_WINDOW_S}


def load_references(roots: list[Path] | None = None) -> dict[str, Any]:
    """Every velocity of the paper: its loaded state or None ("not run yet"), and the
    check that ⟨h_p⟩ and E_tot grow with the velocity."""
    found = find_states(roots)
    runs: dict[float, dict[str, Any] | None] = {}
    for u in VELOCITIES:
        runs[u] = load_state(found[u]) if u in found else None
    stats = {u: (r["stats"] if r else None) for u, r in runs.items()}
    decided = {u: bool(r and r["decided"]) for u, r in runs.items()}
    return {"runs": runs, "trend": [trend_check(stats, decided, k) for k in TREND_KEYS],
            "paper_rows": {u: paper_rows(u) for u in VELOCITIES}, "min_window_s": MIN_WINDOW_S}


def load_reference(root: Path | None = None) -> dict[str, Any] | None:
    """The 2.0 Umf reference run (None when not shipped): the quick bed's reference."""
    sdir = reference_dir(root)
    if not (sdir / STATE_FILE).is_file():
        return None
    return load_state(sdir)


BUDGET_BATCH_S = 0.25  # a few bubble cycles (~3 Hz): the budget's batches


def reference_budget(sdir: Path, params: dict[str, Any], t_start: float = STARTUP_S,
                     t_end: float = math.inf) -> dict[str, float] | None:
    """Where a reference run's Δp·A − (W + dP_z/dt) goes, from the budget its reducer
    kept at every snapshot (``reduced/coupling.csv``; the 2.0 Umf run's from 2.49 s on),
    over what was recorded inside [t_start, t_end] (None when nothing was)."""
    b = read_budget(sdir)
    sel = (b["time"] > t_start) & (b["time"] <= t_end + 1e-9)
    t = b["time"][sel]
    pressure = read_pressure_blocks(sdir)  # time means, a live case's steps or a state's
    if len(t) < 2 or not pressure:
        return None
    t_mom, pz = momentum_series(sdir, params)
    area = params["width"] * params["depth"]
    dp_area = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"],
                               params["gas_density"]) * area
    return budget_split(t, b["drag_N"][sel], b["transmitted_N"][sel],
                        b["collision_fz_N"][sel], t_mom, pz, pressure["time"], dp_area,
                        bed_weight_pa(params) * area, gas_weight_n(params), float(t[0]),
                        float(t[-1]), BUDGET_BATCH_S)


CODES_U_OVER_UMF = 2.0   # issue 30 item 3: refdem's 2.0 Umf bed against the reference run


def load_protocol(refs: dict[str, Any] | None, roots: list[Path] | None = None
                  ) -> dict[str, Any]:
    """The paper's protocol on refdem (issue 30 item 5): per velocity, refdem's saved run
    (``dpmval bed --backend refdem ... --set end_time=20``, saved with ``bed-state save``)
    over its last 5 s once it has reached 20 s, against DPMFoam's run over its stationary
    window, every Tables 4-5 column within 2 combined SE
    (:func:`dpmval.metrics.two_runs.compare_tables45`). Until it has, its status says how
    far it got and its comparison is n/a (the numbers kept)."""
    found = find_states(roots, backend="refdem")
    dpm_runs = (refs or {}).get("runs") or {}
    out: dict[float, dict[str, Any]] = {}
    for u in VELOCITIES:
        run = load_state(found[u]) if u in found else None
        dpm = dpm_runs.get(u)
        row: dict[str, Any] = {"u": u, "run": run, "dpmfoam": dpm, "stats": None,
                               "complete": False}
        if run is None:
            row["status"] = "not run yet"
        else:
            t_last = float(run["t_last"])
            # the protocol's window is one of the trailing windows load_state computed
            w = next((w for w in run["windows"] if not w["rule"] and math.isclose(
                w["end"] - w["start"], bm.PROTOCOL_WINDOW_S, abs_tol=1e-9)), None)
            row["complete"] = t_last >= bm.PROTOCOL_END_S - 1e-9 and w is not None
            if w is not None:
                t0, t1 = w["start"], w["end"]
                row["stats"], row["window"], row["inside"] = w["stats"], (t0, t1), w["inside"]
            row["status"] = (f"last {bm.PROTOCOL_WINDOW_S:g} s: {t0:.2f}–{t1:.2f} s"
                             if row["complete"] else
                             f"at {t_last:.2f} s of {bm.PROTOCOL_END_S:g} s")
        why = ("refdem's run has not reached the protocol's end" if not row["complete"]
               else "DPMFoam's window is not decided")
        row["columns"] = [c.as_dict() for c in compare_tables45(
            row["stats"], dpm["stats"] if dpm else None,
            (row["complete"], bool(dpm and dpm["decided"])), why)]
        out[u] = row
    return {"rows": out, "end_s": bm.PROTOCOL_END_S, "window_s": bm.PROTOCOL_WINDOW_S}


def find_refdem_bed(bed_dir: Path, u_over_umf: float = CODES_U_OVER_UMF) -> Path | None:
    """A refdem run of the paper's bed at ``u_over_umf`` among a bed output folder's cases
    (``dpmval bed --backend refdem`` labels them ``<label>-refdem``), the one furthest on."""
    best: tuple[float, Path] | None = None
    for case in sorted(Path(bed_dir).glob("*-refdem/case")) if Path(bed_dir).is_dir() else []:
        try:
            params = case_params(case)
            series = read_series(case)
        except (OSError, ValueError, KeyError):
            continue
        u = params.get("u_over_umf")
        if not isinstance(u, int | float) or not math.isclose(float(u), u_over_umf):
            continue
        if paper_setup(params) == "no" or not len(series["time"]):
            continue
        t = float(series["time"][-1])
        if best is None or t > best[0]:
            best = (t, case)
    return best[1] if best else None


def load_codes(bed_dir: Path, refs: dict[str, Any] | None) -> dict[str, Any]:
    """refdem's 2.0 Umf bed (A) against DPMFoam's reference run (B), every Tables 4-5
    column within 2 combined SE (:func:`dpmval.scenes.bed.compare.compare_beds`); what is
    missing, named."""
    run = ((refs or {}).get("runs") or {}).get(CODES_U_OVER_UMF)
    case = find_refdem_bed(bed_dir)
    out: dict[str, Any] = {"refdem_case": str(case) if case else None,
                           "dpmfoam_state": str(run["dir"]) if run else None}
    if case is None or run is None:
        return out
    out["comparison"] = compare_beds(case, run["dir"])
    return out
