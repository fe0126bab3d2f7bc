"""The impact scene against closed-form Hertz, its restitution, paper cases and the cache.

Every solver test runs the real DPMFoam (one cell, a few hundred steps: < 2 s each).
"""

from __future__ import annotations

import csv
import math
import time

import numpy as np
import pytest

from dpmval.errors import ParameterError
from dpmval.execution import execute
from dpmval.metrics.collision import collision_metrics, theoretical_impulse
from dpmval.metrics.trace import CollisionTrace
from dpmval.physics import alpha_from_restitution, hertz_impact, restitution_from_alpha
from dpmval.scenes.collision.params import (
    PAPER_MASS,
    contact_constants,
    initial_geometry,
)
from dpmval.scenes.collision.scene import CollisionScene

pytestmark = pytest.mark.solver


@pytest.fixture()
def scene() -> CollisionScene:
    return CollisionScene()


def _run(scene, tmp_path, cache, name="case", **overrides):
    params = scene.resolve(overrides)
    return execute(scene, params, tmp_path / name, cache=cache, progress=False)


# -- pure: formulas and geometry ----------------------------------------------------------

def test_hertz_closed_form_by_hand():
    """E*, R*, m* as OpenFOAM defines them, and the textbook Hertz numbers."""
    p = CollisionScene().resolve({"alpha": 0.0})
    cc = contact_constants(p)
    assert cc["e_star"] == pytest.approx(1e8 / (2 * (1 - 0.35**2)))  # PairSpringSliderDashpot
    assert cc["r_star"] == pytest.approx(0.00125 / 2)
    assert cc["m_star"] == pytest.approx(PAPER_MASS / 2)
    h = hertz_impact(cc["e_star"], cc["r_star"], cc["m_star"], 2.0)
    k = 4 / 3 * cc["e_star"] * math.sqrt(cc["r_star"])
    # energy: 1/2 m* v^2 = 2/5 k delta^(5/2)
    assert 0.4 * k * h.delta_max_m ** 2.5 == pytest.approx(0.5 * cc["m_star"] * 4.0)
    tc_formula = 2.868 * (cc["m_star"] ** 2 / (cc["r_star"] * cc["e_star"] ** 2 * 2.0)) ** 0.2
    assert h.t_contact_s == pytest.approx(tc_formula, rel=1e-3)
    # tc by direct integration of delta'' = -k/m* delta^1.5
    m, d, v, t, dt = cc["m_star"], 0.0, 2.0, 0.0, 1e-9
    while d >= 0:
        v -= k / m * max(d, 0) ** 1.5 * dt
        d += v * dt
        t += dt
    assert t == pytest.approx(h.t_contact_s, rel=1e-3)
    assert h.delta_max_m == pytest.approx(5.94e-5, rel=1e-3)  # README: "≈ 5.9e-5 m"


def test_alpha_restitution_roundtrip():
    for e in (0.3, 0.7, 0.9, 0.97229):
        assert restitution_from_alpha(alpha_from_restitution(e)) == pytest.approx(e)
    assert restitution_from_alpha(0.02) == pytest.approx(0.97229, abs=1e-5)


def test_oblique_geometry_meets_at_the_angle():
    p = CollisionScene().resolve({"impact_angle_deg": 30.0})
    g = initial_geometry(p)
    x1, x2 = np.array(g["x1"]), np.array(g["x2"])
    w = np.array(p["u1"]) - np.array(p["u2"])
    sep = x2 - x1 - w / np.linalg.norm(w) * g["gap"] * 1.0  # relative motion to contact
    assert np.linalg.norm(sep) == pytest.approx(0.0025)
    cosang = np.dot(sep, w) / (np.linalg.norm(sep) * np.linalg.norm(w))
    assert math.degrees(math.acos(cosang)) == pytest.approx(30.0)


def test_metrics_on_a_synthetic_trace():
    """Definitions on a hand-made head-on trace: half-sine force, exact kinematics."""
    m, d, v, tc = 1e-3, 0.01, 1.0, 1e-3
    t = np.linspace(0, 3e-3, 3001)
    on = (t > 1e-3) & (t < 2e-3)
    e = 0.8
    j = m * (1 + e) * v
    fmag = np.where(on, j * math.pi / (2 * tc) * np.sin(math.pi * (t - 1e-3) / tc), 0.0)
    u = -v + np.concatenate([[0], np.cumsum(0.5 * (fmag[1:] + fmag[:-1]) * np.diff(t))]) / m
    x1 = np.zeros((len(t), 3))
    x1[:, 0] = np.where(on, -d / 2 + 0.5e-6 * np.sin(math.pi * (t - 1e-3) / tc), -d / 2 - 1e-7)
    zeros = np.zeros((len(t), 3))
    u1 = zeros.copy()
    u1[:, 0] = -u
    f1 = zeros.copy()
    f1[:, 0] = -fmag
    x2 = -x1
    tr = CollisionTrace(t=t, x1=x1, x2=x2, u1=u1, u2=-u1, omega1=zeros, omega2=zeros, f1=f1,
                        f2=-f1, torque1=zeros, torque2=zeros, d1=d, d2=d, m1=m, m2=m)
    out = collision_metrics(tr, impulse_theory=theoretical_impulse(m / 2, 2 * v, e))
    assert out["impulse_Ns"] == pytest.approx(j, rel=1e-5)
    assert out["impulse_error_pct"] == pytest.approx(0.0, abs=1e-3)
    assert out["e_estimated"] == pytest.approx(e, rel=1e-5)
    assert out["interp_max_m"] == pytest.approx(1e-6, rel=1e-5)
    assert out["t_collision_s"] == pytest.approx(0.999e-3)  # first inside -> first outside
    assert out["peak_force_N"] == pytest.approx(j * math.pi / (2 * tc), rel=1e-5)


# -- bad input ------------------------------------------------------------------------------

@pytest.mark.parametrize("overrides, name", [
    ({"d1": -1}, "d1"),
    ({"dd1": 1}, "dd1"),
    ({"restitution": 0.9, "alpha": 0.1}, "restitution"),
    ({"u1": (0, 0, 0), "u2": (0, 0, 0)}, "u1"),
    ({"target": "wall", "u1": (-1, 0, 0)}, "u1"),
    ({"target": "wall", "impact_angle_deg": 10}, "impact_angle_deg"),
    ({"impact_angle_deg": 90}, "impact_angle_deg"),
    ({"dt": 1e-12}, "dt"),
    ({"collision_resolution_steps": 0}, "collision_resolution_steps"),
])
def test_bad_parameters_rejected_before_anything_runs(tmp_path, overrides, name):
    from dpmval.cli import main

    with pytest.raises(ParameterError) as err:
        CollisionScene().resolve(overrides)
    assert err.value.name == name
    out = tmp_path / "never"
    argv = ["collision", "--out", str(out)]
    for k, v in overrides.items():
        v = "(" + " ".join(map(str, v)) + ")" if isinstance(v, tuple) else v
        argv += ["--set", f"{k}={v}"]
    assert main(argv) == 2
    assert not out.exists()


# -- DPMFoam against closed form --------------------------------------------------------------

def test_elastic_impact_matches_hertz(scene, tmp_path, cache):
    """alpha = 0 at dt = tc/175: peak force, max overlap and contact time within 1%."""
    r = _run(scene, tmp_path, cache, alpha=0.0, dt=5e-7)
    assert r["interp_max_m"] == pytest.approx(r["hertz_delta_max_m"], rel=0.01)
    assert r["peak_force_N"] == pytest.approx(r["hertz_f_max_N"], rel=0.01)
    assert r["t_collision_s"] == pytest.approx(r["hertz_t_contact_s"], rel=0.01)
    assert r["e_estimated"] == pytest.approx(1.0, abs=1e-4)
    # and against the hand-computed numbers, not only the scene's own
    assert r["interp_max_m"] == pytest.approx(5.9407e-5, rel=0.01)
    assert r["peak_force_N"] == pytest.approx(0.86967, rel=0.01)
    assert r["t_collision_s"] == pytest.approx(8.742e-5, rel=0.01)


def test_head_on_restitution_is_returned(scene, tmp_path, cache):
    r = _run(scene, tmp_path, cache, restitution=0.9, dt=5e-7)
    assert r["e_estimated"] == pytest.approx(0.9, rel=0.005)
    assert r["impulse_error_pct"] == pytest.approx(0.0, abs=0.5)


def test_wall_impact_runs(scene, tmp_path, cache):
    r = _run(scene, tmp_path, cache, target="wall", u1=(1.0, 0.0, 0.0), dt=1e-6,
             wall_restitution=0.8)
    assert r["separated"]
    assert r["e_estimated"] == pytest.approx(0.8, rel=0.01)
    assert r["impulse_Ns"] == pytest.approx(r["impulse_theory_Ns"], rel=0.01)
    assert r["interp_max_m"] < r["hertz_delta_max_m"]  # damped: below the elastic overlap


def test_oblique_friction_spins_the_particles(scene, tmp_path, cache):
    r = _run(scene, tmp_path, cache, impact_angle_deg=30.0, youngs_modulus=5e10, dt=1e-7,
             friction=0.1)
    assert r["impulse_tangential_Ns"] > 0.02 * r["impulse_Ns"]
    assert r["spin1_rad_s"] > 100 and r["spin2_rad_s"] > 100
    assert r["impulse_Ns"] == pytest.approx(r["impulse_theory_Ns"], rel=0.02)


def test_warm_rerun_is_a_cache_hit(scene, tmp_path, cache):
    first = _run(scene, tmp_path, cache)
    t0 = time.monotonic()
    second = _run(scene, tmp_path, cache)
    assert second["cached"] and not first["cached"]
    assert second["key"] == first["key"]
    assert second["impulse_Ns"] == first["impulse_Ns"]
    assert time.monotonic() - t0 < 1.0
    trace = CollisionTrace.from_arrays(second["arrays"])
    assert len(trace.t) == first["samples"]


# -- paper cases ------------------------------------------------------------------------------

def test_paper_cases_within_bounds(tmp_path):
    """Cases 1, 14, 26 meet every bound; case 8 shows the paper's large error."""
    from dpmval.suites.collisions import run_collisions

    results = {r["case"]: r for r in run_collisions([1, 8, 14, 26], tmp_path)}
    for n in (1, 14, 26):
        r = results[n]
        assert r["checks_passed"], (n, r["check_results"])
        assert abs(r["impulse_error_pct"]) < 2
        assert abs(r["impulse_vs_paper_pct"]) < 1 and abs(r["interp_vs_paper_pct"]) < 2
    assert abs(results[8]["impulse_error_pct"]) > 10 and results[8]["checks_passed"]
    assert results[8]["contact_samples"] <= 1
    with open(tmp_path / "collisions.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    need = {"case", "impulse_Ns", "impulse_theory_Ns", "impulse_error_pct",
            "paper_impulse_Ns", "interp_max_m", "paper_interp_max_m", "e_estimated",
            "paper_e_estimated", "t_collision_s", "paper_t_collision_s", "peak_force_N",
            "wall_s", "backend", "key"}
    assert need <= set(rows[0]) and len(rows) == 4
    assert (tmp_path / "fig5a_no_cohesion.png").stat().st_size > 10_000
    assert (tmp_path / "force_time.csv").stat().st_size > 1000
    # the case folders keep only the compact trace, not thousands of text files
    assert not (tmp_path / "cases" / "case14-openfoam" / "postProcessing" / "trace").exists()


def test_collisions_cli_rejects_bad_case_list(tmp_path):
    from dpmval.cli import main

    assert main(["collisions", "--cases", "0-3", "--out", str(tmp_path / "x")]) == 2
    assert main(["collisions", "--cases", "a", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_paper_cases_carry_references():
    from dpmval.scenes.collision.paper_cases import load_cases, parse_case_list

    cases = load_cases()
    assert sorted(cases) == list(range(1, 38))
    assert cases[26].params["impact_angle_deg"] == 30.0 and cases[36].params["friction"] == 0
    assert cases[8].checks[0].kind == "beyond"
    assert {c.name for c in cases[1].checks} == {"impulse_vs_theory", "impulse_vs_paper",
                                                 "interp_vs_paper"}
    assert parse_case_list("1-3,26") == [1, 2, 3, 26]


def test_initial_spin_is_read_and_kept_without_friction(scene, tmp_path, cache):
    """Per-particle angular velocity goes in through 0/lagrangian angularMomentum."""
    r = _run(scene, tmp_path, cache, omega1=(0.0, 0.0, 500.0), friction=0.0)
    assert r["spin1_rad_s"] == pytest.approx(500.0, rel=1e-9)
    assert r["spin2_rad_s"] == pytest.approx(0.0, abs=1e-9)
    inertia = 0.1 * PAPER_MASS * 0.0025**2
    assert r["ke_before_J"] == pytest.approx(PAPER_MASS + 0.5 * inertia * 500.0**2)


# -- the trace reader and the suite's order (pure) ---------------------------------------------

def _dat(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# x y z U\n" + "".join(" ".join(repr(float(v)) for v in r) + "\n"
                                            for r in rows), encoding="utf-8")


def test_a_trace_file_reads_to_the_same_doubles_and_a_cut_one_is_refused(tmp_path):
    from dpmval.errors import HarnessError
    from dpmval.scenes.collision.scene import _read_dat

    rng = np.random.default_rng(3)
    rows = rng.normal(size=(2, 6)) * np.array([1e-3, 1e-3, 1e-18, 1.0, 1e-3, 1e-17])
    _dat(tmp_path / "a.dat", rows)
    got = _read_dat(str(tmp_path / "a.dat"))
    assert got.shape == (2, 6) and np.array_equal(got, rows)  # bit for bit
    (tmp_path / "b.dat").write_text("# x y z U\n1 2 3 4 5 6\n7 8 9\n", encoding="utf-8")
    with pytest.raises(HarnessError, match="not a table"):
        _read_dat(str(tmp_path / "b.dat"))


def test_the_collector_reads_in_batches_and_misses_no_step(tmp_path):
    """While the solver runs the step files are read every INGEST_STEPS steps (each
    complete step once), and the end picks up the rest: every step, no file left."""
    from dpmval.scenes.collision.scene import INGEST_STEPS, TRACE_FIELDS, TraceCollector

    root = tmp_path / "trace"
    c = TraceCollector(root, dt=1e-6)
    n = INGEST_STEPS * 2 + 5
    reads = []
    for step in range(1, n + 1):
        for fld in TRACE_FIELDS:
            _dat(root / fld / f"kinematicCloud_{step:08d}.dat", [[step, 0, 0, 1, 2, 3]])
        before = len(c.rows)
        c.on_time((step + 1) * 1e-6)  # "Time = t": steps below t are complete
        reads.append(len(c.rows) - before)
    assert sum(1 for r in reads if r) == 2  # two batches while running, not one per step
    c.ingest()
    assert sorted(c.rows) == list(range(1, n + 1))
    assert all(c.rows[s]["U"][0, 0] == s for s in c.rows)
    assert not [p for f in TRACE_FIELDS for p in (root / f).iterdir()]


def test_the_suite_starts_the_figure_cases_then_the_others_longest_first():
    from dpmval.scenes.collision.paper_cases import load_cases
    from dpmval.suites.collisions import FIGURE_TABLE, start_order

    scene = CollisionScene()
    cases = load_cases()
    tables = [c.table for c in cases.values()]
    steps = [scene.n_steps(scene.resolve(c.params)) for c in cases.values()]
    order = start_order(tables, steps)
    assert sorted(order) == list(range(37))
    plotted = [i for i in order if tables[i] == FIGURE_TABLE]
    assert order[:len(plotted)] == plotted and len(plotted) == 25  # Table 1 first
    for group in (plotted, order[len(plotted):]):
        assert [steps[i] for i in group] == sorted((steps[i] for i in group), reverse=True)
    rest = order[len(plotted):]
    assert list(cases)[rest[0]] == 37  # the longest of the paper's cases...
    # ...starts with more than its own length of other work left for the second core (a
    # solver's start costs ~170 steps: case 1 took 0.35 s for 17, case 37 2.56 s for 1178)
    assert sum(steps[i] + 170 for i in rest[1:]) > 1.5 * (steps[rest[0]] + 170)


def test_the_figures_are_drawn_while_the_other_cases_run(tmp_path, monkeypatch):
    """Fresh results of every case a figure plots: the figures are drawn in their own
    thread as soon as those are done, and are the bytes drawing them at the end gives; a
    cached rerun draws nothing ahead."""
    import threading

    from dpmval.suites import collisions as suite

    calls = []
    draw = suite.figures

    def spy(results, curves):
        calls.append((threading.current_thread().name, [r["case"] for r in results]))
        return draw(results, curves)

    monkeypatch.setattr(suite, "figures", spy)
    results = suite.run_collisions([26, 8, 9], tmp_path, force=True)
    assert calls == [("dpmval-figures", [8, 9])]  # Table 1's, in the cases' order
    at_end = draw(results, suite.force_curves(results))
    assert list(at_end) == ["fig5a_no_cohesion.png"]  # no cohesive case among them
    assert (tmp_path / "fig5a_no_cohesion.png").read_bytes() == at_end["fig5a_no_cohesion.png"]
    suite.run_collisions([26, 8, 9], tmp_path)  # all cached, outputs as they are
    assert len(calls) == 1


def test_compiled_templates_are_kept_beside_the_cache_and_render_alike(tmp_path):
    import shutil

    from dpmval.scenes import templating

    scene = CollisionScene()
    params = scene.resolve({})
    templating.make_environment.cache_clear()  # made under this test's cache folder
    scene.render(params, tmp_path / "a")
    kept = list((tmp_path / "default-cache" / "templates").rglob("*.cache"))
    assert kept  # the isolated cache of conftest
    templating.make_environment.cache_clear()  # a new process, as far as Jinja knows
    shutil.rmtree(tmp_path / "default-cache" / "rendered")  # rendered, not copied
    scene.render(params, tmp_path / "b")
    for f in (tmp_path / "a").rglob("*"):
        if f.is_file():
            assert f.read_bytes() == (tmp_path / "b" / f.relative_to(tmp_path / "a")
                                      ).read_bytes(), f


def test_a_rendering_done_before_is_written_from_its_kept_files(tmp_path, monkeypatch,
                                                                 caplog):
    """Kept rendered files: the same bytes and modes as a render, no Jinja; a damaged
    entry is dropped and the case rendered; a context that is not plain data has no
    key."""
    from dpmval.scenes import rendered, templating

    scene = CollisionScene()
    params = scene.resolve({})
    scene.render(params, tmp_path / "a")
    made = []
    real = templating.make_environment
    monkeypatch.setattr(templating, "make_environment",
                        lambda *a: made.append(a) or real(*a))
    scene.render(params, tmp_path / "b")
    assert not made  # nothing rendered: the kept files were written
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    for rel in files:
        a, b = tmp_path / "a" / rel, tmp_path / "b" / rel
        assert a.read_bytes() == b.read_bytes() and a.stat().st_mode == b.stat().st_mode
    [entry] = (tmp_path / "default-cache" / "rendered").glob("*/*")
    control = entry / "files" / "system" / "controlDict"
    control.write_bytes(control.read_bytes().replace(b"DPMFoam", b"icoFoam"))
    scene.render(params, tmp_path / "c")
    assert made and "does not verify" in caplog.text
    assert (tmp_path / "c/system/controlDict").read_bytes() == \
        (tmp_path / "a/system/controlDict").read_bytes()
    assert rendered.plain({"a": [1.0, (2, "x")], "b": None}) is not None
    assert rendered.plain({"a": np.float64(1.0)}) is None  # np.float64 is a float subclass
    assert rendered.plain({"a": [1, 2]}) != rendered.plain({"a": (1, 2)})


def test_a_cache_folder_that_cannot_be_written_only_means_compiling(tmp_path, monkeypatch):
    from dpmval.scenes import templating

    blocked = tmp_path / "file"
    # a file where the cache folder would be: every write fails
    blocked.write_text("", encoding="utf-8")
    monkeypatch.setenv("DPMVAL_CACHE", str(blocked))
    templating.make_environment.cache_clear()
    scene = CollisionScene()
    scene.render(scene.resolve({}), tmp_path / "case")
    assert (tmp_path / "case" / "system" / "controlDict").is_file()
    scene.render(scene.resolve({}), tmp_path / "again")  # nothing was kept: rendered
    assert (tmp_path / "again" / "system" / "controlDict").is_file()
    templating.make_environment.cache_clear()
