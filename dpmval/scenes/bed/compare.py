"""Two bed runs compared column by column of Tables 4-5 (``dpmval bed-compare A B``).

Each side is a bed case folder (a running, stopped or finished case, DPMFoam's or
refdem's: the same reduced store) or a saved state. Each is averaged over its own window by
the one rule (:func:`dpmval.scenes.bed.collect.run_window`: after its last switch, from
MSER-5's cut, decided at 3 s), with every mean's SE
(:func:`~dpmval.scenes.bed.collect.statistics_with_se`), and the columns are judged by
:mod:`dpmval.metrics.two_runs` (within 2 combined SE). Beside them: each run's momentum
balance over its window (Δp less the bed's momentum change, against the bed's weight) and
the dynamics settings in which the two differ, so a reader sees what is being compared.
Reading only: nothing is run or written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dpmval.errors import ParameterError
from dpmval.metrics.two_runs import compare_tables45, overall
from dpmval.scenes.bed.collect import run_window, statistics_with_se, window_span
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.state import STATE_FILE, case_params, changed_settings
from dpmval.scenes.bed.verify import require_store

REFDEM_STATE = Path("refdem") / "state.npz"   # execution.refdem_bed's restart


def code_of(folder: Path) -> str:
    """Which code wrote a bed store: refdem leaves its restart beside it."""
    return "refdem" if (folder / REFDEM_STATE).is_file() else "DPMFoam"


def load_run(folder: Path | str) -> dict[str, Any]:
    """One side: its parameters, window and statistics over that window."""
    d = Path(folder)
    if not (d / "case.json").is_file() or not (d / "reduced" / "series.csv").is_file():
        raise ParameterError("run", str(d), "a bed case folder or saved state (with "
                             "case.json and reduced/series.csv)")
    require_store(d)   # a saved state's store verifies, or nothing of it is read
    params = case_params(d)
    series = read_series(d)
    if not len(series["time"]):
        raise ParameterError("run", str(d), "a bed run with at least one reduced sample")
    rule = run_window(d, series)
    w0, w1 = window_span(rule, float(series["time"][-1]))
    return {"dir": str(d), "code": code_of(d), "saved_state": (d / STATE_FILE).is_file(),
            "params": params, "t_last": float(series["time"][-1]),
            "window": rule.as_dict(), "decided": rule.decided, "window_status": rule.status,
            "stats": statistics_with_se(d, params, w0, w1)}


def compare_beds(a: Path | str, b: Path | str) -> dict[str, Any]:
    """Both sides loaded and every Tables 4-5 column judged (module docstring)."""
    ra, rb = load_run(a), load_run(b)
    open_ = [side for side, r in (("A", ra), ("B", rb)) if not r["decided"]]
    why = f"{' and '.join(open_)}: window not decided" if open_ else ""
    cols = compare_tables45(ra["stats"], rb["stats"], (ra["decided"], rb["decided"]), why)
    return {"a": ra, "b": rb, "differs_in": changed_settings(ra["params"], rb["params"]),
            "columns": [c.as_dict() for c in cols], "status": overall(cols)}
