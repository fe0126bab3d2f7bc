"""Pre-run predictions (dpmval.stability.predict through dpmval.scenes.predict) and the run
classifier (dpmval.stability.classify).

Classifier tests use runs built to fail: a clean reference-DEM trace of paper case 1,
then broken on purpose (NaN, a 50% overlap, a particle through the wall or its partner,
energy from nowhere) and synthetic per-step logs. One real DPMFoam run (paper case 8)
must be flagged inaccurate, as the pre-run prediction says it will be.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from dpmval.metrics.trace import CollisionTrace
from dpmval.scenes.predict import predict
from dpmval.stability import PredictedUnstable, enforce, worst
from dpmval.stability import classify as ms


@pytest.fixture(scope="module")
def cases():
    from dpmval.scenes.collision.paper_cases import load_cases

    return load_cases()


@pytest.fixture(scope="module")
def scene():
    from dpmval.scenes.collision.scene import CollisionScene

    return CollisionScene()


@pytest.fixture(scope="module")
def case1_trace(cases, scene) -> CollisionTrace:
    from dpmval.execution.refdem import run_collision

    return run_collision(scene.resolve(cases[1].params))


def _metrics(trace: CollisionTrace, scene, params):
    from dpmval.metrics.collision import collision_metrics, theoretical_impulse
    from dpmval.scenes.collision.params import contact_constants

    cc = contact_constants(params)
    return collision_metrics(trace, theoretical_impulse(cc["m_star"], cc["v_n"], cc["e"])), cc


# -- pre-run predictions ----------------------------------------------------------------

def test_prediction_fires_on_cases_8_to_10_only(cases, scene):
    warned = {n for n, c in cases.items() if predict("collision", scene.resolve(c.params))}
    assert warned == {8, 9, 10}
    w = predict("collision", scene.resolve(cases[8].params))
    assert [x.code for x in w] == ["contact-undersampled"]
    assert worst(w) == "inaccurate" and w[0].param == "dt"


def test_case1_predicted_stable(cases, scene):
    assert predict("collision", scene.resolve(cases[1].params)) == []


def test_strict_refuses_and_plain_warns(cases, scene, caplog):
    from dpmval.errors import ParameterError

    w = predict("collision", scene.resolve(cases[9].params))
    assert enforce(w) == w  # warns, does not raise
    assert "predicted inaccurate" in caplog.text
    with pytest.raises(PredictedUnstable) as err:
        enforce(w, strict=True)
    assert isinstance(err.value, ParameterError)  # exit code 2, nothing ran
    enforce([], strict=True)


def test_tiny_crs_with_stiff_contact_predicted_unstable(cases, scene):
    p = scene.resolve({**cases[8].params, "collision_resolution_steps": 1})
    assert worst(predict("collision", p)) == "unstable"


def test_bed_predictions():
    from dpmval.scenes.bed.scene import BedScene

    bed = BedScene()
    assert predict("bed", bed.resolve({})) == []  # the tutorial's settings
    assert predict("bed", bed.resolve({}, profile="quick")) == []
    codes = {w.code for w in predict("bed", bed.resolve({"dt": 3e-3}))}
    assert "gas-courant" in codes
    codes = {w.code for w in predict("bed", bed.resolve({"inlet_velocity": 30.0}))}
    assert "elutriation" in codes
    stiff = bed.resolve({"collision_resolution_steps": 1, "youngs_modulus": 5e10})
    assert worst(predict("bed", stiff)) != "stable"


def test_openfoam_substeps_matches_dpmfoam_log(cases, scene):
    """Case 1 logs 3 move-collide sub-cycles and case 8 logs 27 (v1912)."""
    from dpmval.physics import pair_e_star, sub_cycles

    for n, expected in ((1, 3), (8, 27)):
        p = scene.resolve(cases[n].params)
        es = pair_e_star(p["youngs_modulus"], p["poisson_ratio"])
        assert sub_cycles(p["dt"], p["d1"] / 4, p["rho1"], es, 2.0,
                          p["collision_resolution_steps"]) == expected


# -- classifier on runs built to fail -----------------------------------------------------

def test_clean_trace_is_stable(case1_trace, cases, scene):
    params = scene.resolve(cases[1].params)
    metrics, cc = _metrics(case1_trace, scene, params)
    v = ms.classify_collision(case1_trace, metrics, e_input=cc["e"])
    assert v.status == "stable", v.reasons


def test_nan_trace_is_unstable(case1_trace):
    u1 = case1_trace.u1.copy()
    u1[5, 0] = np.nan
    v = ms.classify_collision(dataclasses.replace(case1_trace, u1=u1))
    assert v.status == "unstable" and "NaN" in v.reasons[0]


def test_exploding_overlap_is_unstable(case1_trace):
    x1 = case1_trace.x1.copy()
    x1[len(x1) // 2, 0] += 0.5 * case1_trace.d1  # half a diameter deep into particle 2
    v = ms.classify_collision(dataclasses.replace(case1_trace, x1=x1))
    assert v.status == "unstable"
    assert any("overlap" in r for r in v.reasons)


def test_particles_passing_through_each_other_escape(case1_trace):
    x1, x2 = case1_trace.x1.copy(), case1_trace.x2.copy()
    x1[-1], x2[-1] = case1_trace.x2[-1].copy(), case1_trace.x1[-1].copy()
    v = ms.classify_collision(dataclasses.replace(case1_trace, x1=x1, x2=x2))
    assert v.status == "unstable" and any("escaping" in r for r in v.reasons)


def test_particle_through_wall_escapes():
    k = 6
    t = np.arange(k) * 1e-5
    x1 = np.zeros((k, 3))
    x1[:, 0] = np.linspace(0.0, 0.004, k)  # the centre ends beyond the wall at 0.0015
    zeros, nan = np.zeros((k, 3)), np.full((k, 3), np.nan)
    u1 = np.tile([1.0, 0, 0], (k, 1))
    trace = CollisionTrace(t=t, x1=x1, x2=nan, u1=u1, u2=nan, omega1=zeros, omega2=nan,
                           f1=zeros, f2=nan, torque1=zeros, torque2=nan, d1=0.0025,
                           d2=float("nan"), m1=2e-5, m2=float("nan"), wall_x=0.0015)
    v = ms.classify_collision(trace)
    assert v.status == "unstable"
    assert any("passed the wall" in r for r in v.reasons)


def test_energy_from_nowhere_is_unstable(case1_trace):
    u1 = case1_trace.u1.copy()
    u1[-1] *= 1.3
    v = ms.classify_collision(dataclasses.replace(case1_trace, u1=u1))
    assert v.status == "unstable" and any("kinetic energy grows" in r for r in v.reasons)


def test_solver_failure_is_unstable():
    from dpmval.errors import SolverError

    v = ms.classify_collision(error=SolverError("DPMFoam", "case", "NaN in the solution"))
    assert v.status == "unstable" and v.reasons[0].startswith("solver failure")


def test_log_checks_nan_courant_and_lost_particles():
    base = {"time": [1e-5, 2e-5, 3e-5], "courant_max": [0.1, 0.2, 0.3],
            "n_parcels": [100, 100, 100], "ke_linear": [1e-3, 1e-3, 1e-3]}
    kw = dict(n_particles=100, particle_mass=2e-5, speed_limit=2.0)
    assert ms.classify_bed(pd.DataFrame(base), **kw).status == "stable"
    for change, word in (({"courant_max": [0.1, np.nan, 0.3]}, "NaN"),
                         ({"courant_max": [0.1, 1.5, 0.3]}, "Courant"),
                         ({"n_parcels": [100, 99, 97]}, "escaping"),
                         ({"ke_linear": [1e-3, 1.0, 10.0]}, "runaway")):
        v = ms.classify_bed(pd.DataFrame({**base, **change}), **kw)
        assert v.status == "unstable" and any(word in r for r in v.reasons), change


def test_bed_blown_to_the_outlet_is_escaping():
    kw = dict(n_particles=100, particle_mass=2e-5, speed_limit=2.0)
    assert ms.classify_bed(None, mean_height_fraction=0.2, **kw).status == "stable"
    v = ms.classify_bed(None, mean_height_fraction=0.9, **kw)
    assert v.status == "unstable" and "escaping" in v.reasons[0]


def test_bed_statistics_outside_tolerance_are_inaccurate():
    ref = {"mean_bed_height_m": 0.1, "E_gran_J": 1e-3}
    kw = dict(n_particles=100, particle_mass=2e-5, speed_limit=2.0, reference=ref)
    near = {"mean_bed_height_m": 0.101, "E_gran_J": 1.02e-3}
    far = {"mean_bed_height_m": 0.101, "E_gran_J": 1.2e-3}
    assert ms.classify_bed(None, stats=near, **kw).status == "stable"
    v = ms.classify_bed(None, stats=far, **kw)
    assert v.status == "inaccurate" and "E_gran_J" in v.reasons[0]


# -- one real DPMFoam run ---------------------------------------------------------------------

def test_dpmfoam_case8_is_flagged_inaccurate(foam, cases, scene, tmp_path, cache):
    """Paper case 8 (E = 5e10, dt = 1e-5): predicted and measured inaccurate, not unstable."""
    from dpmval.execution import execute

    params = scene.resolve(cases[8].params)
    assert worst(predict("collision", params)) == "inaccurate"
    res = execute(scene, params, tmp_path / "case8", progress=False, cache=cache)
    trace = CollisionTrace.from_arrays(res["arrays"])
    v = ms.classify_collision(trace, res, e_input=res["e_input"])
    assert v.status == "inaccurate", v.reasons
    assert any(r.startswith("impulse_error") for r in v.reasons)


def test_stress_boundary_and_overlapping_start():
    from dpmval.stability import positions_overlap_fraction
    from dpmval.suites.stress import boundary, overlapping_positions

    rows = [{"sweep": "collision_dt_E", "youngs_modulus": 1e8, "dt": dt, "status": s}
            for dt, s in ((1e-6, "stable"), (1e-5, "stable"), (2e-5, "inaccurate"),
                          (5e-5, "unstable"))]
    (b,) = boundary(rows)
    assert b["largest_stable"] == 1e-5 and b["first_unstable"] == 5e-5
    params = {"particle_diameter": 0.0025, "depth": 0.015, "width": 0.03,
              "n_particles": 50}
    pts = overlapping_positions(params, 0.1)
    assert positions_overlap_fraction(pts, 0.0025) == pytest.approx(0.1)


def test_execute_refuses_predicted_inaccurate_settings_when_strict(tmp_path):
    """Paper case 8's settings (E = 5e10, dt = 1e-5) never reach the solver with strict."""
    from dpmval.execution import execute
    from dpmval.scenes.collision.scene import CollisionScene
    from dpmval.stability import PredictedUnstable

    scene = CollisionScene()
    params = scene.resolve({"youngs_modulus": 5e10, "dt": 1e-5})
    with pytest.raises(PredictedUnstable) as err:
        execute(scene, params, tmp_path / "case8", strict=True)
    assert "dt" in str(err.value) or "contact" in str(err.value)
    assert not (tmp_path / "case8").exists()


def test_bed_levers_compare_snapshot_statistics_on_shared_sample_times():
    """A sparser write interval sees fewer snapshots of the same dynamics: compared on the
    times both runs have, its statistics equal stock's (no false 'inaccurate')."""
    import numpy as np

    from dpmval.bench.bed_levers import SNAPSHOT_STATS, finish
    from dpmval.scenes import get_scene

    def row(setting: str, dt_write: float) -> dict:
        t = np.round(np.arange(1, round(5e-3 / dt_write) + 1) * dt_write, 9)
        growth = 1e-6 * np.exp(t / 2e-3)  # E_gran-like start-up growth
        series = {s: (t, growth * (k + 1)) for k, s in enumerate(SNAPSHOT_STATS)}
        stats = {s: float(np.mean(x)) for s, (_, x) in series.items()}
        return {"setting": setting, "cpu_s": 1.0, "wall_s": 1.0, "_log": None,
                "_params": get_scene("bed").resolve({}),
                "_series": series, "pressure_drop_mean_Pa": 100.0, **stats}

    stock, sparse = row("stock", 5e-4), row("write=2.5ms", 2.5e-3)
    other = row("E=1e7", 5e-4)
    for stat, (t, x) in other["_series"].items():  # 10 % more of everything
        other["_series"][stat] = (t, 1.1 * x)
        other[stat] *= 1.1
    before = sparse["E_gran_J"] / stock["E_gran_J"] - 1
    assert abs(before) > 0.3  # the artefact the comparison must not report
    finish([stock, sparse, other])
    assert sparse["shared_samples"] == 2
    for stat in SNAPSHOT_STATS:
        assert sparse[f"{stat}_dev_pct"] == pytest.approx(0.0, abs=1e-9)
        # pairwise: the sparse setting does not thin the other comparisons
        assert other[f"{stat}_dev_pct"] == pytest.approx(10.0)
    assert other["shared_samples"] == 10 and not other["within_tol"]


def test_bench_levers_subset_keeps_both_stock_runs_and_names_unknown_levers(tmp_path):
    from dpmval.bench.bed_levers import select_settings
    from dpmval.cli import main
    from dpmval.errors import ParameterError

    labels = [x for x, _ in select_settings(["E=1e7+np=2", "dt=5e-5"])]
    assert labels == ["stock", "E=1e7+np=2", "dt=5e-5", "stock (again)"]
    with pytest.raises(ParameterError, match="levers.*names from: stock"):
        select_settings(["E=1e9"])
    out = tmp_path / "bench"
    assert main(["bench", "bed-levers", "--levers", "E=1e9", "--out", str(out)]) == 2
    assert not out.exists()
