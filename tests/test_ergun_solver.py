"""`dpmval ergun --profile test` on the real DPMFoam (~3 min on 2 idle cores): the files
the report reads, the DPMFoam pre-settle, the fixed-bed proof, the bed-weight plateau, and
the Ergun deviation recorded with both voidage definitions (issue 6).

What is asserted is what the narrow test bed shows robustly (see the sweep's README in
``dpmval/suites/ergun.py`` and ergun.json): the fixed bed reproduces the full model within
2 %; the fluidized point carries most of the bed weight but, in an 8 d wide slugging bed,
not all of it (the floor and walls take ~10-20 %); below Umf the drag sits below Eq. 41
by 12-33 % depending on the voidage used, which is recorded, not hidden."""

from __future__ import annotations

import csv
import json
import math
import os

import pytest

from dpmval.suites.ergun import CSV_COLUMNS, TOL_ERGUN, TOL_PROOF, TOL_WEIGHT

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory):
    from dpmval.suites.ergun import run_ergun

    root = tmp_path_factory.mktemp("ergun")
    old = os.environ.get("DPMVAL_CACHE")
    os.environ["DPMVAL_CACHE"] = str(root / "cache")
    try:
        summary = run_ergun("test", out=root / "out")
    finally:
        if old is None:
            os.environ.pop("DPMVAL_CACHE", None)
        else:
            os.environ["DPMVAL_CACHE"] = old
    return root / "out", summary


def _rows(out):
    with open(out / "ergun.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_files_and_columns(sweep_out, foam):
    out, summary = sweep_out
    rows = _rows(out)
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [float(r["u_m_s"]) for r in rows] == pytest.approx([0.25, 0.625, 1.875])
    assert [r["mode"] for r in rows] == ["fixed", "fixed", "full"]
    for r in rows:
        assert float(r["dp_Pa"]) > 0 and float(r["dp_std_Pa"]) >= 0
        assert 0.2 < float(r["voidage"]) < 0.5 and 0.2 < float(r["alpha_mean"]) < 0.5
        assert float(r["window_start_s"]) < float(r["window_end_s"])
    assert (out / "ergun.png").stat().st_size > 10_000
    js = json.loads((out / "ergun.json").read_text(encoding="utf-8"))
    assert js["umf"]["umf_ergun"] > 0 and math.isfinite(js["umf"]["umf_simulated"])
    assert "MSER" in js["window_method"]
    assert {"check", "alpha_mean", "alpha_layers"} <= set(js["voidage_definition"])
    # the coarser-mesh sensitivity: the same packing on 3 meshes, both sub-Umf points
    assert (out / "mesh_sensitivity.csv").is_file()
    assert len({m["cells"] for m in js["mesh_sensitivity"]}) == 3


def test_presettled_in_dpmfoam(sweep_out, foam):
    """Every point starts from the refdem packing brought to rest by DPMFoam itself."""
    _, summary = sweep_out
    st = summary["settle"]
    assert st["at_rest"] and st["v_rms_end_m_s"] < st["v_rms_tol_m_s"]
    assert st["ke_end_J"] < st["ke_max_J"]
    assert summary["positions_file"] == st["positions_file"]
    check = next(c for c in summary["checks"] if c["name"] == "pre-settled bed at rest")
    assert check["ok"]


def test_fixed_bed_matches_full_model_and_is_cheaper(sweep_out, foam):
    out, summary = sweep_out
    proof = summary["proof"]
    assert abs(proof["rel_diff"]) <= TOL_PROOF, proof
    assert proof["wall_per_sim_s_fixed"] < proof["wall_per_sim_s_full"]
    assert (out / "fixed_vs_full.csv").is_file()
    check = next(c for c in summary["checks"] if c["name"].startswith("fixed vs full"))
    assert check["ok"] and check["tolerance"] == TOL_PROOF


def test_bed_weight_plateau(sweep_out, foam):
    """Above Umf the bed is fluidized and the gas carries most of its weight: the window
    mean and the inertia-corrected mean (momentum change over the window removed) both lie
    within 25 % below .. 10 % above Eq. 40. The 3 % check is recorded as it comes out."""
    out, summary = sweep_out
    r = _rows(out)[-1]
    w = float(r["dp_bed_weight_Pa"])
    assert r["regime"] == "fluidized"
    for key in ("dp_Pa", "dp_inertia_corrected_Pa"):
        assert 0.75 * w < float(r[key]) < 1.10 * w, (key, r[key], w)
    assert float(r["window_start_s"]) >= 0.15       # past the first slug's flight
    check = next(c for c in summary["checks"] if c["name"].startswith("bed weight"))
    assert check["tolerance"] == TOL_WEIGHT and math.isfinite(check["value"])
    # the plateau is well above every packed point
    assert float(r["dp_Pa"]) > max(float(x["dp_Pa"]) for x in _rows(out)[:-1])


def test_ergun_deviation_recorded_with_both_voidages(sweep_out, foam):
    """Below 0.6 Umf: Δp against Eq. 41 at the geometric voidage (the check) and at
    DPMFoam's cell alpha (mean, and layer by layer). Channelling through the looser cells
    and the cell-centred velocity deficit can only lower the drag below the layer sum."""
    out, summary = sweep_out
    rows = [r for r in _rows(out) if r["mode"] == "fixed"]
    checks = {c["name"]: c for c in summary["checks"] if c["name"].startswith("Ergun")}
    assert len(checks) == len(rows) == 2
    for r in rows:
        dp = float(r["dp_Pa"])
        for key in ("dp_ergun_Pa", "dp_ergun_alpha_mean_Pa", "dp_ergun_alpha_layers_Pa"):
            assert float(r[key]) > 0
        assert dp < float(r["dp_ergun_alpha_layers_Pa"])
        assert float(r["dev_ergun"]) == pytest.approx(dp / float(r["dp_ergun_Pa"]) - 1,
                                                      rel=1e-4)
    for c in checks.values():
        assert c["tolerance"] == TOL_ERGUN and math.isfinite(c["value"])
        assert "mean cell alpha" in c["detail"] and "layer by layer" in c["detail"]


def test_wall_columns_against_core_from_the_solved_fields(sweep_out, foam):
    """The superficial velocity alpha U_z of the wall columns and of the core, from the
    end time's alpha.air and U.air over the bulk layers: the gas crosses each bulk layer
    at about the inlet's superficial velocity (mass conservation through cell values),
    and the looser wall columns carry more of it than the core (the narrow bed's
    channelling)."""
    out, summary = sweep_out
    for r in [r for r in _rows(out) if r["mode"] == "fixed"]:
        u = float(r["u_m_s"])
        wall, core = float(r["u_s_wall"]), float(r["u_s_core"])
        assert wall > 0 and core > 0
        assert float(r["u_s_wall_over_core"]) == pytest.approx(wall / core, rel=1e-4)
        assert float(r["u_s_layer_mean"]) == pytest.approx(u, rel=0.25)
        assert float(r["alpha_wall"]) > float(r["alpha_core"])
    for m in summary["mesh_sensitivity"]:
        # a wall column on each side and a core between them need >= 3 columns
        assert math.isfinite(m["u_s_wall_over_core"]) == (int(m["cells"].split("x")[1]) >= 3), m
