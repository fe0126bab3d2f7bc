"""The baseline of DPMFoam v1912's known deviations: its data, the second verdict, the gates
and the one-sentence summary; then, on the real solver, the gates on real results.

The pure tests build :class:`~dpmval.report.model.Check` rows by hand; the solver test runs
one collision at a changed set-up and judges it against the shipped baseline (the smoke
oblique run's gates are checked on the run tests/test_oblique.py already makes).
"""

from __future__ import annotations

import json
import shutil

import pytest

from dpmval import baseline as baseline_data
from dpmval.baseline import Baseline, Row
from dpmval.cli import main
from dpmval.errors import ParameterError
from dpmval.metrics.bands import band_rule, prediction_band
from dpmval.report import baseline as rb
from dpmval.report import baseline_update as bu
from dpmval.report.model import Check


def check(key: str, status: str, value: float, scope: str = "s", name: str = "") -> Check:
    return Check("oblique", name or key, "2 %", status, measured=f"{value:+.2f} %", key=key,
                 scope=scope, value=value)


def base(*rows: Row) -> Baseline:
    return Baseline({(r.key, r.scope): r for r in rows}, {"label": "DPMFoam v1912"})


def row(key: str, status: str, value: float, half: float, scope: str = "s",
        cause: str = "") -> Row:
    return Row(key, scope, key, status, value, value - half, value + half, "members", cause,
               "docs/oblique.md" if cause else "")


KNOWN = row("jt", "fail", -15.96, 1e-9, cause="the spring reset")
FINE = row("agree", "pass", 3e-12, 2e-13)


def kinds(checks: list[Check], b: Baseline) -> list[str]:
    rb.compare(checks, b)
    return [c.baseline.kind for c in checks]


def test_verdicts_against_the_baseline():
    b = base(KNOWN, FINE)
    assert kinds([check("jt", "fail", -15.96), check("agree", "pass", 3.1e-12)], b) == \
        ["as known", "as known"]
    # outside the band in either direction is news, named with the move
    worse, better = check("jt", "fail", -18.0), check("jt", "fail", -12.0)
    assert kinds([worse, better], b) == ["worse", "better"]
    assert "-15.96 → -18" in worse.baseline.text and "band" in worse.baseline.text
    assert kinds([check("jt", "pass", -1.0)], b) == ["better"]
    assert kinds([check("agree", "fail", 2e-9)], b) == ["new failure"]
    # a scope the baseline never measured: a pass is only new, a failure a new failure
    other = [check("jt", "fail", -15.96, scope="paper profile"),
             check("agree", "pass", 3e-12, scope="paper profile"),
             check("unknown", "fail", 1.0)]
    assert kinds(other, b) == ["new failure", "new", "new failure"]
    assert "measured it over s only" in other[0].baseline.text
    missing = Check("bed", "quick", "–", "missing", key="q")
    assert kinds([missing], b) == ["no result"]


def test_reference_run_checks_are_the_shipped_states_own():
    """A check of the shipped reference run (anchor bed-reference) follows the state: known
    whatever its value, its name or its row (the windows may change under it)."""
    c = Check("bed", "Reference run: RMS⟨h_p⟩ vs paper DPMFoam (2.0 Umf)", "5 %", "fail",
              measured="+30 %", anchor="bed-reference", value=30.0)
    assert kinds([c], base()) == ["as known"]
    assert c.baseline.row.from_state and "docs/bed.md" in c.baseline.row.reference


def test_the_gates():
    b = base(KNOWN, FINE)
    known = [check("jt", "fail", -15.96), check("agree", "pass", 3e-12)]
    rb.compare(known, b)
    assert [c.key for c in rb.gate(known, "paper")] == ["jt"]
    assert rb.gate(known, "baseline") == []
    moved = [check("jt", "fail", -15.96), check("agree", "pass", 9e-12)]
    rb.compare(moved, b)
    assert [c.key for c in rb.gate(moved, "baseline")] == ["agree"]
    (line,) = rb.gate_lines(moved, "baseline")
    assert line.startswith("agree [s]: worse,") and "→" in line
    with pytest.raises(ValueError):
        rb.gate(moved, "none")


def test_one_sentence_says_both_verdicts():
    b = base(KNOWN, row("spin", "fail", -15.96, 1e-9), FINE)
    checks = [check("jt", "fail", -15.96), check("spin", "fail", -15.96),
              check("agree", "pass", 3e-12),
              Check("bed", "quick", "–", "missing", key="q")]
    rb.compare(checks, b)
    assert rb.sentence(checks, b) == ("1 pass, 2 fail, 1 missing against the paper — all 2 "
                                      "known deviations of DPMFoam v1912, unchanged")
    checks[1].value = -20.0
    checks[2].status, checks[2].value = "fail", 1e-8
    rb.compare(checks, b)
    text = rb.sentence(checks, b)
    assert text.startswith("0 pass, 3 fail, 1 missing against the paper — 1 known deviation "
                           "of DPMFoam v1912, unchanged; 1 new failure: agree; 1 value "
                           "outside the baseline band: spin worse, -15.96 → -20")
    assert rb.sentence(checks, None).endswith("(no baseline to compare with)")


def test_measure_takes_the_band_from_the_members():
    main = [check("jt", "fail", -15.96), check("agree", "pass", 3.0e-12),
            check("lonely", "pass", 1.0), check("alone", "fail", 45.0),
            Check("bed", "x", "–", "missing", key="x")]
    members = {"m1 (round-off)": [check("jt", "fail", -15.97), check("agree", "pass", 3.2e-12)],
               "m2 (1 rank)": [check("agree", "pass", 2.9e-12),
                               check("jt", "fail", -15.0, scope="other")]}
    previous = base(row("jt", "fail", -15.0, 0.1, cause="the spring reset"),
                    row("lonely", "pass", 0.5, 0.25))
    rows = {r.key: r for r in bu.measure(main, members, previous)}
    assert set(rows) == {"jt", "agree", "lonely", "alone"}  # nothing for a missing check
    jt = rows["jt"]  # two realisations: their mean ± t(1, 0.995)·s·√1.5 = ±63.657·0.00707·1.225
    assert jt.samples == (-15.96, -15.97)
    assert (jt.value, jt.low, jt.high) == (-15.96, pytest.approx(-15.965 - 0.55128, abs=1e-5),
                                           pytest.approx(-15.965 + 0.55128, abs=1e-5))
    assert jt.cause == "the spring reset" and "m1 (round-off)" in jt.band_source
    assert jt.band_source.startswith(band_rule(2) + ": the main results and m1")
    agree = rows["agree"]
    assert agree.samples == (3.0e-12, 3.2e-12, 2.9e-12)
    assert (agree.low, agree.high) == prediction_band(agree.samples)
    assert "m2 (1 rank)" in agree.band_source
    lonely = rows["lonely"]  # no member: the previous width, around the new value
    assert (lonely.low, lonely.high) == (0.75, 1.25) and "kept" in lonely.band_source
    alone = rows["alone"]  # one realisation and nothing before: no band, pass/fail only
    assert alone.low is None and alone.high is None and "not measured" in alone.band_source
    later = [check("alone", "fail", 38.0), check("alone2", "fail", 1.0)]
    assert kinds(later[:1], base(alone)) == ["as known"]
    assert "only pass/fail" in later[0].baseline.text
    assert kinds([check("alone", "pass", 1.0)], base(alone)) == ["better"]


def test_the_band_is_a_prediction_interval_for_one_more_realisation():
    """The textbook numbers: t(2, 0.995) = 9.925 (three realisations), the range kept where
    it is wider, a zero-width band for values that agree, a refusal for no or bad values."""
    low, high = prediction_band([1.0, 2.0, 3.0])  # mean 2, s 1: ±9.9248·√(4/3) = ±11.4602
    assert low == pytest.approx(2 - 11.4602, abs=1e-4) and high == pytest.approx(2 + 11.4602,
                                                                                  abs=1e-4)
    assert prediction_band([5.0, 5.0, 5.0]) == (5.0, 5.0)
    assert prediction_band([7.0]) == (7.0, 7.0)
    low, high = prediction_band([1.0, 2.0, 3.0], level=0.5)  # t(2, 0.75) = 0.8165: ±0.943
    assert (low, high) == (1.0, 3.0)  # narrower than the range: the range
    many = [0.0, 1.0] * 50  # n = 100: t(99, 0.995) = 2.626, s = 0.5025, half-width 1.326
    assert prediction_band(many)[1] == pytest.approx(0.5 + 1.3264, abs=1e-4)
    for bad in ([], [1.0, float("nan")]):
        with pytest.raises(ValueError):
            prediction_band(bad)


def test_the_first_fresh_machine_stays_inside_a_band_of_the_two_before():
    """The case that made the rule: the quick bed's momentum residual on two realisations
    of one machine (20.85, 19.02 % of W) and then a fresh machine's 20.88. The range of the
    two left it; the prediction interval of the two holds it, and of the three a doubled
    residual (a regression) still falls outside."""
    two = prediction_band([20.852201324780655, 19.0151579148033])
    assert two[0] <= 20.87821497070004 <= two[1]
    three = prediction_band([20.852201324780655, 19.0151579148033, 20.87821497070004])
    assert three[0] < 19.0 and three[1] < 2 * 20.85


def test_baseline_file_round_trip_and_bad_files(tmp_path):
    rows = [KNOWN, FINE, Row("sam", "s", "sam", "pass", 1.0, 0.0, 2.0, "m", samples=(1.0, 1.5))]
    path = tmp_path / "b.json"
    path.write_text(baseline_data.dumps(rows, {"label": "DPMFoam v1912", "commit": "abc"}),
                    encoding="utf-8")
    b = baseline_data.load(path)
    assert b.label == "DPMFoam v1912" and b.row("jt", "s") == KNOWN
    assert b.row("sam", "s") == rows[2]
    assert json.loads(path.read_text(encoding="utf-8"))["provenance"]["commit"] == "abc"
    for bad in ("", "{}", '{"rows": [{"key": 1}]}'):
        path.write_text(bad, encoding="utf-8")
        with pytest.raises(ParameterError):
            baseline_data.load(path)


def test_the_shipped_baseline():
    """Every row: a band that holds its value, measured over members (or the shipped
    state), and a cause with its reference for every check v1912 fails."""
    b = baseline_data.load(baseline_data.shipped_path())
    assert b.label == "DPMFoam v1912"
    prov = b.provenance
    assert prov["openfoam"] == "v1912" and len(prov["commit"]) == 40 and prov["members"]
    for (key, scope), r in b.rows.items():
        if r.low is None:  # not measured yet: says so, and is judged on pass/fail only
            assert r.high is None and "not measured" in r.band_source, key
        else:
            assert r.within(r.value), key
            assert r.from_state or "realisations" in r.band_source, (key, r.band_source)
            if not r.from_state:  # the band is the one its samples give
                assert r.samples and r.samples[0] == r.value, key
                assert (r.low, r.high) == prediction_band(r.samples), key
        if r.status == "fail":
            assert r.cause and r.reference.startswith("docs/"), (key, scope)
    failing = {k for (k, _), r in b.rows.items() if r.status == "fail"}
    assert {"oblique.sliding.jt.openfoam", "oblique.sliding.spin1.openfoam",
            "oblique.convergence.sliding", "oblique.convergence.sticking",
            "oblique.table2.jt"} <= failing


def test_show_and_bad_update_arguments(tmp_path, capsys):
    assert main(["baseline", "show"]) == 0
    out = capsys.readouterr().out
    assert "oblique.table2.jt" in out and "cause:" in out
    assert main(["baseline", "update", "--results", str(tmp_path / "none"), "--out",
                 str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--results" in err and "does not exist" in err
    assert main(["report", "--results", str(tmp_path), "--out", str(tmp_path / "r"),
                 "--gate", "baseline", "--baseline", str(tmp_path / "nope.json")]) == 2
    assert "--baseline" in capsys.readouterr().err


# ---------------------------------------------------------------------------- on the solver

@pytest.mark.solver
def test_a_set_up_change_fails_the_baseline_gate(tmp_path, capsys):
    """A real set-up change: case 11 at the paper's stated 1 m/s instead of the inferred
    0.9932 (its impulse then misses the paper's by +1.26 %, beyond 1 %): ``report --gate
    baseline`` exits 1 and names the check that moved. One DPMFoam impact (~3 s); the
    whole-suite version (all 37 cases and the smoke oblique profile, gate baseline 0 and
    paper 1 on them, then 1 m/s) was measured once by hand, and the oblique smoke test
    (tests/test_oblique.py) gates its own run against the shipped baseline."""
    res = tmp_path / "results"
    assert main(["collisions", "--cases", "11", "--approach-speed", "1", "--out",
                 str(res / "collisions")]) == 1
    capsys.readouterr()
    assert main(["report", "--results", str(res), "--out", str(tmp_path / "r"), "--no-pdf",
                 "--gate", "baseline"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    named = [ln.strip() for ln in lines if ln.strip().startswith("gate baseline:")]
    assert any(ln.startswith("gate baseline: Impulse vs paper's DPMFoam [cases 11]: new "
                             "failure") for ln in named), named
    assert lines[-1].startswith("report: ") and "new failures: Impulse vs paper's" in \
        lines[-1], lines[-1]
    verdict = json.loads((tmp_path / "r" / "verdict.json").read_text(encoding="utf-8"))
    assert verdict["gates"]["baseline"] and verdict["gates"]["paper"]
    # a baseline measured from it names its folders, not this machine's paths (the
    # shipped one is checked for paths by tests/test_standalone.py)
    out = tmp_path / "mine.json"
    assert main(["baseline", "update", "--results", str(res), "--member", str(res),
                 "--out", str(out)]) == 0
    prov = baseline_data.load(out).provenance
    assert prov["results"] == ["results"] and prov["members"][0].endswith(": results")


def _validate(tmp_path, gate: list[str], codes: dict[str, int], gated: list[str]):
    """``dpmval validate`` with each step's exit code given (no solver: a stand-in for the
    CLI entry point), its report step writing the verdict a real one would."""
    from dpmval.cli import build_parser
    from dpmval.commands import validate

    reports = tmp_path / "reports"
    seen = []

    def fake_main(argv):
        seen.append(argv)
        name = argv[0]
        if name == "report":
            mode = argv[argv.index("--gate") + 1]
            reports.mkdir(exist_ok=True)
            (reports / "verdict.json").write_text(json.dumps({
                "sentence": "16 pass, 6 fail against the paper — all 6 known deviations of "
                            "DPMFoam v1912, unchanged",
                "gates": {"paper": ["Gross sliding …"], "baseline": gated}}), encoding="utf-8")
            lines = ["Gross sliding …"] if mode == "paper" else gated
            return 1 if lines else 0
        return codes.get(name, 0)

    args = build_parser().parse_args(["validate", "--results", str(tmp_path / "results"),
                                      "--reports", str(reports), *gate])
    args.main = fake_main
    return validate.run(args), seen


def test_validate_gates_on_the_baseline_by_default(tmp_path, capsys):
    """The default gate is the baseline: the oblique step's own exit 1 (v1912's known
    failure) does not fail the validation; the last line says both verdicts."""
    code, seen = _validate(tmp_path, [], {"oblique": 1}, [])
    assert code == 0
    assert seen[-1][-2:] == ["--gate", "baseline"]
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == ("validate: 16 pass, 6 fail against the paper — all 6 known deviations "
                    "of DPMFoam v1912, unchanged (gate baseline: passes)")
    code, _ = _validate(tmp_path, ["--gate", "paper"], {"oblique": 1}, [])
    assert code == 1
    assert capsys.readouterr().out.strip().endswith("(gate paper: fails)")
    moved = ["Impulse vs paper's DPMFoam [cases 1–37]: new failure, 0.6054 → 1.301"]
    code, _ = _validate(tmp_path, [], {}, moved)
    out = capsys.readouterr().out
    assert code == 1 and f"  gate baseline: {moved[0]}" in out
    code, _ = _validate(tmp_path, [], {"bed": 3}, [])  # a broken step fails either gate
    assert code == 3
    assert capsys.readouterr().out.strip().endswith("(gate baseline: passes; bed exited 3)")


def test_extend_widens_a_band_by_another_machine_s_member(tmp_path, capsys):
    """``baseline extend``: a member whose value lies outside a row's band widens it (the
    value and the other rows stay), one inside leaves it as it was, one that fails where the
    baseline passes is left out and named, the shipped state's rows are untouched, and the
    member is in the provenance. The member: the report fixtures' results."""
    from tests.report_helpers import FIXTURES

    member = tmp_path / "mF"
    shutil.copytree(FIXTURES, member)
    (member / "MEMBER").write_text("machine member: another machine\n", encoding="utf-8")
    scope = "cases 1–36"
    rows = [Row("collisions.impulse_vs_theory", scope, "i", "pass", -1.90, -1.92, -1.90, "m2"),
            Row("collisions.impulse_vs_paper", scope, "p", "pass", -0.27, -0.30, -0.20, "m2"),
            Row("collisions.interp_vs_paper", scope, "x", "fail", -0.5, -0.6, -0.4, "m2"),
            Row("bed.reference", "2.0", "r", "n/a", None, None, None, "state",
                from_state=True)]
    old = tmp_path / "old.json"
    old.write_text(baseline_data.dumps(rows, {"label": "DPMFoam v1912", "members": ["mA"]}),
                   encoding="utf-8")
    out = tmp_path / "new.json"
    assert main(["baseline", "extend", "--member", str(member), "--baseline", str(old),
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and "1 band widened" in text
    assert "collisions.interp_vs_paper [cases 1–36]: mF (machine member: another machine) " \
        "passes where the baseline fails (left out)" in text
    new = baseline_data.load(out)
    wide = new.row("collisions.impulse_vs_theory", scope)
    assert (wide.value, wide.low, wide.high) == (-1.90, pytest.approx(-1.955162924), -1.90)
    assert wide.band_source == "m2; widened by mF (machine member: another machine)"
    assert new.row("collisions.impulse_vs_paper", scope) == rows[1]
    assert new.row("collisions.interp_vs_paper", scope) == rows[2]
    assert new.row("bed.reference", "2.0") == rows[3]
    assert new.provenance["members"] == ["mA", "mF (machine member: another machine): mF"]
    assert "extended" in new.provenance
    # a row that keeps its samples re-derives its band from them and the member's value
    # (-1.955162924): three realisations, t(2, 0.995) = 9.925, so it narrows from two's
    # (t(1, 0.995) = 63.66)
    kept = [Row("collisions.impulse_vs_theory", scope, "i", "pass", -1.90, -3.13, -0.69,
                band_rule(2) + ": the main results and m2", samples=(-1.90, -1.92)),
            Row("collisions.impulse_vs_paper", scope, "p", "pass", -0.27,
                *prediction_band((-0.27, -0.27 - 1e-9)), "m2", samples=(-0.27, -0.27 - 1e-9))]
    old.write_text(baseline_data.dumps(kept, {"label": "DPMFoam v1912"}), encoding="utf-8")
    assert main(["baseline", "extend", "--member", str(member), "--baseline", str(old),
                 "--out", str(out)]) == 0
    assert "1 band widened, 1 narrowed" in capsys.readouterr().out
    new = baseline_data.load(out)
    three = new.row("collisions.impulse_vs_theory", scope)
    assert three.samples == (-1.90, -1.92, pytest.approx(-1.955162924))
    assert (three.low, three.high) == (pytest.approx(-2.2450997), pytest.approx(-1.6050090))
    assert three.band_source == (band_rule(3) + ": the main results and m2, mF (machine "
                                 "member: another machine)")
    # two realisations 1e-9 apart, then a third 5e-3 away: the band widens to take it in
    wider = new.row("collisions.impulse_vs_paper", scope)
    assert wider.samples == (-0.27, -0.27 - 1e-9, pytest.approx(-0.2752199049))
    assert (wider.low, wider.high) == prediction_band(wider.samples)
    assert wider.low < -0.30 and wider.high > -0.24 and wider.value == -0.27
