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

Two starts, both timed in one run: from rest (the dense packing; DPMFoam's cheapest
steps, ~2 sub-cycles) and from the bubbling bed (the shipped 2.0 Umf reference state,
``dpmval/reference_runs/bed-u2umf``, restored exactly for DPMFoam and continued on refdem
from the same written time: :func:`dpmval.execution.refdem_bed.build_at`). The bubbling
ratio is the headline: the reference runs spend their hours there, and their wall per
simulated second (docs/bed.md) is that of the bubbling step.

And the machine's throughput: refdem's long runs are several beds (three velocities), and
two beds on one thread each advance faster together than one bed on both threads (the
threads do not use two cores fully; DPMFoam's two 1-rank runs gave it only 1.05x, docs/
bed.md). So from the bubbling state two refdem processes of one thread each also run the
same steps side by side, started together after their warm-up; ``throughput_ratio`` is
DPMFoam's wall per step against the machine's wall per bed-step of the pair.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.execution.refdem_bed import build, build_at
from dpmval.foam.logs import read_solver_log
from dpmval.foam.runner import run_app, run_solver
from dpmval.refdem.cfd.system import CfdDem
from dpmval.scenes.bed.restore import refresh_case, restore_state
from dpmval.scenes.bed.scene import BedScene
from dpmval.scenes.bed.state import REFERENCE_BED, changed_settings, reference_root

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


def bubbling_case(steps: int, work: Path) -> tuple[Path, dict[str, Any], float]:
    """The shipped 2.0 Umf reference state restored into ``work`` for ``WARMUP + steps +
    1`` more steps at its own settings (the reference settings), its start time's gas
    reconstructed for refdem."""
    src = reference_root() / REFERENCE_BED
    state = json.loads((src / "state.json").read_text(encoding="utf-8"))
    t0 = float(state["restart_time_s"])
    scene = BedScene()
    dt = state["parameters"]["dt"]
    params = scene.resolve({**state["parameters"], **REFERENCE,
                            "end_time": round(t0 + (WARMUP + steps + 1) * dt, 9),
                            "write_interval": 1.0, "pressure_probes": False,
                            "field_average": False, "particle_store_interval": 0.0},
                           profile="paper")
    shutil.rmtree(work, ignore_errors=True)  # timings must be this run's
    if work.exists():
        raise RuntimeError(f"{work}: could not clear the previous bench case")
    restore_state(src, work, scene, params, allow=set(changed_settings(state["parameters"],
                                                                       params)))
    refresh_case(scene, params, work)
    run_app(work, "reconstructPar", ["-time", f"{t0:g}", "-noLagrangian"], progress=False)
    return work, params, t0


def time_dpmfoam(case: Path, params: dict[str, Any], steps: int,
                 restored: bool = False) -> dict[str, float]:
    """DPMFoam's wall and (master rank's) CPU seconds over the timed steps."""
    if not restored:
        run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", np=params["np"], progress=False, resume=restored)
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


def time_refdem(system: CfdDem, steps: int) -> dict[str, float]:
    """refdem's wall and CPU seconds over the same steps of the same case."""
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


def _pair_worker(case: str, params: dict[str, Any], t0: float, steps: int,
                 barrier: Any, out: Any) -> None:
    """One of :func:`time_refdem_pair`'s processes: the bubbling bed on one thread."""
    system = build_at(case, params, t0)
    system.threads = 1
    for _ in range(WARMUP):
        system.step()
    barrier.wait()
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        system.step()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    out.put({"wall_s": wall, "cpu_s": cpu, "state_sha256": state_digest(system)})


def state_digest(system: CfdDem) -> str:
    """SHA-256 of a system's whole state (:meth:`CfdDem.arrays`, by name): the pair's two
    processes must have stepped the same bed as this one."""
    h = hashlib.sha256()
    for name, arr in sorted(system.arrays().items()):
        h.update(name.encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def time_refdem_pair(case: Path, params: dict[str, Any], t0: float,
                     steps: int) -> dict[str, Any]:
    """Two 1-thread refdem processes on the same bubbling steps at once (module
    docstring). Spawned, not forked: a process that has run OpenMP's threads must not fork
    one that runs them again."""
    ctx = multiprocessing.get_context("spawn")
    barrier, out = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_pair_worker, args=(str(case), params, t0, steps, barrier,
                                                    out)) for _ in range(2)]
    for proc in procs:
        proc.start()
    got = [out.get() for _ in procs]
    for proc in procs:
        proc.join()
    walls = [g["wall_s"] / steps for g in got]
    return {"wall_per_step_s_each": walls,
            "cpu_per_step_s_each": [g["cpu_s"] / steps for g in got],
            "state_sha256_each": [g["state_sha256"] for g in got],
            "machine_wall_per_bed_step_s": max(walls) / 2}


def rates(foam: dict[str, float], ref: dict[str, float], steps: int, dt: float,
          np_ranks: int) -> dict[str, Any]:
    """Both codes' cost per step and per simulated second, and their ratios."""
    simulated = steps * dt
    return {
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


def bench_refdem_bed(out_dir: Path, *, steps: int = 100, np_ranks: int = 2) -> dict[str, Any]:
    """Both codes from rest and from the bubbling state; writes and returns the rates and
    their ratios (``speedup_wall``: the bubbling bed's)."""
    out_dir = Path(out_dir)
    params = bench_case(steps, np_ranks)
    case = out_dir / "refdem-bed" / "case"
    BedScene().render(params, case)
    foam = time_dpmfoam(case, params, steps)
    rest = rates(foam, time_refdem(build(case, params), steps), steps, params["dt"], np_ranks)
    bub_case, bub_params, t0 = bubbling_case(steps, out_dir / "refdem-bed" / "bubbling")
    system = build_at(bub_case, bub_params, t0)   # before DPMFoam writes on from t0
    ref = time_refdem(system, steps)
    del system
    pair = time_refdem_pair(bub_case, bub_params, t0, steps)
    foam = time_dpmfoam(bub_case, bub_params, steps, restored=True)
    bubbling = rates(foam, ref, steps, bub_params["dt"], bub_params["np"])
    bubbling["two_beds_one_thread_each"] = pair
    bubbling["throughput_ratio"] = (bubbling["dpmfoam_wall_per_step_s"]
                                    / pair["machine_wall_per_bed_step_s"])
    out = {
        "case": "paper bed, 2.0 Umf, E 1e7 (pair and wall), CRS 6, dt 5e-5 s",
        "from_rest": rest,
        "bubbling": {"start_s": t0, "state": REFERENCE_BED, **bubbling},
        "speedup_wall": bubbling["speedup_wall"],
        "speedup_cpu": bubbling["speedup_cpu"],
        "throughput_ratio": bubbling["throughput_ratio"],
    }
    (out_dir / "refdem-bed.json").write_text(json.dumps(out, indent=2) + "\n",
                                             encoding="utf-8")
    return out
