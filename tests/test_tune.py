"""The error-budget tuner and the Pareto filter it shares with the collision grid bench."""

from __future__ import annotations

import csv

import pytest

from dpmval.bench.collision_grid import pareto
from dpmval.bench.tune import parse_budget, tune_bed, tune_collision


def test_parse_budget():
    assert parse_budget("1%") == 1.0
    assert parse_budget("0.5") == 0.5
    from dpmval.errors import ParameterError

    for bad in ("x%", "0", "-1%"):
        with pytest.raises(ParameterError):
            parse_budget(bad)


def test_pareto_keeps_only_non_dominated():
    rows = [{"cpu_s": 1.0, "error_pct": 5.0, "status": "stable"},
            {"cpu_s": 2.0, "error_pct": 1.0, "status": "stable"},
            {"cpu_s": 3.0, "error_pct": 2.0, "status": "stable"},   # dominated by 2nd
            {"cpu_s": 0.5, "error_pct": 0.1, "status": "unstable"}]  # excluded
    front = pareto(rows)
    assert [r["cpu_s"] for r in front] == [1.0, 2.0]


def test_tune_collision_meets_budget_and_is_confirmed(foam, tmp_path):
    """Case 1's physics at 1%: refdem's winner also meets 1% on DPMFoam and is far cheaper."""
    out = tune_collision({}, 1.0, tmp_path)
    assert out["refdem"]["error_pct"] <= 1.0
    assert out["openfoam"]["error_pct"] <= 1.0 and out["confirmed"]
    assert out["work_ratio_vs_finest"] > 10
    # a tighter budget can only cost more
    tight = tune_collision({}, 0.05, tmp_path / "tight", confirm=False)
    assert tight["refdem"]["substeps_total"] >= out["refdem"]["substeps_total"]


def test_tune_bed_picks_fastest_within_budget(tmp_path):
    path = tmp_path / "levers.csv"
    rows = [("stock", "stable", "1", "1", "0"), ("E=1e7", "inaccurate", "2.6", "2.5", "4.0"),
            ("np=2", "stable", "1.7", "0.9", "0.5"), ("bad", "unstable", "9", "9", "")]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("setting", "status", "speedup", "cpu_speedup", "max_dev_pct"))
        w.writerows(rows)
    assert tune_bed(3.0, path)["setting"] == "np=2"
    assert tune_bed(5.0, path)["setting"] == "E=1e7"
    # a second bench run's table: rows compare through their own stock-relative speedups
    other = tmp_path / "levers2.csv"
    with open(other, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("setting", "status", "speedup", "cpu_speedup", "max_dev_pct"))
        w.writerows([("stock", "stable", "1", "1", "0"),
                     ("E=3e7+CRS=6+np=2", "stable", "4.0", "2.0", "0.6")])
    best = tune_bed(3.0, [path, other])
    assert best["setting"] == "E=3e7+CRS=6+np=2" and best["source"] == str(other)
    from dpmval.errors import CheckFailed

    with pytest.raises(CheckFailed):
        tune_bed(0.1, _only_unstable(tmp_path))


def _only_unstable(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("setting,status,speedup,cpu_speedup,max_dev_pct\nx,unstable,9,9,\n")
    return path
