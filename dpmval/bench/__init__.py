"""Benchmarks (each target: :mod:`.targets`): measured figures and ratios, never timed
assertions; the helpers every one of them times its cases with."""

from __future__ import annotations

import os
import resource
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpmval.execution.local import LocalExecutor
from dpmval.foam.logs import read_solver_log


@dataclass
class Timed:
    """A benchmark case's outcome and its cost as measured here around the run; on a
    cluster the times are None and the node's figures (the result's ``wall_s``, the
    solver log's CPU: :func:`node_cpu_s`) stand in."""

    outcome: Any                   # the result dict, or the exception the case raised
    wall_s: float | None = None
    cpu_children_s: float | None = None   # solvers: children's rusage
    cpu_self_s: float | None = None       # in-process backends (refdem): process time
    load_avg: float | None = None         # this machine's load just before the run


def cpu_children_s() -> float:
    """CPU seconds of this process's finished children (the solvers it ran)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def iter_timed(jobs: Sequence[Any], executor: Any = None, cache: Any = None,
               here: Callable[[Any], bool] = lambda job: False) -> Iterator[Timed]:
    """Each job's :class:`Timed`, in order. Here: one case at a time, so the timings do
    not compete (whatever ``--max-cores`` says); on a cluster (``executor`` not local)
    all at once as one array, except the jobs ``here`` keeps on this machine (refdem's
    milliseconds would be a fresh process's JIT compilation on a node)."""
    jobs = list(jobs)
    remote = executor is not None and executor.name != "local"
    far = [i for i, job in enumerate(jobs) if remote and not here(job)]
    done: dict[int, Timed] = {}
    if far:
        outcomes = executor.using(cache).run_each([jobs[i] for i in far])
        done = {i: Timed(o) for i, o in zip(far, outcomes, strict=True)}
    serial = LocalExecutor(cache=cache, progress=False, max_cores=1)
    for i, job in enumerate(jobs):
        if i in done:
            yield done[i]
            continue
        load = os.getloadavg()[0]
        w0, c0, p0 = time.monotonic(), cpu_children_s(), time.process_time()
        [outcome] = serial.run_each([job])
        yield Timed(outcome, time.monotonic() - w0, cpu_children_s() - c0,
                    time.process_time() - p0, load)


def node_cpu_s(case_dir: Path, np: int = 1) -> float | None:
    """Solver CPU seconds from a case's log (rank 0's ExecutionTime, times the ranks):
    the cost of a run measured on whichever node ran it."""
    path = Path(case_dir) / "log.DPMFoam"
    if not path.is_file():
        return None
    df = read_solver_log(path)
    if "execution_s" not in df or not df["execution_s"].notna().any():
        return None
    return float(df["execution_s"].dropna().iloc[-1]) * max(int(np), 1)
