"""The paper's numbers ship in the package (dpmval/paper) and every consumer reads them there."""

from __future__ import annotations

import math
from pathlib import Path

from dpmval import paper
from dpmval.execution.refdem import paper_cases
from dpmval.report import checks as report_checks
from dpmval.report import load as report_load
from dpmval.scenes.bed.scene import BED_SPEC
from dpmval.scenes.collision.paper_cases import PAPER_FIT_SPEED, load_cases

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "paper"  # where the tables were transcribed, when present


def test_packaged_copy_loads_and_matches_the_transcription():
    """Always: the packaged tables hold the paper's 37 cases and Tables 3-5. Where the
    project's ``shared/paper`` sits beside the repository: byte for byte the same files."""
    t1, t2 = paper.table("table1"), paper.table("table2")
    assert [int(r["case"]) for r in t1 + t2] == list(range(1, 38))
    assert paper.bed_parameters()["n_particles"] == "24750"
    for key in ("table4", "table5"):
        us = {float(r["u_over_umf"]) for r in paper.table(key)}
        assert us == {1.25, 1.5, 2.0}, key
    assert "Inferred where the paper is unclear" in paper.read_text("README.md")
    if SHARED.is_dir():
        differ = [n for n in paper.TRANSCRIBED
                  if paper.read_text(n) != (SHARED / n).read_text(encoding="utf-8")]
        assert not differ, f"dpmval/paper differs from {SHARED}: {differ}"


def test_every_tolerance_and_inference_says_where_it_comes_from():
    for name in paper.HARNESS_FILES:
        rows = list(paper.rows(name))
        assert rows, name
        for r in rows:
            assert r["source"].strip(), (name, r["name"])
    for r in paper.rows("tolerances.csv"):
        assert math.isfinite(paper.tolerance(r["name"])) and paper.tolerance(r["name"]) > 0


def test_suite_refdem_and_report_read_one_source():
    """The collision suite, the reference DEM and the report: the same cases, the same
    approach speed and the same tolerances (one loader, no second copy)."""
    cases = load_cases()
    ref = paper_cases()
    assert sorted(ref) == sorted(cases) == list(range(1, 38))
    for n, case in cases.items():
        assert ref[n]["params"] == case.params, n
        assert ref[n]["paper"] == case.paper, n
        assert case.params["u1"][0] == PAPER_FIT_SPEED == paper.setup("fit_speed")
    tol = {c.name: c.tol_pct for c in cases[1].checks}
    assert tol == {"impulse_vs_theory": report_checks.TOL_IMPULSE_THEORY_PCT,
                   "impulse_vs_paper": report_checks.TOL_IMPULSE_PAPER_PCT,
                   "interp_vs_paper": report_checks.TOL_INTERP_PAPER_PCT}
    assert tol["impulse_vs_theory"] == paper.tolerance("impulse_vs_theory_pct")
    assert report_checks.IMPULSE_EXEMPT == paper.setup_cases("large_error_cases") == (8, 9, 10)
    assert [c.kind for c in cases[8].checks] == ["beyond"]
    # the report's copy of the tables is the packaged one
    frames = report_load.load_paper()
    assert frames["table2"]["case"].tolist() == [int(r["case"]) for r in paper.table("table2")]


# Table 3 row -> bed scene parameter
TABLE3_PARAMS = {
    "width_W": "width", "depth_D": "depth", "height_H": "height",
    "n_particles": "n_particles", "initial_bed_height": "bed_height",
    "particle_density": "particle_density", "particle_diameter": "particle_diameter",
    "restitution_particle_particle": "restitution",
    "restitution_particle_wall": "wall_restitution",
    "friction_particle_particle": "friction", "friction_particle_wall": "wall_friction",
    "poisson_ratio": "poisson_ratio", "youngs_modulus": "youngs_modulus",
    "minimum_fluidization_velocity": "umf", "gas_density": "gas_density",
    "gas_dynamic_viscosity": "gas_viscosity", "time_step": "dt"}


def test_bed_defaults_are_table3():
    """The bed scene's defaults are the packaged Table 3 (the paper's bed)."""
    d, t3 = BED_SPEC.defaults(), paper.bed_parameters()
    differ = {row: (t3[row], d[param]) for row, param in TABLE3_PARAMS.items()
              if float(d[param]) != float(t3[row])}
    assert not differ
    assert t3["mesh_cells"] == f"{d['cells_depth']}x{d['cells_width']}x{d['cells_height']}"
