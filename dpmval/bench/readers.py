"""Time the bulk readers on a 24 750-particle binary snapshot of the Goldschmidt bed."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from dpmval.foam.readers import cloud_times, read_cloud
from dpmval.foam.runner import run_app, run_solver
from dpmval.scenes import get_scene


def make_snapshot(work: Path) -> Path:
    """Run the paper's bed for two steps (binary output) and return the written time folder."""
    case = work / "bed-snapshot"
    times = cloud_times(case) if case.is_dir() else []
    if times:
        return case / f"{times[-1]:g}"
    scene = get_scene("bed")
    params = scene.resolve({"end_time": 4e-5, "write_interval": 4e-5, "np": 1})
    scene.render(params, case)
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", progress=False)
    return case / f"{cloud_times(case)[-1]:g}"


def bench_readers(out_dir: Path, repeats: int = 20) -> dict[str, Any]:
    snap = make_snapshot(Path(out_dir))
    fields = ("U", "d", "angularMomentum")
    read_cloud(snap, fields=fields)  # warm the page cache, as a reduction loop would be
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cloud = read_cloud(snap, fields=fields)
        samples.append(time.perf_counter() - t0)
    n = len(cloud["xyz"])
    return {
        "benchmark": "readers",
        "snapshot": str(snap),
        "n_particles": n,
        "fields": "positions+" + "+".join(fields),
        "median_ms": 1e3 * statistics.median(samples),
        "min_ms": 1e3 * min(samples),
        "target_ms": 20.0,
        "ratio_to_target": statistics.median(samples) * 1e3 / 20.0,
    }
