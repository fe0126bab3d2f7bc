"""The one window rule (metrics.stationarity), the Tables 4-5 verdicts (metrics.tables45)
and the reference runs found by their velocity (report.load.reference): on synthetic
traces, on the shipped 2.0 Umf state, and on a 1.5 Umf fixture built from it in a tmp dir
(``$DPMVAL_STATE_DIR``; nothing is shipped)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dpmval import paper
from dpmval.bench.frequency import ar1
from dpmval.metrics import stationarity as st
from dpmval.metrics import tables45 as t45
from dpmval.report import reference_checks as rc
from dpmval.report.load import reference as ref_load
from dpmval.report.tables import reference as ref_tables
from dpmval.scenes.bed.collect import collect_bed, run_window
from dpmval.scenes.bed.state import STATE_ENV, case_params
from dpmval.scenes.bed.verify import write_state_manifest

T = np.arange(1, 601) * 0.01  # 6 s at the bed's 0.01 s snapshots


def _bubbling(rng, t=T):
    return (0.1 + 0.005 * np.sin(2 * np.pi * 2 * t + rng.uniform(0, 2 * np.pi))
            + 0.004 * ar1(len(t), 0.1, rng))


# ---------------------------------------------------------------------------- the rule

def test_rule_cuts_a_start_up_and_never_starts_before_the_last_switch():
    rng = np.random.default_rng(3)
    starts, means = [], []
    for _ in range(40):
        h = _bubbling(rng) + 0.04 * np.exp(-T / 0.3)  # a settling start-up
        w = st.stationary_window(T, h)
        starts.append(w.start)
        means.append(h[T >= w.start].mean())
    # MSER cuts where the start-up (40 mm, 0.3 s) has sunk into the noise (~6 mm at
    # 0.56 s): the kept window's mean is the stationary one to within its own noise
    assert np.median(starts) > 0.4 and np.mean(means) == pytest.approx(0.1, abs=1e-3)
    h = _bubbling(rng)
    changes = [{"at_s": 1.0, "changed": {"dt": [2e-5, 5e-5]}},
               {"at_s": 2.5, "changed": {"u_over_umf": [2.0, 1.5]}}]
    w = st.stationary_window(T, h, changes)
    assert w.switch_at == 2.5 and w.search_start > 2.5 and w.start >= w.search_start
    assert st.last_switch([]) is None and st.last_switch(changes) == 2.5


def test_rule_verdicts_stationary_drifting_transient_too_short():
    rng = np.random.default_rng(5)
    calm = [st.stationary_window(T, _bubbling(rng)) for _ in range(40)]
    assert sum(w.verdict == "stationary" for w in calm) >= 0.8 * 40
    assert all(w.decided == (w.verdict == "stationary" and w.length >= 3.0) for w in calm)
    drift = [st.stationary_window(T, _bubbling(rng) + 0.004 * T) for _ in range(40)]
    assert sum(w.verdict != "stationary" for w in drift) >= 0.8 * 40
    # a ramp that never settles: MSER's cut sits at its bound (half the record)
    ramp = st.stationary_window(T, 0.1 + 0.01 * T)
    assert ramp.verdict in ("transient", "drifting") and not ramp.decided
    assert ramp.mser_at_bound == (ramp.verdict == "transient")
    short = st.stationary_window(T[:30], _bubbling(rng)[:30])
    assert short.verdict == "too short" and not short.decided
    # a stationary window shorter than the minimum: shown, not decided, and says why
    w = st.stationary_window(T[:250], _bubbling(rng)[:250])
    if w.verdict == "stationary":
        assert not w.decided and f"< {paper.tolerance('bed_min_window_s'):g} s" in w.status


def test_mser_bound_is_what_mser_can_return():
    from dpmval.metrics.ergun import mser_truncation

    x = np.linspace(1, 0, 203)  # a monotone ramp: MSER cuts as much as it may
    assert mser_truncation(x) == st.mser_bound(len(x)) > 0


def test_shipped_state_window_is_the_mser_cut_after_its_switch():
    """The issue's numbers: the 2.0 Umf state at 4.63 s averages 2.79-4.63 s (MSER-5
    after the dt switch at 1.59 s), 1.84 s < 3 s: shown, every verdict n/a."""
    sdir = ref_load.reference_dir()
    w = run_window(sdir)
    assert w.switch_at == 1.59 and w.verdict == "stationary"
    assert w.start == pytest.approx(2.79) and w.end == pytest.approx(4.63)
    assert not w.decided and w.length == pytest.approx(1.84)
    result, _ = collect_bed(sdir, case_params(sdir))
    assert result["window_start_s"] == pytest.approx(2.79) and not result["window_decided"]
    assert result["mean_bed_height_m"] == pytest.approx(0.1128, abs=1e-4)
    assert result["E_tot_J"] == pytest.approx(0.616, abs=1e-3)


# ---------------------------------------------------------------------------- verdicts

def test_tolerance_is_the_largest_of_floor_model_spread_and_two_se():
    # <h_p> at 2.0 Umf: DPM 0.120, DPMFoam 0.116, TFM 0.118: spread 3.4 % < the 5 % floor
    assert t45.model_spread_pct("mean_bed_height_m", 2.0) == pytest.approx(100 * 0.004 / 0.116)
    tol, basis = t45.tolerance_pct("mean_bed_height_m", 2.0, 0.001, 0.116)
    assert tol == 5.0 and "floor" in basis
    tol, basis = t45.tolerance_pct("mean_bed_height_m", 2.0, 0.004, 0.116)
    assert tol == pytest.approx(200 * 0.004 / 0.116) and "SE" in basis
    # E_tot at 2.0 Umf: 0.660, 0.627, 0.619: 6.5 % > 5 %
    tol, basis = t45.tolerance_pct("E_tot_J", 2.0, 0.001, 0.627)
    assert tol == pytest.approx(100 * 0.041 / 0.627) and "spread" in basis
    # E_rot: TFM has none, the spread is DPM's and DPMFoam's
    assert t45.model_spread_pct("E_rot_pct", 1.25) == pytest.approx(100 * 0.02 / 0.04)


def test_verdicts_pass_fail_by_how_much_and_n_a():
    stats = {c.key: float(t45.paper_rows(1.5)["DPMFoam"][c.key]) for c in t45.COLUMNS}
    stats.update({c.se_key: 0.0 for c in t45.COLUMNS})
    stats["mean_bed_height_m"] *= 1.2  # 20 % above the paper's 0.094 m
    vs = {v.key: v for v in t45.verdicts(stats, 1.5, True)}
    assert all(v.status == "pass" for k, v in vs.items() if k != "mean_bed_height_m")
    h = vs["mean_bed_height_m"]
    assert h.status == "fail" and h.dev_pct == pytest.approx(20.0)
    assert h.miss_pct == pytest.approx(20.0 - h.tol_pct) and "by" in h.detail
    undecided = t45.verdicts(stats, 1.5, False, "window 4.7–6.1 s: 1.40 s < 3 s")
    assert {v.status for v in undecided} == {"n/a"}
    assert "1.40 s < 3 s" in undecided[0].detail
    assert {v.status for v in t45.verdicts(None, 1.25, True)} == {"n/a"}
    assert t45.verdicts(None, 1.25, True)[0].detail == "not run yet"


def test_trend_check():
    def s(h, e):
        return {"mean_bed_height_m": h, "mean_bed_height_se_m": 0.001, "E_tot_J": e,
                "E_tot_se_J": 0.005}

    by = {1.25: s(0.083, 0.43), 1.5: s(0.094, 0.49), 2.0: s(0.116, 0.63)}
    yes = dict.fromkeys(by, True)
    assert t45.trend_check(by, yes, "mean_bed_height_m")["status"] == "pass"
    by[2.0] = s(0.09, 0.63)
    assert t45.trend_check(by, yes, "mean_bed_height_m")["status"] == "fail"
    assert t45.trend_check(by, {**yes, 1.5: False}, "E_tot_J")["status"] == "n/a"
    assert t45.trend_check({2.0: by[2.0]}, yes, "E_tot_J")["status"] == "n/a"


# ---------------------------------------------------------------------------- the report

def _fixture_state(root: Path, u: float) -> Path:
    """A copy of the shipped 2.0 Umf state's store (not its restart archives) that says
    it ran at ``u``: only for the report's path of that velocity, in a tmp dir."""
    src = ref_load.reference_dir()
    dest = root / f"fixture-u{u:g}"
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("restart-*.tar.xz"))
    for name in ("state.json", "case.json"):
        meta = json.loads((dest / name).read_text(encoding="utf-8"))
        meta["parameters"]["u_over_umf"] = u
        (dest / name).write_text(json.dumps(meta), encoding="utf-8")
    write_state_manifest(dest)  # a deliberate change: the copy's own manifest
    return dest


def test_states_are_found_by_velocity_and_a_missing_one_is_not_run_yet(tmp_path,
                                                                         monkeypatch):
    fixture = _fixture_state(tmp_path, 1.5)
    monkeypatch.setenv(STATE_ENV, str(tmp_path))
    found = ref_load.find_states()
    assert found[1.5] == fixture and found[2.0] == ref_load.reference_dir()
    assert 1.25 not in found
    refs = ref_load.load_references()
    assert refs["runs"][1.25] is None
    r15 = refs["runs"][1.5]
    assert r15["u"] == 1.5 and not r15["decided"]
    # held to the 1.5 Umf row of the paper, not the 2.0 one
    h = next(v for v in r15["verdicts"] if v["key"] == "mean_bed_height_m")
    assert h["paper"] == 0.094 and h["status"] == "n/a" and "1.84 s < 3 s" in h["detail"]
    checks = {c.name: c for c in rc.reference_checks(refs)}
    c125 = checks[rc.check_name(1.25)]
    assert c125.status == "n/a" and c125.measured == "not run yet"
    c15 = checks[rc.check_name(1.5)]
    assert c15.status == "n/a" and "1.84 s < 3 s" in c15.measured
    assert all(c.status == "n/a" for c in checks.values())
    t4 = ref_tables.reference_tables(refs)[0]
    labels = [r[1]["text"] for r in t4.rows]
    assert labels.count("this project: not run yet") == 1  # 1.25 Umf
    assert sum(x.startswith("this project (4.63 s simulated; window 2.79–4.63 s)")
               for x in labels) == 2
    assert "1.84 s < 3 s" in t4.note and "not run yet" in t4.note
    # the 1.84 s window's frequency has no SE (the study covers 2-5 s) and says so
    run_rows = [r for r in t4.rows if r[1]["text"].startswith("this project (")]
    freq = run_rows[-1][-1]
    assert freq["text"].endswith("(no SE)") and "2–5 s" in freq["title"]
    assert "±" in run_rows[-1][2]["text"]  # <h_p> has its batch-means SE


def test_fig10_fig11_and_maps_draw_for_the_fixture(tmp_path, monkeypatch):
    from dpmval.report import reference_figures as rf

    _fixture_state(tmp_path, 1.5)
    monkeypatch.setenv(STATE_ENV, str(tmp_path))
    refs = ref_load.load_references()
    for uri in (rf.fig10(refs), rf.fig11(refs), rf.maps(refs["runs"][1.5]), rf.trend(refs)):
        assert uri and uri.startswith("data:image/png;base64,")
    assert rf.maps(None) is None and rf.fig10(refs, u=1.25) is None


def test_a_decided_window_gives_verdicts(tmp_path, monkeypatch):
    """A fixture whose record holds a stationary window of >= 3 s (its last 1.84 s
    repeated behind itself, in a tmp dir): every column is judged."""
    dest = _fixture_state(tmp_path, 1.5)
    series = dest / "reduced" / "series.csv"
    lines = series.read_text(encoding="utf-8").splitlines()
    rows = [r.split(",") for r in lines[1:]]
    tail = [r for r in rows if float(r[0]) > 2.785]
    last = float(rows[-1][0])
    extra = [[f"{last + 0.01 * (i + 1):.2f}"] + r[1:] for i, r in enumerate(tail)]
    series.write_text("\n".join([lines[0]] + [",".join(r) for r in rows + extra]) + "\n",
                      encoding="utf-8")
    write_state_manifest(dest)
    monkeypatch.setenv(STATE_ENV, str(tmp_path))
    run = ref_load.load_references()["runs"][1.5]
    assert run["window"]["length"] >= 3.0 and run["decided"], run["window"]
    statuses = {v["key"]: v["status"] for v in run["verdicts"]}
    assert set(statuses.values()) <= {"pass", "fail"} and len(statuses) == 8
    check = rc.velocity_check(1.5, run)
    assert check.status in ("pass", "fail")
    if check.status == "fail":
        assert "misses" in check.measured and "points" in check.measured


def test_bed_summary_carries_the_window_and_the_verdicts(tmp_path):
    """bed_summary.csv from the shipped state's store (no solver): the rule's window,
    the SEs and a verdict per column, n/a while the window is 1.84 s."""
    import csv

    from dpmval.scenes.bed.outputs import write_run_outputs, write_summary

    sdir = ref_load.reference_dir()
    params = case_params(sdir)
    result, arrays = collect_bed(sdir, params)
    row = write_run_outputs({**result, "parameters": params, "arrays": arrays},
                            tmp_path / "u2umf", label="u2umf", profile="paper")
    path = write_summary([row], tmp_path / "bed_summary.csv")
    got = next(csv.DictReader(open(path, encoding="utf-8")))
    assert float(got["window_start_s"]) == pytest.approx(2.79)
    assert got["window_verdict"] == "stationary" and got["window_decided"] == "False"
    assert "1.84 s < 3 s" in got["window_status"] and float(got["last_switch_s"]) == 1.59
    assert float(got["mean_bed_height_se_m"]) > 0 and float(got["E_tot_se_J"]) > 0
    for c in t45.COLUMNS:
        assert got[f"{c.key}_verdict"] == "n/a", c.key
    assert float(got["mean_bed_height_m_dev_pct"]) == pytest.approx(-2.7, abs=0.1)


def test_velocity_switch_marks_the_stretch_run_at_the_other_velocity():
    """A run started from another velocity's state: its figures grey out what its
    record holds from before the switch (found in the record the window rule reads)."""
    from dpmval.report import reference_figures as rf

    dt = {"at_s": 1.59, "changed": {"dt": [2e-05, 5e-05]}}
    u = {"at_s": 4.63, "changed": {"u_over_umf": [2.0, 1.5]}}
    assert rf.velocity_switch({"changes": [dt, u]}) == (4.63, 2.0)
    assert rf.velocity_switch({"changes": [dt]}) is None
    assert rf.velocity_switch({"changes": []}) is None


def test_the_window_table_sets_trailing_windows_beside_the_rule_s():
    """What the window does (the report's table): on the shipped 2.0 Umf state (switched
    at 1.59 s, the rule's window 2.79-4.63 s) the last 1, 2 and 3 s fit after the switch
    and 5 s does not; the last 1 s lies inside the stationary window, 2 and 3 s reach back
    into the transient; every row's ⟨h_p⟩ is the series' own mean over its window."""
    from dpmval.metrics.stationarity import trailing_windows

    assert trailing_windows(1.59, 4.63) == [(3.63, 4.63), (2.63, 4.63),
                                            pytest.approx((1.63, 4.63))]
    assert trailing_windows(0.0, 0.5) == []
    refs = ref_load.load_references()
    run = refs["runs"][2.0]
    rows = run["windows"]
    assert [w["label"] for w in rows] == ["the one rule (MSER-5)", "last 1 s", "last 2 s",
                                          "last 3 s"]
    assert [w["inside"] for w in rows] == [True, True, False, False]
    assert rows[0]["stats"]["mean_bed_height_m"] == run["stats"]["mean_bed_height_m"]
    t, h = run["series"]["time"], run["series"]["mean_height_m"]
    for w in rows:
        sel = (t > w["start"] + 1e-9) & (t <= w["end"] + 1e-9)
        assert w["stats"]["mean_bed_height_m"] == pytest.approx(h[sel].mean(), rel=2e-3)
    table = ref_tables.window_table(refs)
    two = [r for r in table.rows if r[0]["text"] == "2.0"]
    assert len(two) == 4 and two[2][3]["text"] == "no: reaches back into the transient"
    assert "±" in two[1][4]["text"] and "paper's protocol" in table.note
    assert any(t.id == "table-bed-ref-windows" for t in ref_tables.reference_tables(refs))


def test_the_protocol_table_holds_refdem_s_runs_beside_dpmfoam_s(tmp_path, monkeypatch):
    """The paper's protocol on refdem (issue 30 item 5): with no refdem state every
    velocity is "not run yet"; a refdem state (here the shipped 2.0 Umf store marked as
    refdem's) is found for its velocity without displacing DPMFoam's reference run, says
    how far it got, and once it reaches the protocol's end (shortened to 4 s with a 2 s
    window for the test) is averaged over its last window, its comparison with DPMFoam's
    n/a while DPMFoam's window is not decided (the numbers kept)."""
    from dpmval.metrics import bed as bm

    refs = ref_load.load_references()
    none = ref_load.load_protocol(refs, [tmp_path])
    assert {r["status"] for r in none["rows"].values()} == {"not run yet"}
    assert ref_tables.protocol_table({**refs, "protocol": none}).rows[0][1]["text"] == \
        "refdem (not run yet)"
    fixture = _fixture_state(tmp_path, 2.0)
    meta = json.loads((fixture / "state.json").read_text(encoding="utf-8"))
    meta["backend"] = "refdem"
    (fixture / "state.json").write_text(json.dumps(meta), encoding="utf-8")
    write_state_manifest(fixture)
    monkeypatch.setenv(STATE_ENV, str(tmp_path))
    refs = ref_load.load_references()
    assert refs["runs"][2.0]["dir"] == ref_load.reference_dir()  # DPMFoam's, not refdem's
    row = ref_load.load_protocol(refs)["rows"][2.0]
    assert row["run"]["dir"] == fixture and row["status"] == "at 4.63 s of 20 s"
    assert row["stats"] is None and not row["complete"]  # 5 s do not fit after 1.59 s
    assert {c["status"] for c in row["columns"]} == {"n/a"}
    monkeypatch.setattr(bm, "PROTOCOL_END_S", 4.0)
    monkeypatch.setattr(bm, "PROTOCOL_WINDOW_S", 2.0)
    proto = ref_load.load_protocol(refs)
    row = proto["rows"][2.0]
    assert row["complete"] and row["status"] == "last 2 s: 2.63–4.63 s"
    last2 = next(w for w in refs["runs"][2.0]["windows"] if w["label"] == "last 2 s")
    assert row["stats"]["mean_bed_height_m"] == last2["stats"]["mean_bed_height_m"]
    h = next(c for c in row["columns"] if c["key"] == "mean_bed_height_m")
    assert h["status"] == "n/a" and h["detail"] == "DPMFoam's window is not decided"
    assert h["b"] == refs["runs"][2.0]["stats"]["mean_bed_height_m"]
    table = ref_tables.protocol_table({**refs, "protocol": proto})
    two = [r for r in table.rows if r[0]["text"] == "2.0"]
    assert two[0][1]["text"] == "refdem (last 2 s: 2.63–4.63 s)" and "±" in two[0][2]["text"]
    assert two[1][1]["text"].startswith("DPMFoam: window 2.79–4.63 s")
    assert two[2][2]["text"] == "n/a" and "2 combined SE" in table.note


def test_projected_end_of_a_run_given_stop_window_s():
    """Where the live page expects a run to end: end_time without a stop; with one, where
    the window from MSER-5's cut would hold it (never past end_time); end_time as a bound
    while the window is transient (its cut moves as the run grows)."""
    t = np.arange(1, 401) * 0.01
    rng = np.random.default_rng(1)
    steady = st.stationary_window(t, 0.1 + 0.002 * rng.standard_normal(len(t)))
    assert steady.verdict == "stationary"
    assert st.projected_end(steady, 0.0, 12.0) == (12.0, "end_time")
    end, why = st.projected_end(steady, 3.0, 12.0)
    assert end == pytest.approx(steady.start + 3.0) and "if MSER-5's cut stays" in why
    assert st.projected_end(steady, 20.0, 12.0)[0] == 12.0
    rising = st.stationary_window(t, 0.05 + 0.02 * t)
    assert rising.verdict != "stationary"
    end, why = st.projected_end(rising, 3.0, 12.0)
    assert end == 12.0 and "no stop projected" in why
