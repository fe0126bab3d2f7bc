"""The reference CFD-DEM's speed on the paper's bed against DPMFoam's (``dpmval bench
refdem-bed``): wall time per simulated second at the reference settings, both codes on
the same case in the same run.

The case is the reference run's (docs/bed.md): the paper's bed (24 750 particles, 2 x 30
x 90 cells) at 2.0 Umf with E = 1e7 for pairs and walls, collisionResolutionSteps 6 and
the gas step 5e-5 s, from the dense packing at rest. DPMFoam runs it on ``np`` ranks
(the reference run's 2), refdem on this process: the cloud on numba's threads (as many
as the cores the process may use, :func:`dpmval.refdem.cfd.parcloud.default_threads`),
the gas's pressure factorisation on a worker thread beside its momentum predictor. Both
are timed over the same steps after a warm-up (DPMFoam: its injection and first lists;
refdem: numba's compilation, read from the cache when it exists), DPMFoam from its log's
ClockTime and ExecutionTime, refdem by its own clocks. The machine may be shared: the
two runs go one after the other, so the ratio is of one run, the absolute figures are
this machine's at that hour.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.execution.refdem_bed import build
from dpmval.foam.logs import read_solver_log
from dpmval.foam.runner import run_app, run_solver
from dpmval.scenes.bed.scene import BedScene

#: the reference run's dynamics (dpmval/reference_runs/bed-u2umf, docs/bed.md)
REFERENCE = {"youngs_modulus": 1e7, "wall_youngs_modulus": 1e7,
             "collision_resolution_steps": 6, "dt": 5e-5, "u_over_umf": 2.0}
WARMUP = 5


def bench_case(steps: int, np_ranks: int) -> dict[str, Any]:
    """The bed's parameters for ``WARMUP + steps + 1`` steps at the reference settings."""
    total = WARMUP + steps + 1
    dt = REFERENCE["dt"]
    return BedScene().resolve({**REFERENCE, "end_time": total * dt,
                               "write_interval": total * dt, "pressure_probes": False,
                               "field_average": False, "np": np_ranks})


def time_dpmfoam(case: Path, params: dict[str, Any], steps: int) -> dict[str, float]:
    """DPMFoam's wall and (master rank's) CPU seconds over the timed steps."""
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", np=params["np"], progress=False)
    df = read_solver_log(case / "log.DPMFoam")
    if len(df) < WARMUP + steps:
        raise RuntimeError(f"{case}: {len(df)} steps in the log, {WARMUP + steps} expected")
    clock = df["clock_s"].to_numpy(float)
    cpu = df["execution_s"].to_numpy(float)
    sub = (df["subcycles"].fillna(1.0).to_numpy(float)[WARMUP:WARMUP + steps]
           if "subcycles" in df else np.ones(steps))
    return {"wall_s": float(clock[WARMUP + steps - 1] - clock[WARMUP - 1]),
            "cpu_s_master": float(cpu[WARMUP + steps - 1] - cpu[WARMUP - 1]),
            "mean_subcycles": float(sub.mean())}


def time_refdem(case: Path, params: dict[str, Any], steps: int) -> dict[str, float]:
    """refdem's wall and CPU seconds over the same steps of the same rendered case."""
    system = build(case, params)
    for _ in range(WARMUP):
        system.step()
    nsub = []
    before = dict(system.timing)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        system.step()
        nsub.append(system.last_nsub)
    return {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "mean_subcycles": float(np.mean(nsub)), "threads": system.threads,
            **{k: system.timing[k] - before[k] for k in before}}


def bench_refdem_bed(out_dir: Path, *, steps: int = 100, np_ranks: int = 2) -> dict[str, Any]:
    """Both codes on the reference case; writes and returns the rates and their ratio."""
    params = bench_case(steps, np_ranks)
    dt = params["dt"]
    case = Path(out_dir) / "refdem-bed" / "case"
    BedScene().render(params, case)
    foam = time_dpmfoam(case, params, steps)
    ref = time_refdem(case, params, steps)
    simulated = steps * dt
    out = {
        "case": "paper bed, 2.0 Umf, E 1e7 (pair and wall), CRS 6, dt 5e-5 s, from rest",
        "steps_timed": steps, "simulated_s": simulated, "dpmfoam_ranks": np_ranks,
        "dpmfoam_wall_per_simulated_s": foam["wall_s"] / simulated,
        "dpmfoam_wall_per_step_s": foam["wall_s"] / steps,
        "dpmfoam_cpu_per_step_s_master_rank": foam["cpu_s_master"] / steps,
        "dpmfoam_mean_subcycles": foam["mean_subcycles"],
        "refdem_wall_per_simulated_s": ref["wall_s"] / simulated,
        "refdem_wall_per_step_s": ref["wall_s"] / steps,
        "refdem_cpu_per_step_s": ref["cpu_s"] / steps,
        "refdem_mean_subcycles": ref["mean_subcycles"],
        "refdem_threads": ref["threads"],
        "refdem_cloud_share": ref["cloud_s"] / ref["wall_s"],
        "refdem_gas_share": ref["gas_s"] / ref["wall_s"],
        "speedup_wall": foam["wall_s"] / ref["wall_s"],
        "speedup_cpu": foam["cpu_s_master"] * np_ranks / ref["cpu_s"],
    }
    (Path(out_dir) / "refdem-bed.json").write_text(json.dumps(out, indent=2) + "\n",
                                                   encoding="utf-8")
    return out
