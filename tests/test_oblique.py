"""Oblique impacts with friction: theory by hand, DPMFoam vs refdem on the tangential
numbers, the reset-vs-kept A/B, and ``dpmval oblique --profile smoke`` end to end."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from dpmval.metrics import oblique as th
from dpmval.scenes.collision.params import g_star

# -- theory, by hand -------------------------------------------------------------------


def test_effective_masses_by_hand() -> None:
    # wall: 1/m_t = 1/m + r^2/(0.1 m d^2) = (1 + 2.5)/m
    m_n, m_t = th.effective_masses(1.0, 0.01)
    assert m_n == pytest.approx(1.0) and m_t == pytest.approx(2.0 / 7.0)
    # two equal spheres: m_n = m/2, 1/m_t = 2/m + 2 * 2.5/m = 7/m
    m_n, m_t = th.effective_masses(1.0, 0.01, 1.0, 0.01)
    assert m_n == pytest.approx(0.5) and m_t == pytest.approx(1.0 / 7.0)


def test_rigid_body_regimes_by_hand() -> None:
    # v_n = V_t = 1, e = 1, m = 1, wall: J_n = 2; mu J_n = 0.2 < m_t V_t = 2/7: slides
    r = th.rigid_body_impulses(1.0, 1.0, 1.0, 2 / 7, 1.0, 0.1)
    assert r["regime"] == "sliding" and r["j_n"] == pytest.approx(2.0)
    assert r["j_t"] == pytest.approx(0.2)
    # mu = 0.2: mu J_n = 0.4 > 2/7: the contact point is stopped, J_t = m_t V_t
    r = th.rigid_body_impulses(1.0, 1.0, 1.0, 2 / 7, 1.0, 0.2)
    assert r["regime"] == "sticking" and r["j_t"] == pytest.approx(2 / 7)
    # spin of a 10 mm, 1 kg sphere after J_t = 0.2: 0.2 * 0.005 / (0.1 * 1e-4) = 100
    assert th.spin_after(0.2, 1.0, 0.01) == pytest.approx(100.0)
    # the regime rule in psi form is the same condition (psi1 >= 2 chi (1 + e))
    kappa = th.mindlin_ratio(0.3)
    x = th.chi(kappa, 1.0, 2 / 7)
    for mu in (0.1, 0.2):
        p1 = th.psi(1.0, 1.0, kappa, mu)
        regime = th.rigid_body_impulses(1.0, 1.0, 1.0, 2 / 7, 1.0, mu)["regime"]
        assert th.regime_name(p1, x, 1.0) == regime


def test_stiffness_ratio_and_chi_by_hand() -> None:
    # nu = 0.3: 2(1 - nu)/(2 - nu) = 1.4/1.7; chi = 3.5 (1 - nu)/(2 - nu) = 2.45/1.7
    assert th.mindlin_ratio(0.3) == pytest.approx(1.4 / 1.7)
    assert th.chi(th.mindlin_ratio(0.3), 1.0, 2 / 7) == pytest.approx(2.45 / 1.7)
    # OpenFOAM's pair and wall E*, G* of one material give Mindlin's ratio
    E, nu = 7e10, 0.22
    base = {"youngs_modulus": E, "poisson_ratio": nu, "wall_youngs_modulus": E,
            "wall_poisson_ratio": nu}
    e_pair = E / (2 * (1 - nu**2))
    e_wall = 1 / (2 * (1 - nu**2) / E)
    assert th.stiffness_ratio(e_pair, g_star({**base, "target": "particle"})) == \
        pytest.approx(th.mindlin_ratio(nu))
    assert th.stiffness_ratio(e_wall, g_star({**base, "target": "wall"})) == \
        pytest.approx(th.mindlin_ratio(nu))
    assert th.psi2_sliding(10.0, 1.5, 1.0) == pytest.approx(4.0)


def test_g_star_is_refdem_s() -> None:
    """The scene's G* (collision_params.g_star) is refdem's material value, pair and wall."""
    from dpmval.refdem.contact import GSTAR, pair_material, wall_material

    p = {"youngs_modulus": 5e10, "poisson_ratio": 0.3, "wall_youngs_modulus": 2e11,
         "wall_poisson_ratio": 0.25}
    assert g_star({**p, "target": "particle"}) == pytest.approx(
        pair_material(5e10, 0.3, 0.0, 1.5, 0.1, 0.0, 12)[GSTAR], rel=1e-14)
    assert g_star({**p, "target": "wall"}) == pytest.approx(
        wall_material(5e10, 0.3, 2e11, 0.25, 0.0, 1.5, 0.1, 0.0, 12)[GSTAR], rel=1e-14)


def test_compliant_impact_limits() -> None:
    """Elastic and frictionless: J_n = 2 m v, no J_t; sliding throughout: J_t = mu J_n;
    a stiff friction (no sliding at all) stores and returns the tangential motion."""
    E, nu, d, rho = 7e10, 0.22, 0.005, 2500.0
    m = rho * math.pi / 6 * d**3
    m_n, m_t = th.effective_masses(m, d)
    es = 1 / (2 * (1 - nu**2) / E)
    gs = g_star({"target": "wall", "youngs_modulus": E, "poisson_ratio": nu,
                 "wall_youngs_modulus": E, "wall_poisson_ratio": nu})
    kw = {"m_n": m_n, "m_t": m_t, "r_star": d / 2, "e_star": es, "g_star": gs,
          "alpha": 0.0}
    r = th.compliant_impact(1.0, 0.5, mu=0.0, **kw)
    assert r["j_n"][0] == pytest.approx(2 * m, rel=1e-4) and r["j_t"][0] == 0.0
    r = th.compliant_impact(1.0, 5.0, mu=0.1, **kw)  # psi1 = 8.9 kappa... >> 4 chi
    assert r["j_t"][0] == pytest.approx(0.1 * r["j_n"][0], rel=1e-3)
    # no sliding and no damping: the tangential energy comes back (|V_t'| ~ V_t)
    r = th.compliant_impact(1.0, 0.01, mu=100.0, **kw)
    assert abs(r["v_t_after"][0]) == pytest.approx(0.01, rel=0.02)


# -- DPMFoam vs refdem, and the A/B switch ---------------------------------------------

@pytest.mark.solver
def test_tangential_numbers_dpmfoam_vs_refdem(tmp_path: Path) -> None:
    """Pair and wall, sliding (40 deg) and sticking (20 deg) for the alumina-like
    material at CRS 40 (N ~ 100 steps per contact, where the reset already matters):
    every tangential number of refdem equals DPMFoam's to round-off; refdem-kept meets
    rigid-body theory in gross sliding where the reset misses it."""
    from dpmval.cache import ResultCache
    from dpmval.execution import execute
    from dpmval.scenes.collision.scene import CollisionScene
    from dpmval.suites.oblique import AGREE_FIELDS, SLIP_SCALE, case_params, rel_diff

    scene = CollisionScene()
    cache = ResultCache(tmp_path / "cache")
    for target in ("wall", "particle"):
        for angle, regime in ((40.0, "sliding"), (20.0, "sticking")):
            params = scene.resolve(case_params("alumina", target, angle, 40))
            res = {b: execute(scene, params, tmp_path / f"{target}-{angle:g}-{b}",
                              backend=b, cache=cache, progress=False)
                   for b in ("openfoam", "refdem", "refdem-kept")}
            foam, ref, kept = res["openfoam"], res["refdem"], res["refdem-kept"]
            assert foam["regime"] == ref["regime"] == regime, (target, angle)
            for f in AGREE_FIELDS:  # beta, psi2: relative to the incident slip
                scale = SLIP_SCALE[f](foam) if f in SLIP_SCALE else None
                assert rel_diff(ref[f], foam[f], scale) <= 1e-9, (target, angle, f, ref[f],
                                                                  foam[f])
            assert foam["jt_Ns"] > 0 and foam["slip_in_m_s"] > 0
            if regime == "sliding":
                assert abs(kept["spin1_error_pct"]) < 2.0, kept["spin1_error_pct"]
                assert abs(kept["jt_error_pct"]) < 2.0
                # the reset loses friction: DPMFoam below theory by more than the tolerance
                assert foam["jt_error_pct"] < -2.0, foam["jt_error_pct"]


@pytest.mark.solver
def test_oblique_command_smoke(tmp_path: Path, capsys) -> None:
    """`dpmval oblique --profile smoke`: 8 impacts x 3 backends through the executor;
    oblique.csv, the summary and both figures; DPMFoam's gross-sliding check fails at
    N ~ 1000 steps per contact (exit 1, the measured gap), refdem-kept's passes; a
    second run is served from the cache; ``report --gate paper`` exits 1 on it while the
    baseline gate would pass (v1912's known deviations, unchanged)."""
    from dpmval.cli import main

    out = tmp_path / "results" / "oblique"
    code = main(["oblique", "--profile", "smoke", "--out", str(out), "--max-cores", "2"])
    assert code == 1
    with open(out / "oblique.csv", encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 2 * 2 * 3
    for name in ("fig_oblique_psi.png", "fig_oblique_convergence.png"):
        assert (out / name).stat().st_size > 10_000
    summ = json.loads((out / "oblique_summary.json").read_text(encoding="utf-8"))
    assert summ["agreement"]["cases"] == 8
    assert max(v for k, v in summ["agreement"].items() if k.startswith("max_rel_")) < 1e-9
    kept = [c for c in summ["checks"] if c["backend"] == "refdem-kept"]
    assert kept and all(c["passed"] for c in kept)
    verdict = {(v["backend"], v["regime"]): v["verdict"] for v in summ["verdicts"]}
    assert verdict[("refdem-kept", "sliding")].startswith("converges to theory")
    assert not verdict[("openfoam", "sliding")].startswith("converges to theory")
    fine = [r for r in rows if r["backend"] == "openfoam" and r["regime"] == "sliding"
            and r["crs"] == "400"]
    assert fine and all(float(r["spin1_error_pct"]) < -2.0 for r in fine)
    assert np.isfinite([float(r["psi2_compliant"]) for r in rows]).all()
    code = main(["oblique", "--profile", "smoke", "--out", str(out)])
    with open(out / "oblique.csv", encoding="utf-8", newline="") as fh:
        again = list(csv.DictReader(fh))
    assert code == 1 and all(r["cached"] == "True" for r in again)
    # the report on this run, judged against the shipped baseline (its smoke-profile rows):
    # v1912's known failures fail the paper's gate and pass the baseline's; then the
    # report's section: its checks, the A/B and verdict tables, the two figures
    from tests.report_helpers import parse

    capsys.readouterr()
    assert main(["report", "--results", str(tmp_path / "results"), "--out",
                 str(tmp_path / "report"), "--no-pdf", "--gate", "paper"]) == 1
    printed = capsys.readouterr().out
    assert "gate paper: Gross sliding: tangential impulse" in printed
    verdict = json.loads((tmp_path / "report" / "verdict.json").read_text(encoding="utf-8"))
    assert verdict["gates"]["baseline"] == [], verdict["gates"]["baseline"]
    assert verdict["sentence"].endswith("known deviations of DPMFoam v1912, unchanged"), \
        verdict["sentence"]
    status = {c["name"]: c["paper"] for c in verdict["checks"]}
    assert status["Gross sliding: spin after the impact vs rigid-body theory (DPMFoam)"] \
        == "fail"
    assert status["Gross sliding: spin after the impact vs rigid-body theory "
                  "(refdem, kept)"] == "pass"
    assert status["refdem reproduces DPMFoam's tangential numbers"] == "pass"
    html = (tmp_path / "report" / "index.html").read_text(encoding="utf-8")
    tables = parse(html).tables
    assert {"table-oblique-ab", "table-oblique-verdicts", "table-oblique-sliding"} <= set(
        tables)
    assert html.count('id="fig-oblique-') == 2


def test_single_collision_says_when_friction_misses_theory(tmp_path: Path, capsys) -> None:
    """``dpmval collision`` at Table 2's 30° (μ = 0.1, the contact sticks): J_t is ~10 %
    below the continuous-time theory on DPMFoam, and one line under the numbers says so
    and names the cause; a head-on impact (no slip) has no such line."""
    from dpmval.cli import main

    assert main(["collision", "--set", "impact_angle_deg=30", "--out",
                 str(tmp_path / "oblique")]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "verdict:" in ln]
    assert len(lines) == 1, lines
    assert "beyond ±2 %" in lines[0] and "resets the tangential spring" in lines[0]
    assert "docs/oblique.md" in lines[0]
    assert main(["collision", "--out", str(tmp_path / "normal")]) == 0
    assert "verdict:" not in capsys.readouterr().out
