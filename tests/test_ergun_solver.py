"""`dpmval ergun --profile test` on the real DPMFoam (<~3 min on 2 idle cores): the files
the report reads, the fixed-bed proof, and the physics checks of issue 6."""

from __future__ import annotations

import csv
import json
import os

import pytest

from dpmval.commands.ergun import CSV_COLUMNS, TOL_ERGUN, TOL_PROOF, TOL_WEIGHT

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory):
    from dpmval.commands.ergun import sweep

    root = tmp_path_factory.mktemp("ergun")
    old = os.environ.get("DPMVAL_CACHE")
    os.environ["DPMVAL_CACHE"] = str(root / "cache")
    try:
        summary = sweep("test", out=root / "out")
    finally:
        if old is None:
            os.environ.pop("DPMVAL_CACHE", None)
        else:
            os.environ["DPMVAL_CACHE"] = old
    return root / "out", summary


def _rows(out):
    with open(out / "ergun.csv") as fh:
        return list(csv.DictReader(fh))


def test_files_and_columns(sweep_out, foam):
    out, summary = sweep_out
    rows = _rows(out)
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [float(r["u_m_s"]) for r in rows] == pytest.approx([0.25, 0.625, 2.5])
    assert [r["mode"] for r in rows] == ["fixed", "fixed", "full"]
    for r in rows:
        assert float(r["dp_Pa"]) > 0 and float(r["dp_std_Pa"]) >= 0
        assert 0.3 < float(r["voidage"]) < 0.6
        assert float(r["window_start_s"]) < float(r["window_end_s"])
    assert (out / "ergun.png").stat().st_size > 10_000
    js = json.loads((out / "ergun.json").read_text())
    assert js["umf"]["umf_ergun"] > 0
    assert "MSER" in js["window_method"]


def test_fixed_bed_matches_full_model_and_is_cheaper(sweep_out, foam):
    out, summary = sweep_out
    proof = summary["proof"]
    assert abs(proof["rel_diff"]) <= TOL_PROOF, proof
    assert proof["wall_per_sim_s_fixed"] < proof["wall_per_sim_s_full"]
    assert (out / "fixed_vs_full.csv").is_file()


def test_physics_checks(sweep_out, foam):
    """Issue 6: within 5 % of Ergun below 0.6 Umf, within 3 % of the bed weight above 1.2."""
    _, summary = sweep_out
    checks = {c["name"]: c for c in summary["checks"]}
    ergun = [c for n, c in checks.items() if n.startswith("Ergun")]
    weight = [c for n, c in checks.items() if n.startswith("bed weight")]
    assert ergun and weight
    bad = [c["detail"] for c in ergun + weight if not c["ok"]]
    assert not bad, bad
    assert all(c["tolerance"] in (TOL_ERGUN, TOL_WEIGHT) for c in ergun + weight)
