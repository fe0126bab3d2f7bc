"""The reference run's statistics (batch-means SE), its report checks, the quick-bed checks."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from dpmval.bench import bed_state_levers as sl
from dpmval.cli import main
from dpmval.errors import ParameterError
from dpmval.metrics import bed as bm
from dpmval.report import checks
from dpmval.report import reference_checks as rc
from dpmval.report.load import quick_bed
from dpmval.report.load import reference as ref_load
from dpmval.report.tables import reference as ref_tables
from dpmval.scenes.bed import state as bed_state


def test_batch_means_se_of_white_noise_is_sigma_over_root_n():
    rng = np.random.default_rng(1)
    t = np.arange(1, 501) * 0.01  # 5 s at 100 Hz
    ses = [bm.mean_se(t, rng.normal(0, 1, len(t)), 0.0, 5.0)["se"] for _ in range(200)]
    # independent samples: SE = 1/sqrt(500); the batch estimate scatters around it
    assert np.median(ses) == pytest.approx(1 / math.sqrt(500), rel=0.15)


def test_batch_means_se_sees_correlation_that_naive_se_misses():
    """A 2 Hz bubbling-like signal: samples are far from independent."""
    rng = np.random.default_rng(2)
    t = np.arange(1, 501) * 0.01
    x = np.sin(2 * np.pi * 2.0 * t + 0.3) + 0.05 * rng.normal(size=len(t))
    naive = np.std(x) / math.sqrt(len(x))
    s = bm.mean_se(t, x, 0.0, 5.0)
    assert s["n_batches"] == 10 and s["se"] < 5 * naive  # whole periods per batch: small
    h = bm.height_statistics_se(t, 0.12 + 0.01 * x, 0.0, 5.0)
    assert h["expansion_frequency_Hz"] == pytest.approx(2.0, rel=0.02)
    # its SE: the frequency study's RMS error at the window's length (metrics.frequency)
    assert h["expansion_frequency_se_Hz"] == pytest.approx(
        bm.frequency_se(h["expansion_frequency_Hz"], t[-1] - t[0]))
    assert h["spectral_peak_Hz"] == pytest.approx(2.0, rel=0.02)
    assert h["n_cycles"] == 9 and h["cycle_frequency_Hz"] == pytest.approx(2.0, rel=0.01)
    assert h["rms_bed_height_m"] == pytest.approx(0.01 / math.sqrt(2), rel=0.02)
    assert 0 < h["rms_bed_height_se_m"] < 0.001


def test_cycle_frequency_of_irregular_bubbling():
    """Cycles of 0.5-0.9 s (the reference run's spread) with noise about the mean: the
    hysteresis keeps noise from splitting a cycle; the SE is the periods' spread."""
    rng = np.random.default_rng(3)
    periods = np.array([0.55, 0.7, 0.9, 0.6, 0.8])
    t = np.arange(0, periods.sum() - 0.1, 0.01)  # ends inside the last cycle
    phase = np.interp(t, np.r_[0, np.cumsum(periods)], np.arange(len(periods) + 1))
    x = np.sin(2 * np.pi * phase) + 0.1 * rng.normal(size=len(t))  # ups at each period's start
    found = bm.cycle_periods(t, x)
    # the first up-crossing (t = 0) is not armed and the last is past the end: 3 full cycles
    np.testing.assert_allclose(found, periods[1:-1], atol=0.03)
    c = bm.cycle_frequency(t, x)
    se = np.std(found, ddof=1) / np.sqrt(3) / found.mean() ** 2
    assert c["n_cycles"] == 3 and c["cycle_frequency_se_Hz"] == pytest.approx(se)
    assert bm.cycle_frequency(t[:60], x[:60])["n_cycles"] == 0  # under one cycle: none


def test_energy_shares_and_their_se():
    t = np.arange(1, 301) * 0.01
    e = {"E_pot": np.full(len(t), 0.9), "E_conv": 0.06 + 0.01 * np.sin(2 * np.pi * t),
         "E_gran": np.full(len(t), 0.01), "E_rot": np.full(len(t), 0.001)}
    e["E_tot"] = sum(e.values())
    s = bm.energy_statistics_se(t, e, 0.0, 3.0)
    assert s["E_pot_pct"] + s["E_conv_pct"] + s["E_gran_pct"] + s["E_rot_pct"] == \
        pytest.approx(100)
    # a constant E_gran moves its share only through E_tot: far less than E_conv's
    assert 0 < s["E_gran_se_pct"] < 0.05 * s["E_conv_se_pct"]


def test_energy_deviation_split_adds_up_to_the_deviation():
    """The paper's 2.0 Umf DPMFoam split against a bed 3 % higher with 40 % more
    convective energy: the parts are in points of the paper's E_tot and add up."""
    ref = {"E_pot_pct": 92.6, "E_gran_pct": 0.93, "E_conv_pct": 6.37, "E_rot_pct": 0.1}
    e_pot, e_conv = 0.627 * 0.926 * 1.03, 0.627 * 0.0637 * 1.4
    e = {"E_pot": e_pot, "E_conv": e_conv, "E_gran": 0.627 * 0.0093, "E_rot": 0.627 * 0.001}
    tot = sum(e.values())
    pct = {f"{k}_pct": 100 * v / tot for k, v in e.items()}
    split = bm.energy_deviation_split(tot, pct, 0.627, ref)
    assert split["E_pot"] == pytest.approx(0.03 * 92.6)
    assert split["E_conv"] == pytest.approx(0.4 * 6.37)
    assert split["E_gran"] == pytest.approx(0) and split["E_rot"] == pytest.approx(0)
    assert sum(split.values()) == pytest.approx(100 * (tot - 0.627) / 0.627)


def test_momentum_balance_closes_for_a_bed_in_free_flight():
    t_snap = np.array([0.0, 0.01, 0.02])
    pz = np.array([0.0, 0.02, 0.06])  # dP/dt = 2 N then 4 N
    t_dp = np.arange(1, 1001) * 2e-5
    area, weight = 0.00225, 5.0
    dp = np.where(t_dp <= 0.01, (weight + 2) / area, (weight + 4) / area)
    mb = bm.momentum_balance(t_snap, pz, t_dp, dp, weight, area)
    np.testing.assert_allclose(mb["residual_pct"], 0, atol=1e-9)
    np.testing.assert_allclose(mb["time"], [0.005, 0.015])


def test_shipped_reference_state_loads_and_its_checks_wait_for_the_window():
    """The 2.0 Umf state: its window is the rule's (tests/test_bed_windows.py), and its
    Tables 4-5 row reads n/a until that window holds 3 s."""
    ref = ref_load.load_reference()
    assert ref is not None, "dpmval/reference_runs/bed-u2umf must ship with the package"
    state = ref["state"]
    assert state["parameters"]["youngs_modulus"] == 1e7
    assert state["parameters"]["collision_resolution_steps"] == 6 and state["n_ranks"] == 2
    assert bed_state.dynamics(state["parameters"]) == bed_state.dynamics(
        {**state["parameters"], "end_time": 99.0})
    c = rc.velocity_check(2.0, ref)
    assert c.name == rc.check_name(2.0)
    w = ref["window"]
    if w["decided"]:
        assert c.status in ("pass", "fail")
    else:
        assert c.status == "n/a" and c.measured == w["status"]
    assert "vs 0.116" in c.detail and "vs 0.627" in c.detail
    assert "by share" in c.detail and "E_conv" in c.detail
    assert ref["particles_lost"] == 0 and abs(ref["mass_error_rel"]) < 1e-9


def test_quick_balances_of_the_reference_store(tmp_path):
    """The shipped reference store's balances: mass to round-off, momentum reported
    (its deviations from itself: tests/test_bed_regression.py)."""
    ref = ref_load.reference_dir()
    bal = quick_bed.balances(ref)
    assert bal["mass_error_rel"] < checks.TOL_MASS_REL
    assert len(bal["momentum"]["time"]) >= 4


@pytest.mark.solver
def test_state_levers_continue_the_reference_state_with_each_lever(tmp_path, foam,
                                                                    monkeypatch):
    """Three settings from the shipped bubbling state (stock, the state's own settings,
    one fvSolution lever), 25 steps each on the state's 2 ranks: each case continues the
    state's time, the lever's edit is in its fvSolution, the rows carry a speedup and
    deviations from stock and from the state's own settings; a reanalysis rebuilds them."""
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "cache"))
    state = (ref_load.reference_dir() / "state.json").read_text(encoding="utf-8")
    t0 = json.loads(state)["restart_time_s"]
    window = 5e-4
    summary = sl.bench_bed_state_levers(tmp_path, window_s=window,
                                        levers=[sl.REFERENCE_LABEL,
                                                "reference+nCorrectors=1"])
    assert [r["setting"] for r in summary["rows"]] == ["stock", sl.REFERENCE_LABEL,
                                                       "reference+nCorrectors=1"]
    cases = tmp_path / "bed_state_levers" / "cases"
    fv = (cases / "reference_nCorrectors=1" / "system" / "fvSolution").read_text(encoding="utf-8")
    assert "nCorrectors     1;" in fv
    stock = cases / "stock"
    assert "nCorrectors     2;" in (stock / "system" / "fvSolution").read_text(encoding="utf-8")
    stock_cloud = (stock / "constant" / "kinematicCloudProperties").read_text(encoding="utf-8")
    assert "1e+08" in stock_cloud or "100000000" in stock_cloud
    # the paper's gas step for every setting but the dt lever, whatever the state ran at
    for name in ("stock", "reference_nCorrectors=1"):
        control = (cases / name / "system" / "controlDict").read_text(encoding="utf-8")
        assert "deltaT          2e-05;" in control
    for case in cases.iterdir():
        series = (case / "reduced" / "series.csv").read_text(encoding="utf-8").splitlines()
        last = float(series[-1].split(",")[0])
        assert last == pytest.approx(t0 + window, abs=1e-9)
    table = tmp_path / "bed_state_levers" / "levers.csv"
    rows = list(csv.DictReader(open(table, encoding="utf-8")))
    ref, lever = rows[1], rows[2]
    assert float(lever["speedup"]) > 0 and float(lever["steps"]) >= 25
    assert float(lever["start_s"]) == t0
    assert float(ref["max_dev_ref_pct"]) == 0.0  # the reference against itself
    assert math.isfinite(float(lever["max_dev_ref_pct"]))
    table.write_text(table.read_text(encoding="utf-8").replace(",stable,", ",,", 1),
                     encoding="utf-8")  # a lost status
    assert main(["bench", "bed-state-levers", "--reanalyze", "--out", str(tmp_path)]) == 0
    again = list(csv.DictReader(open(table, encoding="utf-8")))
    assert [r["max_dev_ref_pct"] for r in again] == [r["max_dev_ref_pct"] for r in rows]
    assert [r["wall_s"] for r in again] == [r["wall_s"] for r in rows]
    assert [r["status"] for r in again] == [r["status"] for r in rows]


def test_state_lever_names_are_checked_before_anything_runs(tmp_path):
    with pytest.raises(ParameterError, match="names from: stock"):
        sl.select(["E=1e9"])
    out = tmp_path / "bench"
    assert main(["bench", "bed-state-levers", "--levers", "E=1e9", "--out", str(out)]) == 2
    assert main(["bench", "readers", "--levers", "stock", "--out", str(out)]) == 2
    assert not out.exists()
    # each target checks its own names: a state lever is not a rest lever's
    assert main(["bench", "bed-levers", "--levers", "reference+cell", "--out",
                 str(out)]) == 2


def test_reference_tables_say_where_a_setting_was_switched(tmp_path):
    """A reference run that switched a setting half-way (``--switch-setting``) says so
    under Tables 4-5: the switch time and the values before and after."""
    refs = ref_load.load_references()
    run = refs["runs"][2.0]
    assert run is not None
    note = ref_tables.reference_tables(refs)[0].note
    assert "from 1.59 s dt 2e-05 → 5e-05" in note
    # the note reads the record the window rule reads (reduced/settings_changes.json)
    changes = [*run["changes"],
               {"at_s": 4.63, "changed": {"u_over_umf": [2.0, 1.5]}, "recorded_at": "x"}]
    again = ref_tables.reference_tables({**refs, "runs": {**refs["runs"],
                                                         2.0: {**run, "changes": changes}}})
    assert "from 4.63 s u_over_umf 2 → 1.5" in again[0].note
