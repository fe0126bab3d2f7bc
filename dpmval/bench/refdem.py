"""The reference DEM's cost (``dpmval refdem bench``), against DPMFoam's in the same run.

:func:`time_paper_cases`: the best wall time of the 37 paper collisions on refdem.

:func:`bench_bed`: the collision throughput on a settled Goldschmidt bed at rest under
gravity, on both codes, from the same positions, in the same run. The unit is one
particle through one move-collide sub-cycle (a particle-substep) per CPU second (the
machine is shared: wall time over-counts). Both codes sub-cycle by OpenFOAM's rule, so
the same bed gives them the same sub-cycles per step (both means are printed).

- refdem: the step loop of a :class:`~dpmval.refdem.integrate.DemSystem` with the
  tutorial's contact coefficients (:data:`dpmval.refdem.pour.TUTORIAL`), after two
  warm-up steps (numba's compilation, the first neighbour list).
- DPMFoam: what its collisions cost. The same particles run twice as the bed scene
  (one rank, gas at rest and uncoupled, no drag, the same coefficients), with pair and
  wall collisions on and off; the CPU seconds of the same steps (the solver log's
  ExecutionTime, the first two and the last step - injection, the write - left out)
  differ by the collision work, divided by the collision run's particle-substeps.

The walls are DPMFoam's: its bed has wall contact on the floor, the top and the two side
walls; front and back are symmetry planes, so refdem runs without those two planes too.
What the ratio compares is one particle's contact work per sub-cycle, measured on both
codes here and now (there is no stored figure for either).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.execution.refdem import paper_cases, run_collision
from dpmval.foam.logs import read_solver_log
from dpmval.foam.runner import run_app, run_solver
from dpmval.refdem.integrate import DemSystem
from dpmval.refdem.packing import box_planes, settle_packing
from dpmval.refdem.pour import RHO, TUTORIAL, D, tutorial_material
from dpmval.scenes.bed.scene import OverlapBedScene
from dpmval.suites.packing import GOLDSCHMIDT

DT = 2e-5  # the paper's fluid step [s]
WARMUP_STEPS = 2  # left out of both codes' timings (compilation / injection, first lists)


def time_paper_cases(repeat: int = 3) -> float:
    """Best wall time of all 37 paper cases on refdem (JIT warmed first)."""
    cases = paper_cases()
    run_collision(cases[1]["params"])
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for c in cases.values():
            run_collision(c["params"])
        best = min(best, time.perf_counter() - t0)
    return best


def goldschmidt_packing(path: Path | None = None) -> np.ndarray:
    """The bed's centres: from ``path`` (a ``refdem pack`` .npy), else settled now with
    refdem's defaults (about a minute)."""
    if path is not None:
        return np.load(path)
    g = GOLDSCHMIDT
    return settle_packing(g["n"], D, RHO, g["box_min"], g["box_max"])


def dpmfoam_walls() -> np.ndarray:
    """The bed box's planes less front and back (x): DPMFoam's ``frontAndBack`` are
    symmetry patches, which its wall model does not see."""
    planes = box_planes(GOLDSCHMIDT["box_min"], GOLDSCHMIDT["box_max"])
    return planes[np.abs(planes[:, 0]) == 0.0]


def refdem_throughput(x: np.ndarray, steps: int = 20, dt: float = DT) -> dict[str, float]:
    """refdem's particle-substeps per CPU second on the bed at rest under gravity."""
    n = len(x)
    sysm = DemSystem(x=x, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), d=np.full(n, D),
                     rho=np.full(n, RHO), material=tutorial_material(),
                     planes=dpmfoam_walls(), gravity=(0.0, 0.0, -9.81))
    sysm.step(dt, WARMUP_STEPS)  # JIT + first list build
    s0 = sysm.substeps
    t0 = time.perf_counter()
    c0 = time.process_time()  # CPU time: the machine is shared, wall time over-counts
    _, nsub = sysm.step(dt, steps)
    sec = time.perf_counter() - t0
    cpu = time.process_time() - c0
    substeps = sysm.substeps - s0
    return {"particles": n, "substeps": substeps, "seconds": sec, "cpu_seconds": cpu,
            "mean_subcycles": float(nsub.mean()),
            "particle_substeps_per_s": n * substeps / cpu,
            "particle_substeps_per_wall_s": n * substeps / sec}


def _dpmfoam_steps(x: np.ndarray, case: Path, steps: int, dt: float,
                   collisions: bool) -> dict[str, float]:
    """One DPMFoam run of the bed from ``x``: CPU seconds, sub-cycles and parcels of the
    ``steps`` steps after the warm-up (the last step, which writes, left out)."""
    case.parent.mkdir(parents=True, exist_ok=True)
    positions = case.parent / "positions.txt"
    np.savetxt(positions, x, fmt="%.12e")
    t = TUTORIAL
    total = WARMUP_STEPS + steps + 1
    scene = OverlapBedScene()  # a settled refdem bed touches the walls: no overlap refusal
    params = scene.resolve({
        "n_particles": len(x), "particle_diameter": D, "particle_density": RHO,
        "youngs_modulus": t["youngs_modulus"], "poisson_ratio": t["poisson_ratio"],
        "alpha": t["pair_alpha"], "friction": t["mu"],
        "wall_youngs_modulus": t["wall_youngs_modulus"],
        "wall_poisson_ratio": t["wall_poisson_ratio"], "wall_alpha": t["wall_alpha"],
        "wall_friction": t["wall_mu"],
        "collision_resolution_steps": t["collision_resolution_steps"],
        "packing": "file", "positions_file": str(positions), "inlet_velocity": 0.0,
        "coupled": False, "drag": False, "collisions": collisions, "dt": dt,
        "end_time": total * dt, "write_interval": total * dt, "pressure_probes": False,
        "field_average": False, "np": 1})
    scene.render(params, case)
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", progress=False)
    df = read_solver_log(case / "log.DPMFoam")
    if len(df) < WARMUP_STEPS + steps + 1:
        raise RuntimeError(f"{case}: {len(df)} steps in the log, {total} expected")
    rows = df.iloc[WARMUP_STEPS:WARMUP_STEPS + steps]
    cpu = df["execution_s"].to_numpy(float)
    sub = (rows["subcycles"].fillna(1.0).to_numpy(float) if "subcycles" in rows
           else np.ones(len(rows)))  # DPMFoam prints "N move-collide subCycles" for N > 1
    return {"cpu_seconds": float(cpu[WARMUP_STEPS + steps - 1] - cpu[WARMUP_STEPS - 1]),
            "substeps": float(sub.sum()), "mean_subcycles": float(sub.mean()),
            "parcels": float(rows["n_parcels"].mean())}


def dpmfoam_throughput(x: np.ndarray, steps: int = 20, dt: float = DT,
                       work: Path | None = None) -> dict[str, float]:
    """DPMFoam's collision cost on the bed at rest: particle-substeps per CPU second of
    what switching collisions on adds (``work``: where the two cases go; default a
    temporary folder)."""
    with tempfile.TemporaryDirectory(prefix="dpmval-refdem-bench-") as tmp:
        root = Path(work or tmp)
        on = _dpmfoam_steps(x, root / "collisions-on" / "case", steps, dt, True)
        off = _dpmfoam_steps(x, root / "collisions-off" / "case", steps, dt, False)
    collide = on["cpu_seconds"] - off["cpu_seconds"]
    work_units = on["parcels"] * on["substeps"]
    return {"particles": on["parcels"], "substeps": on["substeps"],
            "mean_subcycles": on["mean_subcycles"], "cpu_seconds": on["cpu_seconds"],
            "cpu_seconds_without_collisions": off["cpu_seconds"],
            "collision_cpu_seconds": collide,
            "particle_substeps_per_s": work_units / collide if collide > 0 else float("nan"),
            "particle_substeps_per_s_whole_step": work_units / on["cpu_seconds"]}


def bench_bed(x: np.ndarray, steps: int = 20, dt: float = DT,
              work: Path | None = None) -> dict[str, Any]:
    """Both codes' collision throughput on the same bed, and refdem's over DPMFoam's."""
    ref = refdem_throughput(x, steps, dt)
    foam = dpmfoam_throughput(x, steps, dt, work)
    return {"refdem": ref, "dpmfoam": foam,
            "ratio_vs_dpmfoam": ref["particle_substeps_per_s"]
            / foam["particle_substeps_per_s"]}


def bed_lines(res: dict[str, Any]) -> list[str]:
    """What ``dpmval refdem bench`` prints of :func:`bench_bed`: both measured numbers and
    their ratio."""
    r, f = res["refdem"], res["dpmfoam"]
    return [
        f"bed, refdem: {r['particles']} particles, {r['substeps']} sub-cycles (mean "
        f"{r['mean_subcycles']:.1f} per {DT:g} s step) in {r['cpu_seconds']:.2f} s CPU "
        f"({r['seconds']:.2f} s wall) = {r['particle_substeps_per_s']:.3g} "
        f"particle-substeps per CPU second on one core "
        f"({r['particle_substeps_per_wall_s']:.3g} per wall second)",
        f"bed, DPMFoam (same positions, same run): {f['particles']:.0f} parcels, "
        f"{f['substeps']:.0f} sub-cycles (mean {f['mean_subcycles']:.1f} per step); "
        f"{f['cpu_seconds']:.2f} s CPU with collisions, "
        f"{f['cpu_seconds_without_collisions']:.2f} s without = "
        f"{f['particle_substeps_per_s']:.3g} particle-substeps per collision CPU second "
        f"({f['particle_substeps_per_s_whole_step']:.3g} per CPU second of the whole step)",
        f"refdem / DPMFoam collision throughput: {res['ratio_vs_dpmfoam']:.3g}x "
        f"({r['particle_substeps_per_s']:.3g} / {f['particle_substeps_per_s']:.3g}, "
        "both measured in this run)",
    ]
