"""Cold and warm wall time of the 37-case collision suite (``dpmval bench collisions``).

Cold: an empty result cache and a fresh output folder, so every case renders and runs
DPMFoam. Warm: the same call again; every case must be a cache hit and the outputs are
not redrawn. Also reports the disk a case leaves behind and the solver wall time per case.
Goal on 2 cores: cold <= 20 s, warm <= 1 s. The machine's load average is recorded
because other work on the same cores slows the cold run, and so is the CPU time (load
independent: divide by the cores for an idle machine's cold wall time).
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import time
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.execution.local import LocalExecutor
from dpmval.foam.env import usable_cores
from dpmval.scenes.collision.paper_cases import parse_case_list
from dpmval.suites.collisions import run_collisions


def _du(path: Path) -> int:
    """Bytes allocated on disk under ``path`` (blocks, as ``du`` counts them)."""
    total = 0
    for p in path.rglob("*"):
        try:
            total += p.lstat().st_blocks * 512
        except OSError:
            pass
    return total


def _cpu_s() -> float:
    """CPU seconds used so far by this process and its finished children (DPMFoam)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench_collisions(out_dir: Path | str, cases: str = "1-37",
                     jobs: int | None = None) -> dict[str, Any]:
    """Run the suite cold, then warm; returns timings, disk use and per-case walls."""
    out_dir = Path(out_dir) / "collisions-bench"
    shutil.rmtree(out_dir, ignore_errors=True)
    cache = ResultCache(out_dir / "cache")
    numbers = parse_case_list(cases)
    jobs = jobs or usable_cores()
    executor = LocalExecutor(cache=cache, progress=False, max_cores=jobs)
    load_before = os.getloadavg()[0]
    c0, t0 = _cpu_s(), time.monotonic()
    cold = run_collisions(numbers, out_dir, executor=executor, cache=cache)
    cold_s, cold_cpu = time.monotonic() - t0, _cpu_s() - c0
    # disk as the cold run left it (a warm rerun re-renders the case folders)
    disk = [_du(d) for d in sorted((out_dir / "cases").iterdir())]
    c1, t1 = _cpu_s(), time.monotonic()
    warm = run_collisions(numbers, out_dir, executor=executor, cache=cache)
    warm_s, warm_cpu = time.monotonic() - t1, _cpu_s() - c1
    walls = [r["wall_s"] for r in cold]
    errors = [abs(r["impulse_error_pct"]) for r in cold if r["case"] not in (8, 9, 10)]
    return {
        "cases": len(numbers), "jobs": jobs, "usable_cores": usable_cores(),
        "load_average_before": load_before, "load_average_after": os.getloadavg()[0],
        "cold_s": round(cold_s, 3), "warm_s": round(warm_s, 3),
        # CPU seconds do not depend on what else runs on the machine: cold_cpu_s / cores
        # is the wall time an idle machine needs (the suite parallelises over cases)
        "cold_cpu_s": round(cold_cpu, 3), "warm_cpu_s": round(warm_cpu, 3),
        "goal_cold_s": 20.0, "goal_warm_s": 1.0,
        "warm_all_cached": all(r.get("cached") for r in warm),
        "solver_wall_s_sum": round(sum(walls), 3),
        "solver_wall_s_median": round(statistics.median(walls), 3),
        "solver_wall_s_max": round(max(walls), 3),
        "slowest_case": max(cold, key=lambda r: r["wall_s"])["case"],
        "disk_per_case_bytes_median": int(statistics.median(disk)),
        "disk_per_case_bytes_max": max(disk),
        "disk_cases_total_bytes": sum(disk),
        "disk_cache_bytes": _du(out_dir / "cache"),
        "checks_passed": sum(r["checks_passed"] for r in cold),
        "max_abs_impulse_error_pct_excl_8_10": round(max(errors), 3) if errors else None,
        "out_dir": str(out_dir),
    }
