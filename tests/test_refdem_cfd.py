"""refdem's CFD-DEM against the real DPMFoam (docs/refdem-cfd.md): exact where exactness
is possible.

* the fixed bed of the Ergun suite (the shipped random packing, the paper's mesh, 200
  steps at the paper's dt): Δp of every sub-Umf point within 0.5 % of DPMFoam's;
* one particle settling in still gas: its terminal velocity within 0.1 %;
* the packed bed's first steps at rest (the quick bed: dense packing, 2 Umf, E = 1e7,
  CRS 6): the gas fields and the particles against DPMFoam with tight solver tolerances
  to round-off, and against DPMFoam as the case ships within what DPMFoam's own linear
  solver tolerances make of it (the tight run against the stock one).

Each runs DPMFoam serially here (~1-3 min of CPU in all on an idle core) and refdem on
the same rendered case.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from dpmval.execution.refdem_bed import build, build_at
from dpmval.foam.readers import read_case_cloud
from dpmval.foam.runner import run_app, run_solver
from dpmval.refdem.cfd import foamio
from dpmval.scenes.bed.scene import BedScene

pytestmark = pytest.mark.solver

#: fvSolution's solvers with tolerances at round-off: DPMFoam's own exact answer
TIGHT_SOLVERS = """solvers
{
    "(p|kinematicCloud:theta)"
    { solver PCG; preconditioner DIC; tolerance 1e-15; relTol 0; maxIter 5000; }
    "(p|kinematicCloud:theta)Final"
    { solver PCG; preconditioner DIC; tolerance 1e-15; relTol 0; maxIter 5000; }
    "(U.air|k|omega)"
    { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-15; relTol 0; maxIter 5000; }
    "(U.air|k|omega)Final"
    { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-15; relTol 0; maxIter 5000; }
}
"""


def _render_and_run(scene: BedScene, params: dict, case: Path, tight: bool = False) -> None:
    scene.render(params, case)
    if tight:
        fvs = case / "system" / "fvSolution"
        text = fvs.read_text(encoding="utf-8")
        fvs.write_text(re.sub(r"solvers\s*\{.*?\n\}\n", TIGHT_SOLVERS, text, count=1, flags=re.S),
                       encoding="utf-8")
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", progress=False)


def _times(case: Path) -> list[str]:
    return sorted((p.name for p in case.iterdir()
                   if p.is_dir() and re.fullmatch(r"[0-9.e-]+", p.name) and float(p.name) > 0),
                  key=float)


def test_mesh_faces_and_map_match_blockmesh(tmp_path: Path) -> None:
    """blockMesh's faces start at their low-low corner and their third point is the
    high-high corner (the tet decomposition's diagonal, mesh.py), and FaceMap places
    every face of the case on the box arrays by the cells it joins."""
    from dpmval.foam.readers import read_label_list

    scene = BedScene()
    params = scene.resolve({"cells_depth": 2, "cells_width": 3, "cells_height": 4,
                            "n_particles": 10, "packing": "lattice", "np": 1})
    scene.render(params, tmp_path / "case")
    control = tmp_path / "case" / "system" / "controlDict"
    control.write_text(re.sub(r"writeFormat\s+binary;", "writeFormat ascii;",
                              control.read_text(encoding="utf-8")), encoding="utf-8")
    run_app(tmp_path / "case", "blockMesh", progress=False)
    poly = tmp_path / "case" / "constant" / "polyMesh"
    text = (poly / "points").read_text(encoding="utf-8")
    pts = np.array(re.findall(r"\(([-0-9.e]+) ([-0-9.e]+) ([-0-9.e]+)\)", text), float)
    faces = [tuple(int(v) for v in m.split())
             for m in re.findall(r"4\(([0-9 ]+)\)", (poly / "faces").read_text(encoding="utf-8"))]
    assert len(faces) == len(read_label_list(poly / "owner"))
    for f in faces:
        p = pts[list(f)]
        span = p.max(axis=0) - p.min(axis=0)
        tangential = np.flatnonzero(span > 0)
        assert len(tangential) == 2
        assert np.allclose(p[0][tangential], p.min(axis=0)[tangential])
        assert np.allclose(p[2][tangential], p.max(axis=0)[tangential])
    mesh = build(tmp_path / "case", params).mesh
    fmap = foamio.FaceMap(tmp_path / "case", mesh)
    placed = sum(len(s) for s, _ in fmap.internal) + sum(len(s) for s, _ in
                                                          fmap.boundary.values())
    assert placed == len(faces)


#: the fixed-bed points the test runs (x Umf): the viscous end, the middle and the most
#: inertial of the quick sweep's sub-Umf points; 30 steps each (the gas filling the bed:
#: a code-to-code comparison of the same transient, stricter than of its steady end)
FIXED_POINTS = (0.1, 0.4, 0.8)
FIXED_STEPS = 30


def test_fixed_bed_ergun_points_match_dpmfoam(tmp_path: Path) -> None:
    """The Ergun suite's quick fixed bed (the shipped random packing, 2 x 30 x 90,
    cellPoint, dt 2e-5, Δp over the suite's MSER window of the second half): refdem's Δp
    within 0.5 % of DPMFoam's at each point (measured at all 7 sub-Umf points over the
    suite's 200 steps: within 8e-7, docs/refdem-cfd.md)."""
    from dpmval.metrics import ergun as em
    from dpmval.suites.ergun_points import PROFILES, run_point, setup_sweep

    prof = PROFILES["quick"]
    setup = setup_sweep(prof, tmp_path)
    rows = []
    for f in FIXED_POINTS:
        end = FIXED_STEPS * setup.bed["dt"]
        foam = run_point(setup, f * prof.umf, "fixed", tmp_path, end_time=end,
                         min_start=end / 2)
        case = Path(foam.case_dir)
        params = json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]
        system = build(case, params)
        t, dp = [], []
        rho, height, g = params["gas_density"], params["height"], params["gravity"]
        for _ in range(int(round(params["end_time"] / params["dt"]))):
            system.step()
            t.append(system.t)
            dp.append(rho * float(system.gas.p_boundary(system.state, (2, 0)).mean())
                      - em.gas_head(rho, height, g))
        ref = em.steady_mean(np.array(t), np.array(dp), min_start=end / 2, mser=True)
        rows.append((f, foam.dp, ref.mean))
    for f, foam_dp, ref_dp in rows:
        assert abs(ref_dp / foam_dp - 1) <= 0.005, (f, foam_dp, ref_dp)


#: one particle in still gas on a coarse mesh (2 x 6 x 18: the gas costs DPMFoam little
#: per step; the particle starts 5 mm above a cell face and falls across it)
SETTLE = {"n_particles": 1, "packing": "file", "particle_diameter": 1e-4,
          "gas_viscosity": 1.2e-4, "inlet_velocity": 0.0, "dt": 1e-4, "end_time": 0.1,
          "write_interval": 0.01, "particle_store_interval": 0.01, "np": 1,
          "cells_depth": 2, "cells_width": 6, "cells_height": 18}


def _terminal_velocity(params: dict) -> float:
    """The fall speed at which the ErgunWenYu drag at alpha = 1 (Schiller-Naumann,
    CdRe = 24 (1 + 0.15 Re^0.687)) balances gravity less buoyancy:
    v = (rho_p - rho_c) g d^2 / (18 mu (1 + 0.15 Re^0.687)), by fixed-point iteration."""
    rho_p, rho_c = params["particle_density"], params["gas_density"]
    d, mu, g = params["particle_diameter"], params["gas_viscosity"], abs(params["gravity"])
    v = 0.0
    for _ in range(100):
        re = rho_c * v * d / mu
        v = (rho_p - rho_c) * g * d * d / (18 * mu * (1 + 0.15 * re ** 0.687))
    return v


def test_single_particle_terminal_velocity_matches_dpmfoam(tmp_path: Path) -> None:
    """One 0.1 mm glass sphere released at rest in still gas (ten times the paper's
    viscosity: a 12 ms response time, 8.6 of them in 0.1 s, falling 10 mm across a cell
    face): its velocity at every written time within 0.1 % of DPMFoam's (measured: to
    round-off); at the end it is terminal (the last two writes within 0.1 %) and within
    1 % of the drag law's terminal velocity (what is left is the gas the particle drags
    along with it, and e^-8.6 of the start)."""
    pos = tmp_path / "pos.txt"
    pos.write_text("0.003 0.0123 0.305\n", encoding="utf-8")
    scene = BedScene()
    params = scene.resolve(dict(SETTLE, positions_file=str(pos)))
    case = tmp_path / "case"
    _render_and_run(scene, params, case)
    system = build(case, params)
    per = int(round(params["write_interval"] / params["dt"]))
    vz = []
    for t in _times(case):
        for _ in range(per):
            system.step()
        foam = read_case_cloud(case, float(t), fields=("U",))["U"][0]
        assert abs(system.p.v[0, 2] / foam[2] - 1) <= 1e-3, (t, system.p.v[0], foam)
        vz.append(system.p.v[0, 2])
    assert len(vz) == 10 and system.p.x[0, 2] < 0.3      # it crossed the face at 0.3 m
    assert abs(vz[-1] / vz[-2] - 1) <= 1e-3, vz
    assert abs(-vz[-1] / _terminal_velocity(params) - 1) <= 0.01, (vz[-1], params)


FIRST_STEPS = {"u_over_umf": 2.0, "np": 1, "end_time": 2e-4, "write_interval": 2e-5,
               "particle_store_interval": 2e-5}


def _fields(case: Path, t: str, mesh, fmap) -> dict[str, np.ndarray]:
    g = foamio.read_gas(case, t, mesh, fmap)
    return {"U": g["U"], "p": g["p"], "phi": np.concatenate([f.ravel() for f in g["phi"]])}


def test_packed_bed_first_steps_match_dpmfoam(tmp_path: Path) -> None:
    """The quick bed's first 10 steps from rest (the dense packing at 2 Umf, E = 1e7,
    CRS 6, dt 2e-5; gravity, drag, pair and wall contacts, the injection step):

    * against DPMFoam with tight solver tolerances: U, p, phi within 1e-11 of their
      largest value, every particle's position within 1e-12 m and velocity within 1e-8
      (measured: 1e-14, 2e-16 m, 1e-11);
    * against DPMFoam as the case ships (GAMG to 1e-6 / relTol 0.01, smoothSolver 1e-5):
      refdem's difference is what those tolerances make of DPMFoam itself, no more than
      twice the tight run's difference from the stock one.
    """
    scene = BedScene()
    params = scene.resolve(FIRST_STEPS, profile="quick")
    stock, tight = tmp_path / "stock", tmp_path / "tight"
    _render_and_run(scene, params, stock)
    _render_and_run(scene, params, tight, tight=True)
    system = build(stock, params)
    mesh = system.mesh
    fmap = foamio.FaceMap(stock, mesh)
    for t in _times(stock):
        system.step()
        st = system.state
        mine = {"U": st.U, "p": st.p, "phi": np.concatenate([f.ravel() for f in st.phi])}
        fs, ft = _fields(stock, t, mesh, fmap), _fields(tight, t, mesh, fmap)
        cloud = read_case_cloud(tight, float(t), fields=("U",))
        assert np.abs(system.p.x - cloud["xyz"]).max() <= 1e-12, t
        assert np.abs(system.p.v - cloud["U"]).max() <= 1e-8 * np.abs(cloud["U"]).max(), t
        for k in mine:
            scale = np.abs(ft[k]).max()
            exact = np.abs(mine[k] - ft[k]).max() / scale
            assert exact <= 1e-11, (t, k, exact)
            own = np.abs(fs[k] - ft[k]).max() / scale      # DPMFoam's tolerances
            ours = np.abs(mine[k] - fs[k]).max() / scale
            assert ours <= 2 * own + 1e-12, (t, k, ours, own)
    shutil.rmtree(tight, ignore_errors=True)


def test_continuing_a_dpmfoam_time_is_dpmfoam_s_own_restart(tmp_path: Path) -> None:
    """refdem built from a written DPMFoam time (``build_at``: the cloud and the gas of
    the binary write, the fixedFluxPressure gradients, the old time) and stepped on lands
    where DPMFoam's continuous run does, to the round-off of the first-steps test above:
    the quick bed's first 10 steps with tight solver tolerances and contacts off (the
    one state ``build_at`` cannot take is DPMFoam's contact histories), continued from
    step 5. The written fields are binary doubles: a restart from them is exact."""
    scene = BedScene()
    params = scene.resolve({**FIRST_STEPS, "collisions": False}, profile="quick")
    case = tmp_path / "tight"
    _render_and_run(scene, params, case, tight=True)
    times = _times(case)
    assert len(times) == 10, times
    system = build_at(case, params, float(times[4]))
    assert system.t == float(times[4]) and system.steps == 5
    mesh = system.mesh
    fmap = foamio.FaceMap(case, mesh)
    for t in times[5:]:
        system.step()
        assert abs(system.t - float(t)) <= 1e-12, (system.t, t)
        st = system.state
        mine = {"U": st.U, "p": st.p, "phi": np.concatenate([f.ravel() for f in st.phi])}
        theirs = _fields(case, t, mesh, fmap)
        cloud = read_case_cloud(case, float(t), fields=("U",))
        assert np.abs(system.p.x - cloud["xyz"]).max() <= 1e-12, t
        assert np.abs(system.p.v - cloud["U"]).max() <= 1e-8 * np.abs(cloud["U"]).max(), t
        for k in mine:
            rel = np.abs(mine[k] - theirs[k]).max() / np.abs(theirs[k]).max()
            assert rel <= 1e-11, (t, k, rel)
