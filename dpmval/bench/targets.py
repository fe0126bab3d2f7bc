"""Every benchmark ``dpmval bench TARGET`` runs, and what each one takes.

A benchmark of this machine itself (the readers, the local collision suite) takes no
executor: with ``--executor slurm`` it still runs here, and says so. The cluster-capable
ones send their cases through the executor; bed-levers and bed-state-levers take a subset
of their levers.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpmval.bench.bed_cost import bench_bed_cost
from dpmval.bench.bed_levers import bench_bed_levers, select_settings
from dpmval.bench.bed_profile import bench_bed_profile
from dpmval.bench.bed_state_levers import bench_bed_state_levers
from dpmval.bench.bed_state_levers import select as select_state_settings
from dpmval.bench.collision_grid import bench_collision_grid
from dpmval.bench.collisions import bench_collisions
from dpmval.bench.frequency import bench_frequency
from dpmval.bench.overhead import bench_overhead
from dpmval.bench.readers import bench_readers
from dpmval.bench.refdem_bed import bench_refdem_bed
from dpmval.errors import ParameterError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Target:
    run: Callable[..., dict[str, Any]]   # run(out_dir, **kw) -> the summary
    executor: bool = False               # takes ``executor`` (its cases may run remotely)
    levers: Callable[[Sequence[str]], Any] | None = None  # checks a subset of its settings
    cases: bool = False                  # reads given bed cases (--case); not part of ``all``
    repeat: bool = False                 # takes ``repeat`` (timed pairs per row)


BENCHES: dict[str, Target] = {
    "readers": Target(bench_readers),
    # issue 27's rows 1-3: start-up, one collision, the suite against their raw floors
    "overhead": Target(bench_overhead, repeat=True),
    "collisions": Target(bench_collisions),
    "collision-grid": Target(bench_collision_grid, executor=True),
    "bed-levers": Target(bench_bed_levers, executor=True, levers=select_settings),
    # the same levers continuing the reference run's bubbling state (here, 2 ranks)
    "bed-state-levers": Target(bench_bed_state_levers, levers=select_state_settings),
    # the cost model fitted to running or finished bed cases (their logs and occupancy)
    "bed-cost": Target(bench_bed_cost, cases=True),
    # perf samples of a running bed's solver, grouped by what the functions do
    "bed-profile": Target(bench_bed_profile, cases=True),
    # the expansion-frequency estimators on synthetic bubbling (no solver; ~80 CPU s)
    "frequency": Target(bench_frequency),
    # the reference CFD-DEM against DPMFoam on the reference run's case, wall per sim. s
    "refdem-bed": Target(bench_refdem_bed),
}


def check_levers(targets: Sequence[str], levers: Sequence[str]) -> None:
    """Refuse a lever name none of ``targets`` knows, before anything runs."""
    takers = [f for f in (BENCHES[t].levers for t in targets) if f is not None]
    if not takers:
        raise ParameterError("levers", ",".join(levers), "bed-levers or bed-state-levers")
    for select in takers:
        select(levers)


def select_targets(names: Sequence[str]) -> list[str]:
    """``names`` checked (``all``: every benchmark), in the order given."""
    targets = ([t for t, spec in BENCHES.items() if not spec.cases]
               if list(names) == ["all"] else list(names))
    for target in targets:
        if target not in BENCHES:
            raise ParameterError("target", target, "one of " + ", ".join(BENCHES) + ", all")
    return targets


def run_bench(target: str, out_dir: Path, *, executor: Any = None,
              levers: Sequence[str] | None = None,
              cases: Sequence[Path] | None = None, repeat: int | None = None
              ) -> dict[str, Any]:
    """Run one benchmark into ``out_dir`` and write its summary to ``<target>.json``."""
    spec = BENCHES[target]
    kw: dict[str, Any] = {}
    if spec.executor:
        kw["executor"] = executor
    elif executor is not None and executor.name != "local":
        log.warning("bench %s measures this machine: it runs here", target)
    if levers and spec.levers:
        kw["levers"] = levers
    if spec.cases:
        if not cases:
            raise ParameterError("--case", "", f"bench {target}: one or more bed case folders")
        kw["cases"] = list(cases)
    if repeat is not None and spec.repeat:
        kw["repeat"] = repeat
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = spec.run(out_dir, **kw)
    (out_dir / f"{target}.json").write_text(json.dumps(result, indent=2, default=str),
                                            encoding="utf-8")
    return result
