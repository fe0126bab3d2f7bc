"""Case jobs and the Executor interface: run a list of jobs, get their results in order.

Commands (collisions, bed, ergun sweeps) build :class:`CaseJob` s and hand them to
whatever :func:`dpmval.execution.get_executor` returns, so the same sweep runs on this
machine or on a SLURM cluster without the command knowing which. Every executor ends in
the same :class:`~dpmval.cache.ResultCache`, keyed by :mod:`dpmval.execution.key` as a
local run is, so results are interchangeable.
"""

from __future__ import annotations

import abc
import copy
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dpmval.cache import ResultCache
from dpmval.errors import HarnessError
from dpmval.outdir import write_atomic


@dataclass
class CaseJob:
    """One case to run: a scene, its resolved parameters, where to render it, MPI ranks."""

    scene: str
    params: dict[str, Any]
    case_dir: Path
    np: int = 1
    force: bool = False
    timeout: float | None = None
    label: str = ""
    backend: str = "openfoam"
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.case_dir = Path(self.case_dir)
        if not self.label:
            self.label = self.case_dir.name

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["case_dir"] = str(Path(self.case_dir).resolve())
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> CaseJob:
        return cls(**d)


class Pending(HarnessError):
    """Results are not there yet (a ``--no-wait`` submission); ``record`` says where to look."""

    def __init__(self, record: Path, message: str = ""):
        self.record = Path(record)
        super().__init__(message or f"jobs submitted; collect later with "
                                    f"`dpmval collect {self.record}`")


class Executor(abc.ABC):
    """Runs case jobs and returns their result dicts (the same dicts ``execute()`` returns)."""

    name: str = "base"

    def __init__(self, cache: ResultCache | None = None, progress: bool = True):
        self.cache = cache or ResultCache()
        self.progress = progress

    @abc.abstractmethod
    def run(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any]]:
        """Run every job (or take its cached result); results in the order of ``jobs``.

        Raises the first failure, or :class:`Pending` when the executor was told not to
        wait.
        """

    @abc.abstractmethod
    def run_each(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any] | BaseException]:
        """Run every job; per job its result or the exception it failed with, in order.

        For sweeps that expect some cases to fail (``stress``): one failure must not
        lose the others' results. Still raises :class:`Pending` when not waiting.
        """

    def run_one(self, job: CaseJob) -> dict[str, Any]:
        return self.run([job])[0]

    def run_streaming(self, jobs: Sequence[CaseJob],
                      on_result: Callable[[int, dict[str, Any]], None]
                      ) -> list[dict[str, Any]]:
        """:meth:`run`, also handing ``on_result(index, result)`` each job's result as
        soon as it is there, so a caller can start on what needs only some of the jobs
        (the collision suite draws its figures while the cases no figure plots still
        run). Here: all at the end; :class:`~dpmval.execution.local.LocalExecutor`: as
        each job finishes, in its worker thread."""
        results = self.run(jobs)
        for i, result in enumerate(results):
            on_result(i, result)
        return results

    def using(self, cache: ResultCache | None) -> Executor:
        """This executor storing into ``cache`` (benches keep their timings private)."""
        if cache is None or cache is self.cache:
            return self
        clone = copy.copy(self)
        clone.cache = cache
        return clone

    @staticmethod
    def check_jobs(jobs: Sequence[CaseJob]) -> None:
        """Two jobs writing into one case folder would corrupt each other: refuse early."""
        seen: dict[Path, str] = {}
        for job in jobs:
            where = Path(job.case_dir).resolve()
            if where in seen:
                raise HarnessError(f"jobs '{seen[where]}' and '{job.label}' share the case "
                                   f"folder {where}; give each case its own folder")
            seen[where] = job.label


def dump_json(path: Path, data: Any) -> None:
    """Write JSON atomically (readers on other nodes never see half a file)."""
    write_atomic(path, json.dumps(data, indent=2, default=str) + "\n")
