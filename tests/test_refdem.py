"""Reference DEM: contact laws, sub-cycling rule, DPMFoam agreement, analytic checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dpmval.execution.refdem import build_system, paper_cases, resolve, run_collision
from dpmval.metrics.collision import collision_metrics
from dpmval.refdem import verify
from dpmval.refdem.contact import pair_force, pair_material, wall_force, wall_material
from dpmval.refdem.integrate import DemSystem, n_sub_cycles
from dpmval.refdem.packing import bed_height, lattice, packing_fraction

DATA = Path(__file__).parent / "data" / "refdem_dpmfoam_traces.npz"
METRICS = ("impulse_Ns", "peak_force_N", "interp_max_m", "e_estimated", "t_collision_s")


def test_pair_force_is_openfoams_hertz_dashpot() -> None:
    """Normal force kN delta^1.5 - etaN u_n with OpenFOAM's E*, R, M; no tangential."""
    E, nu, alpha, d, m = 1e8, 0.35, 0.02, 0.0025, 2e-5
    estar, gstar, *_ = pair_material(E, nu, alpha, 1.5, 0.1, 0.0, 12)
    assert estar == pytest.approx(E / (2 * (1 - nu**2)), rel=1e-15)
    assert gstar == pytest.approx(E / (2 * (1 + nu)) / (2 * (2 - nu)), rel=1e-15)
    delta, un = 1e-5, -0.5  # approaching: U_AB . rHat < 0
    res = pair_force(d - delta, 0.0, 0.0, d - delta, un, 0.0, 0.0, 0, 0, 0, 0, 0, 0,
                     d, d, m, m, 0.0, 0.0, 0.0, 1e-7, estar, gstar, alpha, 1.5, 0.1, 0.0)
    kn = 4 / 3 * math.sqrt(d / 4) * estar
    eta = alpha * math.sqrt(m / 2 * kn) * delta**0.25
    assert res[0] == pytest.approx(kn * delta**1.5 - eta * un, rel=1e-14)
    assert res[1:9] == (0.0,) * 8


def test_sliding_resets_tangential_overlap_to_zero() -> None:
    """Coulomb branch: |fT| = mu |fN| against the slip, and the history becomes 0."""
    estar, gstar, *_ = pair_material(1e8, 0.35, 0.0, 1.5, 0.1, 0.0, 12)
    d, m, delta = 0.0025, 2e-5, 1e-5
    res = pair_force(d - delta, 0, 0, d - delta, 0.0, 1.0, 0.0, 0, 0, 0, 0, 0, 0,
                     d, d, m, m, 0.0, 1e-3, 0.0, 1e-6, estar, gstar, 0.0, 1.5, 0.1, 0.0)
    fn = 4 / 3 * math.sqrt(d / 4) * estar * delta**1.5
    assert res[1] == pytest.approx(-0.1 * fn, rel=1e-13)
    assert res[9:12] == (0.0, 0.0, 0.0)
    # torque on A: (rA * -x) ^ (fT y) with fT < 0: +z
    assert res[5] == pytest.approx((d / 2) * 0.1 * fn, rel=1e-13)
    assert res[8] == pytest.approx(res[5], rel=1e-13)  # same sense on B (equal radii)
    # sticking: small history, spring + dashpot, history kept
    res = pair_force(d - delta, 0, 0, d - delta, 0.0, 1e-4, 0.0, 0, 0, 0, 0, 0, 0,
                     d, d, m, m, 0.0, 0.0, 0.0, 1e-8, estar, gstar, 0.0, 1.5, 0.1, 0.0)
    kt = 8 * math.sqrt(d / 4 * delta) * gstar
    assert res[10] == pytest.approx(1e-12, rel=1e-12)
    assert res[1] == pytest.approx(-kt * 1e-12, rel=1e-12)


def test_wall_force_and_cohesion() -> None:
    pe, wall = 1e8, 2e8
    estar, gstar, *_ = wall_material(pe, 0.35, wall, 0.23, 0.0, 1.5, 0.1, 1e5, 12)
    assert estar == pytest.approx(1 / ((1 - 0.35**2) / pe + (1 - 0.23**2) / wall), rel=1e-15)
    r, m, dist = 0.00125, 2e-5, 0.00124
    res = wall_force(0.0, 0.0, dist, dist, 0, 0, 0, 0, 0, 0, r, m, 0, 0, 0, 1e-6, True,
                     estar, gstar, 0.0, 1.5, 0.1, 1e5)
    kn = 4 / 3 * math.sqrt(r) * estar
    expect = kn * (r - dist) ** 1.5 - 1e5 * math.pi * (r * r - dist * dist)
    assert res[2] == pytest.approx(expect, rel=1e-13)


@pytest.mark.parametrize("case, expected", [(1, 3), (3, 187), (5, 2), (8, 27), (16, 23),
                                            (26, 3), (37, 2)])
def test_sub_cycles_as_dpmfoam_logged(case: int, expected: int) -> None:
    """First-step nSubCycles; the expected values are DPMFoam v1912's log lines."""
    sysm, _ = build_system(paper_cases()[case]["params"])
    p = resolve(paper_cases()[case]["params"])
    assert n_sub_cycles(sysm.v, sysm.L, sysm.d, sysm.rho, sysm.inertia, sysm.material.pair,
                        sysm.material.wall, p["dt"]) == expected


def test_37_paper_cases_agree_with_dpmfoam() -> None:
    """refdem (live) vs DPMFoam v1912 (stored) on all 37 paper cases: <= 1e-6 relative
    in impulse, peak force, max overlap, restitution and collision time.

    The DPMFoam traces were written by the collision scene (``dpmval refdem reference``,
    17-digit per-step dataCloud output); the refdem side runs the same scene parameters
    (``load_cases()``, checked against the ones stored). Metrics are the scene's own
    :func:`collision_metrics`, applied to both traces.
    """
    import json

    from dpmval.refdem.reference import load_reference
    from dpmval.scenes.collision.paper_cases import load_cases
    from dpmval.scenes.collision.scene import CollisionScene

    ref, meta = load_reference(DATA)
    cases = load_cases()
    assert sorted(ref) == list(range(1, 38))
    scene = CollisionScene()
    worst = 0.0
    for c, foam in ref.items():
        params = scene.resolve(cases[c].params)
        stored = meta["cases"][str(c)]
        assert json.loads(json.dumps(params, default=list)) == stored, c
        mine = run_collision(params)
        assert len(mine.t) == len(foam.t), c
        mf, mr = collision_metrics(foam), collision_metrics(mine)
        for k in METRICS:
            rel = abs(mr[k] - mf[k]) / abs(mf[k])
            worst = max(worst, rel)
            assert rel <= 1e-6, (c, k, mr[k], mf[k])
    assert worst < 1e-6


def test_default_gap_puts_first_contact_mid_sub_cycle() -> None:
    """The default gap: ~2.5 steps, first contact half a sub-step after a boundary (an
    even sub-cycle count with a plain 2.5 steps would put it exactly on one)."""
    from dpmval.scenes.collision.paper_cases import load_cases
    from dpmval.scenes.collision.params import initial_geometry, initial_sub_cycles
    from dpmval.scenes.collision.scene import CollisionScene

    scene = CollisionScene()
    seen_even = False
    for case in load_cases().values():
        p = scene.resolve(case.params)
        n0 = initial_sub_cycles(p)
        sysm, _ = build_system(p)
        assert n0 == n_sub_cycles(sysm.v, sysm.L, sysm.d, sysm.rho, sysm.inertia,
                                  sysm.material.pair, sysm.material.wall, p["dt"])
        phase = initial_geometry(p)["t_contact"] / (p["dt"] / n0)
        assert phase % 1.0 == pytest.approx(0.5, abs=1e-6), case.case
        assert 2.5 <= initial_geometry(p)["t_contact"] / p["dt"] < 2.5 + 0.5 / n0 + 1e-9
        seen_even |= n0 % 2 == 0
    assert seen_even


def test_paper_table_values_reproduced() -> None:
    """Converged cases reproduce the paper's e and contact time (Tables 1-2)."""
    cases = paper_cases()
    for c in (15, 16):  # oblique e: see the report (KE-based e includes sliding loss)
        m = collision_metrics(run_collision(cases[c]["params"]))
        assert m["e_estimated"] == pytest.approx(cases[c]["paper"]["e_estimated"], abs=2e-4)
        assert m["t_collision_s"] == pytest.approx(cases[c]["paper"]["t_collision_s"],
                                                   rel=0.02)


def test_refdem_result_key_covers_the_code_it_runs() -> None:
    """A refdem result's cache key hashes the adapter, the whole refdem core and, through
    their imports, the physics and the scene geometry they run with (not DPMFoam's
    scene code)."""
    from dpmval.execution.refdem import result_sources
    from dpmval.refdem.sources import PACKAGE_ROOT

    names = {p.relative_to(PACKAGE_ROOT).as_posix() for p in result_sources()}
    assert {"execution/refdem.py", "refdem/pour.py", "refdem/contact.py", "refdem/integrate.py",
            "physics/contact.py", "scenes/collision/params.py"} <= names
    assert not names & {"scenes/collision/scene.py", "scenes/base.py", "foam/runner.py"}


def test_package_fingerprint_sees_every_edit(tmp_path: Path) -> None:
    """What the refdem digest's memo is keyed by changes with a file's content, a new
    file and a renamed one (each can change which modules the digest hashes)."""
    from dpmval.execution.key import package_fingerprint

    (tmp_path / "refdem").mkdir()
    (tmp_path / "refdem" / "contact.py").write_text("import dpmval.physics\n", encoding="utf-8")
    seen = {package_fingerprint(tmp_path)}
    (tmp_path / "refdem" / "contact.py").write_text("import dpmval.physics  # \n", encoding="utf-8")
    seen.add(package_fingerprint(tmp_path))
    (tmp_path / "physics.py").write_text("", encoding="utf-8")
    seen.add(package_fingerprint(tmp_path))
    (tmp_path / "physics.py").rename(tmp_path / "params.py")
    seen.add(package_fingerprint(tmp_path))
    assert len(seen) == 4


def test_refdem_digest_parses_once_per_state_of_the_sources(monkeypatch) -> None:
    """The producer id of a refdem result is the digest of its sources, found by parsing
    them only when the package's files changed (the memo's key), not once per case."""
    from dpmval.execution import key
    from dpmval.execution import refdem as refdem_adapter
    from dpmval.execution.refdem import source_digest

    assert key.producer_id("refdem") == f"backend=refdem:{source_digest()}"
    state = {"fingerprint": "a", "parses": 0}

    def counted() -> str:
        state["parses"] += 1
        return f"digest-{state['fingerprint']}"

    monkeypatch.setattr(key, "_REFDEM_DIGESTS", {})
    # refdem_digest imports it where it is called (the adapter loads numba)
    monkeypatch.setattr(refdem_adapter, "source_digest", counted)
    monkeypatch.setattr(key, "package_fingerprint", lambda: state["fingerprint"])
    assert {key.refdem_digest() for _ in range(5)} == {"digest-a"}
    state["fingerprint"] = "b"  # a source file changed
    assert key.producer_id("refdem-kept") == "backend=refdem-kept:digest-b"
    assert state["parses"] == 2


def test_analytic_checks() -> None:
    rows = verify.run_all()
    bad = [r.row() for r in rows if not r.ok]
    assert not bad, bad
    assert len(rows) >= 11


def test_cell_list_finds_every_contact() -> None:
    """Verlet/cell list vs brute force on a random dense cloud: same forces."""
    rng = np.random.default_rng(1)
    n, d = 400, 0.001
    x = rng.uniform(0, 0.01, (n, 3))
    mat = verify._mat(alpha=0.1, mu=0.3)
    sysm = DemSystem(x=x, v=rng.normal(0, 0.1, (n, 3)), omega=np.zeros((n, 3)),
                     d=np.full(n, d), rho=np.full(n, 2500.0), material=mat)
    sysm.step(1e-7, 1)
    f = np.zeros((n, 3))
    for i in range(n):
        for j in range(i + 1, n):
            r = x[i] - x[j]
            delta = d - np.linalg.norm(r)
            if delta > 0:
                # sign only: the force along r is repulsive for approaching or static pairs
                f[i] += r
                f[j] -= r
    touched = np.linalg.norm(f, axis=1) > 0
    assert np.array_equal(touched, np.linalg.norm(sysm.f, axis=1) > 0)


def test_lattice_and_packing_measures() -> None:
    bmin, bmax = (-0.0075, -0.0075, 0.0), (0.0075, 0.0075, 0.3)
    x = lattice(500, 0.0025, bmin, bmax)
    gaps = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(500)
    assert gaps.min() > 0.0025
    assert x[:, 0].min() > bmin[0] + 0.00125 and x[:, 0].max() < bmax[0] - 0.00125
    h = bed_height(x, 0.0025)
    phi = packing_fraction(x, 0.0025, bmin, bmax)
    assert 0.45 < phi < 0.55 and 0.03 < h < 0.04
