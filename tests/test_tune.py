"""The error-budget tuner and the Pareto filter it shares with the collision grid bench."""

from __future__ import annotations

import csv
import math

import pytest

from dpmval.bench.collision_grid import pareto
from dpmval.bench.tune import cheapest, parse_budget, tune_bed, tune_collision
from dpmval.errors import CheckFailed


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
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("setting", "status", "speedup", "cpu_speedup", "max_dev_pct"))
        w.writerows(rows)
    assert tune_bed(3.0, path)["setting"] == "np=2"
    assert tune_bed(5.0, path)["setting"] == "E=1e7"
    # a second bench run's table: rows compare through their own stock-relative speedups
    other = tmp_path / "levers2.csv"
    with open(other, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("setting", "status", "speedup", "cpu_speedup", "max_dev_pct"))
        w.writerows([("stock", "stable", "1", "1", "0"),
                     ("E=3e7+CRS=6+np=2", "stable", "4.0", "2.0", "0.6")])
    best = tune_bed(3.0, [path, other])
    assert best["setting"] == "E=3e7+CRS=6+np=2" and best["source"] == str(other)

    with pytest.raises(CheckFailed):
        tune_bed(0.1, _only_unstable(tmp_path))


def _only_unstable(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("setting,status,speedup,cpu_speedup,max_dev_pct\nx,unstable,9,9,\n",
                    encoding="utf-8")
    return path


# -- the tangential errors beside the normal ones (issue 27 item 7) --------------------------

def test_an_oblique_impact_is_judged_on_its_own_incidence_and_its_friction():
    """Head-on: the impulse against the parameters' m·Δv and e from the kinetic energy,
    as before; oblique: J_n against m_n(1+e)v_n at the run's incidence, the normal
    restitution, and the tangential errors the caller measured, all in the one budget."""
    from dpmval.stability.classify import classify_collision, collision_errors

    head_on = {"impulse_error_pct": 0.2, "e_estimated": 0.97, "regime": "normal",
               "peak_force_N": 1.0, "interp_max_m": 1.0}
    assert collision_errors(head_on, e_input=0.97) == {"impulse_error_pct": 0.2,
                                                       "e_error_pct": 0.0}
    oblique = {"impulse_error_pct": -5.8, "impulse_Ns": 1.01, "jn_theory_Ns": 1.0,
               "e_estimated": 0.93, "e_normal": 0.97, "regime": "sliding"}
    errs = collision_errors(oblique, e_input=0.97, tangential={"jt_error_pct": -3.0})
    assert errs["impulse_error_pct"] == pytest.approx(1.0)
    assert errs["e_error_pct"] == pytest.approx(0.0) and errs["jt_error_pct"] == -3.0
    verdict = classify_collision(None, oblique, e_input=0.97, tol_pct=2.0,
                                 tangential={"jt_error_pct": -3.0})
    assert verdict.status == "inaccurate" and "jt_error" in verdict.reasons[0]
    assert classify_collision(None, oblique, e_input=0.97, tol_pct=2.0).status == "stable"


def test_tangential_errors_take_the_theory_exact_for_the_regime(tmp_path):
    """Sliding: the rigid-body fields every result carries; sticking: the continuous-time
    contact at the run's incidence; head-on: none."""
    from dpmval.bench import collision_grid as cg
    from dpmval.suites.oblique import continuous_theory, tangential_errors

    def impact(tag, **over):
        return cg.run_point({"dt": 1e-6, **over}, "refdem", tmp_path / tag)["_result"]

    assert tangential_errors(impact("head-on")) == {}
    sliding = impact("sliding", impact_angle_deg=60.0)
    assert sliding["regime"] == "sliding"
    assert tangential_errors(sliding) == {"jt_error_pct": sliding["jt_error_pct"],
                                          "spin_error_pct": sliding["spin1_error_pct"]}
    sticking = impact("sticking", impact_angle_deg=30.0)
    assert sticking["regime"] == "sticking"
    th = continuous_theory(sticking["parameters"], sticking["vn_in_m_s"],
                           sticking["slip_in_m_s"])
    errs = tangential_errors(sticking)
    assert errs["jt_error_pct"] == pytest.approx(100 * (sticking["jt_Ns"] / th["jt_Ns"] - 1))
    assert errs["spin_error_pct"] == pytest.approx(errs["jt_error_pct"], abs=1e-6)  # no spin


def test_the_cheapest_setting_meets_the_tangential_budget_too():
    """A setting within the normal budget but not the tangential one is not the cheapest
    within budget (the search's rows as :func:`tune._evaluate` scores them; measured at
    Table 2's 30 deg, mu 0.1 on refdem under DPMFoam's reset spring: no (dt, CRS) of the
    search meets 1 % - best 1.16 % - while 47 meet it on the normal errors alone)."""
    def row(sub, normal, tangential, status="stable"):
        return {"substeps_total": sub, "normal_error_pct": normal,
                "tangential_error_pct": tangential, "status": status,
                "error_pct": max(normal, tangential)}

    coarse, mid, fine = row(100, 0.5, 3.0), row(400, 0.8, 0.9), row(1600, 0.1, 0.2)
    rows = [fine, coarse, mid, row(50, 0.1, 0.1, status="unstable")]
    best, alone = cheapest(rows, 1.0, tangential=True)
    assert best is mid and alone is coarse
    best, alone = cheapest(rows, 5.0, tangential=True)  # the coarse one meets both
    assert best is coarse and alone is None
    head_on = [row(100, 0.5, math.nan), row(400, 0.2, math.nan)]
    for r in head_on:
        r["error_pct"] = r["normal_error_pct"]
    assert cheapest(head_on, 1.0, tangential=False) == (head_on[0], None)
    with pytest.raises(CheckFailed, match=r"best 0.9%; 2 meet it on the normal errors "
                                          r"alone; tangential model: reset"):
        cheapest([coarse, mid], 0.85, tangential=True)


def test_stress_counts_the_tangential_error_under_each_backends_model(tmp_path):
    """60 deg, mu 0.1 (gross sliding): at ~1 700 sub-steps per contact DPMFoam's reset
    spring (refdem transcribes it) misses the tangential impulse by ~8 % and the row is
    inaccurate; the kept spring stays within 0.4 %; at CRS 1 both are stable."""
    from dpmval.suites.stress import run_stress

    rows = {}
    for backend in ("refdem", "refdem-kept"):
        got, _ = run_stress(["collision"], tmp_path / backend, backend=backend,
                            sweeps="collision_crs_angle",
                            values=["collision_resolution_steps=1,1000", "impact_angle_deg=60"])
        rows[backend] = {r["collision_resolution_steps"]: r for r in got}
    reset, kept = rows["refdem"], rows["refdem-kept"]
    assert {r["tangential_model"] for r in reset.values()} == {"reset"}
    assert {r["tangential_model"] for r in kept.values()} == {"kept"}
    assert reset[1]["status"] == kept[1]["status"] == "stable"
    assert reset[1000]["status"] == "inaccurate" and "jt_error" in reset[1000]["reasons"]
    assert reset[1000]["jt_error_pct"] < -5
    assert kept[1000]["status"] == "stable" and abs(kept[1000]["jt_error_pct"]) < 1
    with open(tmp_path / "refdem" / "stress.csv", encoding="utf-8") as fh:
        assert "jt_error_pct" in next(csv.reader(fh))
