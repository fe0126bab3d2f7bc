"""The report from committed fixtures, from nothing, from partial and broken results."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pandas as pd
import pytest

from dpmval.report import load, paths, provenance
from dpmval.report.build import build_report, collect
from dpmval.report.fmt import pct, seconds, sig
from dpmval.report.model import Check
from dpmval.report.tables.bed import _source_label
from tests.report_helpers import FIXTURES, as_float, copy_fixtures, parse

EXPECTED_TABLES = ("table-checks", "table-collisions-1", "table-collisions-2", "table-refdem",
                   "table-collisions-runs", "table-bed-4", "table-bed-5", "table-bed-runs",
                   "table-ergun", "table-bench-0", "table-provenance-env", "table-provenance")
EXPECTED_FIGURES = ("fig-impulse", "fig-force", "fig-overlay", "fig-bed-height",
                    "fig-bed-energy", "fig-ergun")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    results = copy_fixtures(tmp / "results")
    summary = build_report(results, tmp / "reports", pdf=False)
    html = (tmp / "reports" / "index.html").read_text(encoding="utf-8")
    return {"summary": summary, "html": html, "doc": parse(html), "results": results}


def _rel_close(a: float, b: float, rel: float) -> bool:
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)


# ---------------------------------------------------------------------------- formatting

def test_formatting():
    assert sig(4.04859e-05, 5) == "4.0486e-5"
    assert sig(0.97102, 5) == "0.97102"
    assert sig(float("nan")) == "–" and sig(None) == "–"
    assert pct(0.6937) == "+0.69 %" and pct(-34.41, 1) == "-34.4 %"
    assert seconds(0.421) == "0.42 s" and seconds(245) == "4 min 05 s"


# ---------------------------------------------------------------------------- paths

def test_paper_tables_come_from_the_package():
    """The report's Tables 1-5 are the packaged ones (dpmval/paper), nothing beside the repo."""
    from dpmval import paper

    tables = load.load_paper()
    for name in paper.TABLES:
        assert len(tables[name]) == len(paper.table(name)) > 0, name
    assert len(tables["table1"]) + len(tables["table2"]) == 37


def test_layout_finds_fixtures_and_skips_case_folders(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    # a solver case beside the outputs, as `dpmval bed` leaves it
    junk = results / "bed" / "u2umf" / "case"
    (junk / "processor0" / "0.1").mkdir(parents=True)
    (junk / "reduced").mkdir()
    (junk / "reduced" / "series.csv").write_text("time,mean_height_m\n0,1\n", encoding="utf-8")
    (junk / "snap.png").write_bytes(b"x")
    layout = paths.Layout(results)
    assert layout.table("collisions").name == "collisions.csv"
    assert layout.table("bed").name == "bed_summary.csv"
    assert layout.table("ergun").name == "ergun.csv"
    series = layout.series("bed")
    assert sorted(p.parent.name for p in series) == ["u1.25umf", "u1.5umf", "u2umf"]
    assert all("case" not in p.parts for p in series + layout.images("bed"))
    assert [p.name for p in layout.series("collisions")] == ["force_time.csv"]
    assert paths.Layout(tmp_path / "nowhere").table("bed") is None


# ---------------------------------------------------------------------------- full build

def test_every_table_and_figure_present(built):
    doc = built["doc"]
    for tid in EXPECTED_TABLES:
        assert tid in doc.tables, f"table {tid} missing"
        assert doc.tables[tid]["body"], f"table {tid} empty"
    for fid in EXPECTED_FIGURES:
        assert fid in doc.ids, f"figure {fid} missing"


def test_self_contained(built):
    html = built["html"]
    assert "<script src" not in html and "<link" not in html
    assert "http://" not in html.replace("http://www.w3.org", "")
    assert built["doc"].images and all(s.startswith("data:image/") for s in built["doc"].images)


def test_collision_values_match_csv(built):
    csv = pd.read_csv(FIXTURES / "collisions" / "collisions.csv")
    mine = csv[csv["backend"] == "openfoam"].set_index("case")
    doc = built["doc"]
    seen = set()
    for tid, cols in (("table-collisions-1", 5), ("table-collisions-2", 6)):
        t = doc.tables[tid]
        header = t["head"][-1]
        assert header[:5] == ["#", "Δt (s)", "CED (J/m³)", "E (Pa)", "CRS"]
        for row in t["body"]:
            case = int(row[0])
            seen.add(case)
            r = mine.loc[case]
            interp, p_interp = as_float(row[cols]), as_float(row[cols + 1])
            e_run = as_float(row[cols + 3])
            imp, p_imp = as_float(row[cols + 9]), as_float(row[cols + 10])
            err = as_float(row[cols + 12])
            assert _rel_close(interp, r["interp_max_m"], 1e-3)
            assert _rel_close(p_interp, r["paper_interp_max_m"], 1e-3)
            assert _rel_close(e_run, r["e_estimated"], 1e-5)
            assert _rel_close(imp, r["impulse_Ns"], 1e-4)
            assert _rel_close(p_imp, r["paper_impulse_Ns"], 1e-4)
            assert abs(err - r["impulse_error_pct"]) < 0.006
    assert seen == set(mine.index)


def test_paper_parameters_joined(built):
    """Δt, E, CRS come from the paper's Table 1 for each case."""
    t1 = load.load_paper()["table1"].set_index("case")
    for row in built["doc"].tables["table-collisions-1"]["body"]:
        case = int(row[0])
        assert _rel_close(as_float(row[1]), t1.at[case, "dt_s"], 1e-9)
        assert _rel_close(as_float(row[3]), t1.at[case, "youngs_modulus_Pa"], 1e-9)
        assert int(row[4]) == t1.at[case, "collision_resolution_steps"]


def test_bed_tables(built):
    summary = pd.read_csv(FIXTURES / "bed" / "bed_summary.csv")
    t4 = built["doc"].tables["table-bed-4"]["body"]
    paper4 = load.load_paper()["table4"]
    sources = [r[0] for r in t4]
    assert sum(s.startswith("this run") for s in sources) == len(summary)
    for src in ("Experiment", "DPM", "DPMFoam (paper)", "TFM"):
        assert sources.count(src) == 3
    runs = [r for r in t4 if r[0].startswith("this run")]
    for row, (_, s) in zip(runs, summary.sort_values("u_over_umf").iterrows(), strict=True):
        assert _rel_close(as_float(row[1]), s["u_over_umf"], 1e-3)
        assert _rel_close(as_float(row[2]), s["mean_bed_height_m"], 5e-3)
        assert _rel_close(as_float(row[4]), s["rms_bed_height_m"], 5e-2)
        p = paper4[(paper4.source == "DPMFoam") & (abs(paper4.u_over_umf - s.u_over_umf) < .01)]
        dev = (s["mean_bed_height_m"] / p["mean_bed_height_m"].iloc[0] - 1) * 100
        assert abs(as_float(row[3]) - dev) < 0.06
    exp = [r for r in t4 if r[0] == "Experiment"]
    assert [as_float(r[2]) for r in exp] == [0.092, 0.114, 0.135]
    t5 = built["doc"].tables["table-bed-5"]["body"]
    tfm = [r for r in t5 if r[0] == "TFM"]
    assert all(r[-1] == "–" for r in tfm)  # TFM has no rotational energy
    runs5 = [r for r in t5 if r[0].startswith("this run")]
    for row, (_, s) in zip(runs5, summary.sort_values("u_over_umf").iterrows(), strict=True):
        assert _rel_close(as_float(row[2]), s["E_tot_J"], 5e-3)


def test_ergun_table(built):
    csv = pd.read_csv(FIXTURES / "ergun" / "ergun.csv").sort_values("u_over_umf")
    body = built["doc"].tables["table-ergun"]["body"]
    assert len(body) == len(csv)
    for row, (_, r) in zip(body, csv.iterrows(), strict=True):
        assert _rel_close(as_float(row[0]), r["u_m_s"], 1e-3)
        assert _rel_close(as_float(row[2]), r["dp_Pa"], 1e-3)
        assert _rel_close(as_float(row[4]), r["dp_ergun_Pa"], 1e-3)
        assert row[9] == r["regime"]
        if r["u_over_umf"] < 0.6:
            assert row[10].startswith("Ergun")
        elif r["u_over_umf"] > 1.2:
            assert row[10].startswith("bed weight")


# checks whose results the fixtures do not hold: the reference bed run ships in the package
# (decided once it has 3 s of bubbling), the quick bed's case folder and the oblique sweep
NOT_IN_FIXTURES = ("Reference run", "Quick bed", "Oblique")


def _reference_statuses() -> tuple[str, ...]:
    """What the reference runs' checks may read: n/a for a velocity not run yet or whose
    window is not decided (the shipped 2.0 Umf state's 1.84 s), a verdict once it is."""
    refs = load.load_references()
    decided = any(r and r["decided"] for r in refs["runs"].values())
    return ("n/a", "pass", "fail") if decided else ("n/a",)


N_REFERENCE_CHECKS = 6  # a row per velocity (1.25, 1.5, 2.0 Umf), the two trend rows, code to code


def test_summary_lines_with_tolerances(built):
    # columns: against the paper, against the baseline, check (and its scope), value,
    # tolerance
    all_rows = built["doc"].tables["table-checks"]["body"]
    rows = [r for r in all_rows if not r[2].startswith(NOT_IN_FIXTURES)]
    assert len(rows) == 8
    assert all(r[0].startswith("PASS") for r in rows), rows
    reference = [r for r in all_rows if r[2].startswith("Reference run")]
    assert len(reference) == N_REFERENCE_CHECKS and all(
        r[0].lower().startswith(_reference_statuses()) for r in reference)
    tolerances = " ".join(r[4] for r in rows)
    for tol in ("≤ 2 %", "≤ 1 %", "≤ 1e-06", "≤ 5 %", "≤ 3 %"):
        assert tol in tolerances
    assert any("8–10" in r[4] for r in rows)
    ref_pass = sum(r[0].lower().startswith("pass") for r in reference)
    assert built["summary"]["counts"]["pass"] == 8 + ref_pass


def test_refdem_agreement_from_backend_rows(built):
    body = built["doc"].tables["table-refdem"]["body"]
    assert [int(r[0]) for r in body] == [1, 26]
    assert all(as_float(r[1]) < 1e-6 and r[3] == "yes" for r in body)


def test_provenance_lists_every_case_key(built):
    csv = pd.read_csv(FIXTURES / "collisions" / "collisions.csv")
    prov = built["doc"].tables["table-provenance"]["body"]
    keys = {r[4] for r in prov}
    assert {k[:12] for k in csv["key"]} <= keys
    sections = [r[0] for r in prov]
    assert sections.count("collisions") == len(csv)
    assert sections.count("ergun") == len(pd.read_csv(FIXTURES / "ergun" / "ergun.csv"))
    env = {r[0]: r[1] for r in built["doc"].tables["table-provenance-env"]["body"]}
    assert env["dpmval"] and env["git commit"] and env["OpenFOAM"] and env["usable cores"]
    assert "written" in built["html"]  # computed-at shown per section


# ---------------------------------------------------------------------------- degraded

def test_no_results_at_all(tmp_path):
    summary = build_report(tmp_path / "empty", tmp_path / "out", pdf=False)
    html = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    assert summary["overall"] == "incomplete"
    # every check misses its results, but the reference bed run's: it ships in the package
    assert all(c.status == "missing" for c in summary["checks"]
               if not c.name.startswith("Reference run"))
    reference = [c.status for c in summary["checks"] if c.name.startswith("Reference run")]
    assert len(reference) == N_REFERENCE_CHECKS and set(reference) <= set(_reference_statuses())
    for cmd in ("dpmval collisions", "dpmval bed --profile quick",
                "dpmval ergun --profile quick", "dpmval bench"):
        assert cmd in html
    doc = parse(html)
    assert "table-checks" in doc.tables and "table-ergun" not in doc.tables
    # the paper's Table 4/5 values are still shown so a reader sees the targets
    assert "table-bed-4" in doc.tables


def test_partial_results_only_ergun(tmp_path):
    results = tmp_path / "results"
    (results / "ergun").mkdir(parents=True)
    (results / "ergun" / "ergun.csv").write_text(
        (FIXTURES / "ergun" / "ergun.csv").read_text(encoding="utf-8"), encoding="utf-8")
    summary = build_report(results, tmp_path / "out", pdf=False, figures=False)
    by = {c.name: c.status for c in summary["checks"]}
    assert by["Δp vs Ergun below 0.6 Umf"] == "pass"
    assert by["Impulse vs paper's DPMFoam"] == "missing"
    html = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    assert "dpmval collisions" in html and "table-ergun" in parse(html).tables


def test_broken_files_do_not_crash(tmp_path):
    results = tmp_path / "results"
    for sub in ("collisions", "bed", "ergun", "bench"):
        (results / sub).mkdir(parents=True)
    (results / "collisions" / "collisions.csv").write_text("not,a\n\"broken", encoding="utf-8")
    (results / "bed" / "bed_summary.csv").write_text("", encoding="utf-8")
    (results / "ergun" / "ergun.csv").write_text("u_m_s,dp_Pa\nabc,def\n", encoding="utf-8")
    (results / "bench" / "x.json").write_text("{not json", encoding="utf-8")
    (results / "collisions" / "force_time.csv").write_text("case,t_s\n1,2\n", encoding="utf-8")
    summary = build_report(results, tmp_path / "out", pdf=False, figures=False)
    assert summary["html"].is_file()
    assert all(c.status in ("missing", "n/a", "fail") for c in summary["checks"]
               if not c.name.startswith("Reference run"))  # it ships: not broken here


def test_real_result_columns(tmp_path):
    """Extra columns the producers write (table, particles_lost, ...) are fine."""
    results = copy_fixtures(tmp_path / "results")
    bed = pd.read_csv(results / "bed" / "bed_summary.csv")
    bed["particles_lost"] = [0, 0, 3]
    bed["profile"] = "quick"
    bed.to_csv(results / "bed" / "bed_summary.csv", index=False)
    col = pd.read_csv(results / "collisions" / "collisions.csv")
    col["table"] = [1 if c <= 25 else 2 for c in col["case"]]
    col["checks_passed"] = True
    col.to_csv(results / "collisions" / "collisions.csv", index=False)
    ctx = collect(results, figures=False)
    lost = next(c for c in ctx["checks"] if c.name == "No particle lost")
    assert lost.status == "fail" and lost.measured == "3 lost"


# ---------------------------------------------------------------------------- checks

def _checks(results: Path) -> dict[str, Check]:
    return {c.name: c for c in collect(results, figures=False)["checks"]}


def test_collision_checks_fail_outside_tolerance(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    path = results / "collisions" / "collisions.csv"
    df = pd.read_csv(path)
    sel = (df["case"] == 7) & (df["backend"] == "openfoam")
    df.loc[sel, "impulse_Ns"] *= 1.03
    df.loc[sel, "impulse_error_pct"] = (df.loc[sel, "impulse_Ns"] / 4.0758e-5 - 1) * 100
    df.loc[sel, "interp_max_m"] *= 1.025
    df.loc[(df["case"] == 26) & (df["backend"] == "refdem"), "peak_force_N"] *= 1 + 1e-4
    df.to_csv(path, index=False)
    c = _checks(results)
    assert c["Impulse vs paper's DPMFoam"].status == "fail"
    assert "7" in c["Impulse vs paper's DPMFoam"].detail
    assert c["Max interpenetration vs paper"].status == "fail"
    assert c["Reference DEM vs DPMFoam"].status == "fail"
    # case 8 (−34 %) is exempt from the theory check; case 7 now +2.3 % is not
    theory = c["Impulse vs theory m·Δv"]
    assert theory.status == "pass" or "7" in theory.detail


def test_exempt_cases_do_not_fail_theory_check(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    path = results / "collisions" / "collisions.csv"
    df = pd.read_csv(path)
    assert df.loc[df.case == 8, "impulse_error_pct"].abs().max() > 30
    # as DPMFoam v1912 really does: case 8 far from theory and from the paper
    df.loc[df.case == 8, "impulse_Ns"] *= 2.77
    df.loc[df.case == 8, "interp_max_m"] *= 1.9
    df.to_csv(path, index=False)
    c = _checks(results)
    for name in ("Impulse vs theory m·Δv", "Impulse vs paper's DPMFoam",
                 "Max interpenetration vs paper"):
        assert c[name].status == "pass", name
        assert "8–10 exempt" in c[name].tolerance


def test_ergun_checks(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    path = results / "ergun" / "ergun.csv"
    df = pd.read_csv(path)
    df.loc[df.u_over_umf == 0.3, "dp_Pa"] *= 1.06
    df.loc[df.u_over_umf == 1.0, "dp_Pa"] *= 0.5  # between the ranges: not checked
    df.to_csv(path, index=False)
    c = _checks(results)
    assert c["Δp vs Ergun below 0.6 Umf"].status == "fail"
    assert "0.3" in c["Δp vs Ergun below 0.6 Umf"].detail
    assert c["Δp vs bed weight above 1.2 Umf"].status == "pass"
    df.loc[df.u_over_umf == 2.0, "dp_Pa"] = df.loc[df.u_over_umf == 2.0,
                                                   "dp_bed_weight_Pa"] * 0.96
    df.to_csv(path, index=False)
    assert _checks(results)["Δp vs bed weight above 1.2 Umf"].status == "fail"


def test_bed_non_finite_metric_fails(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    path = results / "bed" / "bed_summary.csv"
    df = pd.read_csv(path)
    df.loc[1, "E_tot_J"] = float("nan")
    df.to_csv(path, index=False)
    c = _checks(results)["Bed metrics finite"]
    assert c.status == "fail" and "E_tot_J" in c.detail


@pytest.mark.parametrize(("window_s", "status"), [(0.5, "pass"), (5.0, "fail")])
def test_bed_frequency_may_be_undefined_only_in_a_short_window(tmp_path, window_s, status):
    """No frequency from 0.5 s (< 2 periods of ~2 Hz) is honest; from 5 s it is a fault."""
    results = copy_fixtures(tmp_path / "results")
    path = results / "bed" / "bed_summary.csv"
    df = pd.read_csv(path)
    df.loc[1, "expansion_frequency_Hz"] = float("nan")
    df["window_start_s"], df["window_end_s"] = 1.0, 1.0 + window_s
    df.to_csv(path, index=False)
    c = _checks(results)["Bed metrics finite"]
    assert c.status == status and "expansion_frequency_Hz" in c.detail


# ---------------------------------------------------------------------------- staleness

def test_stale_results_are_flagged(tmp_path):
    repo = tmp_path / "repo"
    (repo / "dpmval" / "commands").mkdir(parents=True)
    code = repo / "dpmval" / "commands" / "ergun.py"
    code.write_text("# producer\n", encoding="utf-8")
    table = tmp_path / "ergun.csv"
    table.write_text("u_m_s\n1\n", encoding="utf-8")
    old = time.time() - 3600
    os.utime(table, (old, old))
    fr = provenance.freshness("ergun", table, None, repo_root=repo)
    assert fr.stale and fr.code_file == "dpmval/commands/ergun.py"
    os.utime(code, (old - 60, old - 60))
    assert not provenance.freshness("ergun", table, None, repo_root=repo).stale


def test_stale_banner_in_html(tmp_path, monkeypatch):
    results = copy_fixtures(tmp_path / "results")
    old = time.time() - 10 * 365 * 86400
    os.utime(results / "ergun" / "ergun.csv", (old, old))
    monkeypatch.setattr(paths, "producer_files", lambda s, r=None: [Path(provenance.__file__)])
    summary = build_report(results, tmp_path / "out", pdf=False, figures=False)
    html = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    assert "Possibly stale" in html
    erg = [c for c in summary["checks"] if c.section == "ergun"]
    assert all(c.stale for c in erg)
    assert summary["overall"] != "pass"


def test_computed_at_from_cache(tmp_path, monkeypatch):
    """A case key found in the result cache shows when its solver run was stored."""
    from dpmval.cache import ResultCache

    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "cache"))
    results = copy_fixtures(tmp_path / "results")
    key = pd.read_csv(results / "collisions" / "collisions.csv")["key"].iloc[0]
    ResultCache(tmp_path / "cache").put(key, {"stored_at": "2024-01-02T03:04:05+0000"})
    rows = provenance.provenance_rows({"collisions": load.load_collisions(paths.Layout(results),
                                                              load.load_paper())})
    hit = [r for r in rows if r["key"] == key]
    assert hit and hit[0]["in_cache"] and hit[0]["run_at"] is not None


# ---------------------------------------------------------------------------- CLI

def test_cli_report(tmp_path, capsys):
    from dpmval.cli import main

    results = copy_fixtures(tmp_path / "results")
    code = main(["report", "--results", str(results), "--out", str(tmp_path / "r"),
                 "--no-pdf"])
    out = capsys.readouterr().out
    assert code == 0 and (tmp_path / "r" / "index.html").is_file()
    assert "PASS" in out and "html:" in out


@pytest.mark.solver
def test_report_from_a_real_run(tmp_path):
    """Produce real results with the solver (a few collision cases on both backends),
    build the report from them, and find their numbers in its tables."""
    from dpmval.cli import main

    results = tmp_path / "results"
    assert main(["collisions", "--cases", "1,14,26", "--backend", "both",
                 "--out", str(results / "collisions")]) == 0
    summary = build_report(results, tmp_path / "out", pdf=False)
    doc = parse(summary["html"].read_text(encoding="utf-8"))
    produced = pd.read_csv(results / "collisions" / "collisions.csv")
    rows = {int(r[0]): r for r in doc.tables["table-collisions-1"]["body"]
            + doc.tables["table-collisions-2"]["body"]}
    assert sorted(rows) == [1, 14, 26]
    for _, run in produced[produced["backend"] == "openfoam"].iterrows():
        row = rows[int(run["case"])]
        assert sig(run["impulse_Ns"], 5) in row and sig(run["interp_max_m"]) in row
    checks = {x.name: x.status for x in summary["checks"] if x.section == "collisions"}
    assert checks and all(status == "pass" for status in checks.values()), checks


# ---------------------------------------------------------------------------- producer format

PRODUCER = FIXTURES.parent / "producer_format"


def test_real_collisions_output(tmp_path):
    """The report reads what `dpmval collisions --backend both` really writes."""
    import shutil

    results = tmp_path / "results"
    shutil.copytree(PRODUCER, results, copy_function=shutil.copy)
    summary = build_report(results, tmp_path / "out", pdf=False)
    c = {x.name: x for x in summary["checks"] if x.section == "collisions"}
    assert all(x.status == "pass" for x in c.values()), c
    html = summary["html"].read_text(encoding="utf-8")
    doc = parse(html)
    assert [int(r[0]) for r in doc.tables["table-refdem"]["body"]] == [1, 8, 17, 26]
    assert "20 of 20 pass" in html
    assert "4.0482e-5 N·s (Table 1)" in html  # m·Δv at the simulated 0.9932 m/s
    rows = {int(r[0]): r for r in doc.tables["table-collisions-1"]["body"]}
    csv = pd.read_csv(PRODUCER / "collisions" / "collisions.csv")
    foam = csv[csv.backend == "openfoam"].set_index("case")
    assert _rel_close(as_float(rows[8][14]), foam.at[8, "impulse_Ns"], 1e-4)
    assert "exempt" in html
    for fid in ("fig-force", "fig-overlay"):
        assert fid in doc.ids


def test_bed_key_from_run_folder(tmp_path):
    results = copy_fixtures(tmp_path / "results")
    (results / "bed" / "u1.5umf" / "result.json").write_text(
        '{"key": "' + "ab" * 32 + '", "stored_at": "2026-01-02T03:04:05+0000", '
        '"parameters": {"u_over_umf": 1.5}}', encoding="utf-8")
    secs = {"bed": load.load_bed(paths.Layout(results))}
    rows = {r["case"]: r for r in provenance.provenance_rows(secs)}
    assert rows["u/Umf = 1.5"]["key"] == "ab" * 32
    assert rows["u/Umf = 1.5"]["run_at"] is not None
    assert rows["u/Umf = 2"]["key"] is None


def test_a_refdem_bed_row_is_named_as_refdem_s(tmp_path):
    """A row of ``dpmval bed --backend refdem`` in bed_summary.csv is the reference CFD-DEM's,
    not DPMFoam's: the Tables 4-5 analogues say so beside DPMFoam's own row."""
    results = copy_fixtures(tmp_path / "results")
    path = results / "bed" / "bed_summary.csv"
    df = pd.read_csv(path)
    extra = df[df.u_over_umf == 2.0].copy()
    extra["label"], extra["backend"] = "u2umf-refdem", "refdem"
    pd.concat([df, extra]).to_csv(path, index=False)
    data = load.load_bed(paths.Layout(results))
    rows = [r for r in load.bed_comparison(data, load.load_paper(), "table4",
                                           ("mean_bed_height_m",))
            if r["kind"] == "run" and abs(r["u"] - 2.0) < 0.01]
    assert sorted(r["source"] for r in rows) == ["this run", "this run (refdem)"]
    assert sorted(_source_label(r) for r in rows) == ["this run (DPMFoam)", "this run (refdem)"]
