"""Where cases run: this machine (default) or a SLURM cluster, behind one interface.

Integrating a command is two lines::

    add_executor_options(parser)            # in register()
    results = get_executor(args).run(jobs)  # in the command, jobs = [CaseJob(...), ...]

``dpmval <command> --executor slurm --partition P --time-limit 2:00:00`` then sends the same
cases to SLURM; results come back through the same result cache either way. Sweeps that
expect failures take ``run_each(jobs)`` (each job's result or its exception); code that
runs one case at a time calls :func:`run_case` (``executor=None``: in this thread).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from dpmval.executors.base import CaseJob, Executor, Pending

__all__ = ["CaseJob", "Executor", "Pending", "add_executor_options", "executor_argv",
           "get_executor", "run_case"]

EXECUTORS = ("local", "slurm")


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--executor`` and the SLURM options (as one argument group) to ``parser``."""
    g = parser.add_argument_group("where cases run")
    g.add_argument("--executor", choices=EXECUTORS,
                   default=os.environ.get("DPMVAL_EXECUTOR", "local"),
                   help="local: concurrently on this machine (default; env DPMVAL_EXECUTOR); "
                        "slurm: job arrays via sbatch")
    g.add_argument("--max-cores", type=int, default=None,
                   help="local: cores shared by concurrent cases (default: all usable)")
    g.add_argument("--partition", default=None, help="slurm: partition (-p)")
    g.add_argument("--time-limit", default=None, metavar="TIME",
                   help="slurm: wall time per job, e.g. 30 or 2:00:00 or 1-00:00:00 "
                        "(per segment with --segments)")
    g.add_argument("--account", default=None, help="slurm: account to charge (-A)")
    g.add_argument("--qos", default=None, help="slurm: quality of service")
    g.add_argument("--segments", type=int, default=1,
                   help="slurm: split each case into N chained jobs that resume from the "
                        "last written time (needs --time-limit)")
    g.add_argument("--array-throttle", type=int, default=None, metavar="N",
                   help="slurm: at most N array tasks run at once")
    g.add_argument("--sbatch-arg", dest="sbatch_args", action="append", default=[],
                   metavar="ARG", help="slurm: extra sbatch argument (repeatable), "
                                       "e.g. --sbatch-arg=--mem=4G")
    g.add_argument("--no-wait", dest="wait", action="store_false",
                   help="slurm: submit and return; `dpmval collect RECORD` gets the results")
    g.add_argument("--record-dir", type=Path, default=None,
                   help="slurm: where job records go (default: runs/slurm)")


def get_executor(args: argparse.Namespace, cache=None) -> Executor:
    """The executor ``args`` ask for (works with namespaces lacking the options: local)."""
    kind = getattr(args, "executor", None) or "local"
    progress = bool(getattr(args, "progress", True))
    if kind == "local":
        from dpmval.executors.local import LocalExecutor

        return LocalExecutor(cache=cache, progress=progress,
                             max_cores=getattr(args, "max_cores", None))
    if kind == "slurm":
        from dpmval.executors.slurm import SlurmExecutor, SlurmOptions

        opts = SlurmOptions(
            partition=getattr(args, "partition", None),
            time_limit=getattr(args, "time_limit", None),
            account=getattr(args, "account", None),
            qos=getattr(args, "qos", None),
            segments=max(int(getattr(args, "segments", 1) or 1), 1),
            wait=bool(getattr(args, "wait", True)),
            record_dir=getattr(args, "record_dir", None),
            array_throttle=getattr(args, "array_throttle", None),
            sbatch_args=list(getattr(args, "sbatch_args", []) or []),
            job_name=f"dpmval-{getattr(args, 'command', None) or 'run'}",
        )
        return SlurmExecutor(cache=cache, progress=progress, options=opts)
    from dpmval.errors import ParameterError

    raise ParameterError("executor", kind, "one of " + ", ".join(EXECUTORS))


def executor_argv(args: argparse.Namespace) -> list[str]:
    """The executor options of ``args`` as command-line flags, for commands that run
    other commands in-process (``validate``)."""
    flags = {"executor": "--executor", "max_cores": "--max-cores", "partition": "--partition",
             "time_limit": "--time-limit", "account": "--account", "qos": "--qos",
             "segments": "--segments", "array_throttle": "--array-throttle",
             "record_dir": "--record-dir"}
    out: list[str] = []
    for name, flag in flags.items():
        value = getattr(args, name, None)
        if value is not None and not (name == "segments" and value == 1):
            out += [flag, str(value)]
    out += [f"--sbatch-arg={a}" for a in getattr(args, "sbatch_args", None) or []]
    if not getattr(args, "wait", True):
        out.append("--no-wait")
    return out


def run_case(executor: Executor | None, scene: Any, params: dict[str, Any],
             case_dir: Path | str, *, np: int = 1, force: bool = False,
             timeout: float | None = None, backend: str = "openfoam", progress: bool = False,
             cache: Any = None, strict: bool = False) -> dict[str, Any]:
    """One case through ``executor``; with None straight through :func:`execute` in this
    thread (what the commands did before executors, ``cache`` included).

    ``scene`` is a scene object or a registered name; an executor needs it registered
    (:data:`dpmval.scenes.SCENES`): a SLURM node builds it from its name.
    """
    from dpmval.scenes import get_scene

    if isinstance(scene, str):
        scene = get_scene(scene)
    if executor is None:
        from dpmval.execute import execute

        return execute(scene, params, case_dir, np=np, force=force, cache=cache,
                       timeout=timeout, progress=progress, backend=backend, strict=strict)
    if strict:  # refuse here, before anything is queued
        from dpmval.scenes.predict import predict
        from dpmval.stability import enforce

        enforce(predict(scene.name, params), strict=True)
    return executor.using(cache).run_one(CaseJob(scene.name, params, case_dir, np=np,
                                                 force=force, timeout=timeout,
                                                 backend=backend))
