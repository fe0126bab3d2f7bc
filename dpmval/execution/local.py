"""Run independent cases concurrently on this machine, never using more cores than it has.

A sweep of serial collision cases finishes ~N times faster on N cores; a 2-rank bed case
takes two slots. Jobs start in order as soon as their rank count fits the free cores
(a job wider than the machine runs alone, oversubscribed, rather than never).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, cast

from dpmval import ast_guard
from dpmval.cache import ResultCache
from dpmval.errors import HarnessError
from dpmval.execution.case import execute
from dpmval.execution.jobs import CaseJob, Executor
from dpmval.foam.env import usable_cores
from dpmval.scenes import get_scene

ast_guard.install()  # this module runs cases in threads, and they parse (see ast_guard)

log = logging.getLogger(__name__)


class LocalExecutor(Executor):
    """Threads around :func:`~dpmval.execution.case.execute`; the solvers are separate
    processes."""

    name = "local"

    def __init__(self, cache: ResultCache | None = None, progress: bool = True,
                 max_cores: int | None = None):
        super().__init__(cache, progress)
        self.max_cores = max(int(usable_cores() if max_cores is None else max_cores), 1)

    def run(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any]]:
        """All results, or the first failure (no new case starts after one failed)."""
        return self._run_all(list(jobs), None)

    def run_streaming(self, jobs: Sequence[CaseJob],
                      on_result: Callable[[int, dict[str, Any]], None]
                      ) -> list[dict[str, Any]]:
        """:meth:`run`, calling ``on_result(index, result)`` in the job's worker thread
        as soon as it is done (an exception there fails that job)."""
        return self._run_all(list(jobs), on_result)

    def _run_all(self, jobs: list[CaseJob],
                 on_result: Callable[[int, dict[str, Any]], None] | None
                 ) -> list[dict[str, Any]]:
        outcomes = self._run(jobs, stop_on_error=True, on_result=on_result)
        errors = [(j, o) for j, o in zip(jobs, outcomes, strict=True)
                  if isinstance(o, BaseException)]
        if errors:
            job, exc = errors[0]
            if len(errors) == 1 and len(jobs) == 1:
                raise exc
            others = "" if len(errors) == 1 else f" (and {len(errors) - 1} more failed)"
            raise HarnessError(f"case '{job.label}' failed{others}: {exc}") from exc
        return [o for o in outcomes if isinstance(o, dict)]  # no errors: every one

    def run_each(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any] | BaseException]:
        # without stop_on_error every job starts, so none is left None
        return cast("list[dict[str, Any] | BaseException]",
                    self._run(list(jobs), stop_on_error=False))

    def _run(self, jobs: list[CaseJob], stop_on_error: bool,
             on_result: Callable[[int, dict[str, Any]], None] | None = None
             ) -> list[dict[str, Any] | BaseException | None]:
        """Start jobs in order as their ranks fit the free cores; None: never started."""
        self.check_jobs(jobs)
        outcomes: list[dict[str, Any] | BaseException | None] = [None] * len(jobs)
        failed = [False]
        free = [self.max_cores]
        cond = threading.Condition()
        alone = len(jobs) == 1 or self.max_cores <= min((j.np for j in jobs), default=1)

        def work(i: int, job: CaseJob, width: int) -> None:
            try:
                t0 = time.monotonic()
                result = execute(get_scene(job.scene), job.params, job.case_dir,
                                 np=job.np, force=job.force, cache=self.cache,
                                 timeout=job.timeout, backend=job.backend,
                                 progress=self.progress and alone)
                if on_result is not None:
                    on_result(i, result)
                outcomes[i] = result
                if not alone:
                    state = "cached" if result.get("cached") else "done"
                    log.info("%s: %s in %.1f s", job.label, state, time.monotonic() - t0)
            except BaseException as exc:  # noqa: B036 - handed to the caller's thread
                outcomes[i] = exc
                if not alone:
                    log.info("%s: failed: %s", job.label, str(exc).splitlines()[0]
                             if str(exc) else type(exc).__name__)
                failed[0] = True
            finally:
                with cond:
                    free[0] += width
                    cond.notify_all()

        threads = []
        try:
            for i, job in enumerate(jobs):
                width = min(max(job.np, 1), self.max_cores)

                def fits(w: int = width) -> bool:
                    return free[0] >= w or (stop_on_error and failed[0])

                with cond:
                    cond.wait_for(fits)
                    if stop_on_error and failed[0]:
                        break
                    free[0] -= width
                t = threading.Thread(target=work, args=(i, job, width), daemon=True,
                                     name=f"dpmval-{job.label}")
                t.start()
                threads.append(t)
        finally:
            for t in threads:
                t.join()
        return outcomes
