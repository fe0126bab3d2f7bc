"""Run independent cases concurrently on this machine, never using more cores than it has.

A sweep of serial collision cases finishes ~N times faster on N cores; a 2-rank bed case
takes two slots. Jobs start in order as soon as their rank count fits the free cores
(a job wider than the machine runs alone, oversubscribed, rather than never).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from typing import Any

from dpmval.cache import ResultCache
from dpmval.errors import HarnessError
from dpmval.executors.base import CaseJob, Executor

log = logging.getLogger(__name__)


class LocalExecutor(Executor):
    """Threads around :func:`dpmval.execute.execute`; the solvers are separate processes."""

    name = "local"

    def __init__(self, cache: ResultCache | None = None, progress: bool = True,
                 max_cores: int | None = None):
        super().__init__(cache, progress)
        if max_cores is None:
            from dpmval.foam.env import usable_cores

            max_cores = usable_cores()
        self.max_cores = max(int(max_cores), 1)

    def run(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any]]:
        from dpmval.execute import execute
        from dpmval.scenes import get_scene

        jobs = list(jobs)
        self.check_jobs(jobs)
        results: list[dict[str, Any] | None] = [None] * len(jobs)
        errors: list[tuple[CaseJob, BaseException]] = []
        free = [self.max_cores]
        cond = threading.Condition()
        alone = len(jobs) == 1 or self.max_cores <= min((j.np for j in jobs), default=1)

        def work(i: int, job: CaseJob, width: int) -> None:
            try:
                t0 = time.monotonic()
                results[i] = execute(get_scene(job.scene), job.params, job.case_dir,
                                     np=job.np, force=job.force, cache=self.cache,
                                     timeout=job.timeout, backend=job.backend,
                                     progress=self.progress and alone)
                if not alone:
                    state = "cached" if results[i].get("cached") else "done"
                    log.info("%s: %s in %.1f s", job.label, state, time.monotonic() - t0)
            except BaseException as exc:  # noqa: B036 - re-raised in the caller's thread
                errors.append((job, exc))
            finally:
                with cond:
                    free[0] += width
                    cond.notify_all()

        threads = []
        try:
            for i, job in enumerate(jobs):
                width = min(max(job.np, 1), self.max_cores)
                with cond:
                    cond.wait_for(lambda w=width: free[0] >= w or bool(errors))
                    if errors:
                        break
                    free[0] -= width
                t = threading.Thread(target=work, args=(i, job, width), daemon=True,
                                     name=f"dpmval-{job.label}")
                t.start()
                threads.append(t)
        finally:
            for t in threads:
                t.join()
        if errors:
            job, exc = errors[0]
            if len(errors) == 1 and len(jobs) == 1:
                raise exc
            others = "" if len(errors) == 1 else f" (and {len(errors) - 1} more failed)"
            raise HarnessError(f"case '{job.label}' failed{others}: {exc}") from exc
        return [r for r in results if r is not None]
