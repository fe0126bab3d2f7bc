"""``dpmval bed-compare``: two bed runs, every Tables 4-5 column within 2 combined SE.

The rule on numbers whose verdict is known by hand (a difference just inside and just
outside 2·sqrt(SE_a² + SE_b²), a missing SE, an undecided window), then the command on the
shipped reference states (2.0 against 1.5 Umf: their windows are not decided yet, so every
column is n/a, with the numbers and the reason printed), its JSON, its exit code for a
failing column, and one line for a folder that holds no bed run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dpmval.cli import main
from dpmval.commands import bed_compare
from dpmval.metrics.tables45 import COLUMNS
from dpmval.metrics.two_runs import TOL_CODES_SE, compare_column, compare_tables45, overall
from dpmval.scenes.bed.collect import run_window
from dpmval.scenes.bed.state import reference_root

H, HSE = "mean_bed_height_m", "mean_bed_height_se_m"


def _col(a: float, sa: float, b: float, sb: float, decided=(True, True)):
    return compare_column(H, HSE, "h", "m", {H: a, HSE: sa}, {H: b, HSE: sb}, decided)


def test_the_bound_is_two_combined_standard_errors() -> None:
    assert TOL_CODES_SE == 2.0
    comb = math.hypot(0.003, 0.004)                       # 0.005
    inside = _col(0.120 + 2 * comb * 0.999, 0.003, 0.120, 0.004)
    outside = _col(0.120 + 2 * comb * 1.001, 0.003, 0.120, 0.004)
    assert inside.status == "pass" and outside.status == "fail"
    assert inside.combined_se == pytest.approx(0.005) and inside.z == pytest.approx(1.998)
    assert outside.detail == "2.00 combined SE (bound 2)"
    assert _col(0.1, 0.003, 0.13, 0.004).diff == pytest.approx(-0.03)


def test_undecided_windows_and_missing_values_are_n_a_with_the_number_kept() -> None:
    c = _col(0.12, 0.003, 0.10, 0.004, decided=(True, False))
    assert c.status == "n/a" and c.diff == pytest.approx(0.02)
    no_se = compare_column(H, HSE, "h", "m", {H: 0.12}, {H: 0.10, HSE: 0.01}, (True, True))
    assert no_se.status == "n/a" and no_se.detail == "a value or its SE is missing"
    assert math.isnan(no_se.z)
    cols = compare_tables45({}, {}, (True, True))
    assert [c.key for c in cols] == [c.key for c in COLUMNS] and overall(cols) == "n/a"
    assert overall([_col(1, 1, 1, 1), c]) == "pass"
    assert overall([_col(1, 1, 1, 1), _col(9, 1, 1, 1)]) == "fail"


def test_the_command_on_the_shipped_states(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    a, b = reference_root() / "bed-u2umf", reference_root() / "bed-u1.5umf"
    out = tmp_path / "cmp.json"
    assert main(["bed-compare", str(a), str(b), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "differs in: u_over_umf 2.0 -> 1.5" in text
    # which windows are decided follows the shipped states as the runs grow (the 2.0 Umf
    # state's is not: 1.84 s); an undecided side makes every column n/a and says which
    open_ = [side for side, d in (("A", a), ("B", b)) if not run_window(d).decided]
    assert open_[:1] == ["A"]
    why = f"n/a ({' and '.join(open_)}: window not decided)"
    assert text.count(why) == len(COLUMNS)
    assert "< 3 s" in text and text.rstrip().endswith("overall: n/a")
    res = json.loads(out.read_text(encoding="utf-8"))
    assert res["status"] == "n/a" and len(res["columns"]) == len(COLUMNS)
    h = res["columns"][0]
    assert h["key"] == H and h["a"] > h["b"] > 0.05   # 2.0 Umf's bed stands higher
    assert res["a"]["code"] == res["b"]["code"] == "DPMFoam"
    assert res["a"]["saved_state"] and not res["a"]["decided"]


def test_a_failing_column_exits_1_and_names_it(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    side = {"dir": "x", "code": "DPMFoam", "saved_state": False, "params": {},
            "t_last": 9.0, "window_status": "window 3.00–9.00 s (6.00 s, stationary)",
            "stats": {}, "decided": True}
    cols = [c.as_dict() for c in (_col(0.2, 0.001, 0.1, 0.001), _col(0.1, 0.01, 0.1, 0.01))]
    fake = {"a": side, "b": side, "differs_in": {"youngs_modulus": [1e7, 1e8]},
            "columns": cols, "status": overall([_col(0.2, 0.001, 0.1, 0.001)])}
    monkeypatch.setattr(bed_compare, "compare_beds", lambda a, b: fake)
    assert main(["bed-compare", "a", "b"]) == 1
    cap = capsys.readouterr()
    assert "differs in: youngs_modulus 10000000.0 -> 100000000.0" in cap.out
    assert "fail (70.71 combined SE (bound 2))" in cap.out
    assert "beyond 2 combined SE in h" in cap.err and "Traceback" not in cap.err


def test_a_folder_without_a_bed_run_is_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bed-compare", str(tmp_path), str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a bed case folder or saved state" in err[0]
