"""Where cases run, as command-line options: this machine (default) or a SLURM cluster.

Integrating a command is two lines::

    add_executor_options(parser)            # in add_args()
    results = get_executor(args).run(jobs)  # in the command, jobs = [CaseJob(...), ...]

``dpmval <command> --executor slurm --partition P --time-limit 2:00:00`` then sends the same
cases to SLURM; results come back through the same result cache either way. Sweeps that
expect failures take ``run_each(jobs)`` (each job's result or its exception); code that
runs one case at a time calls :func:`dpmval.execution.case.run_case` (``executor=None``:
in this thread).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.execution.jobs import Executor
from dpmval.execution.local import LocalExecutor
from dpmval.execution.slurm import SlurmExecutor, SlurmOptions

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
        return LocalExecutor(cache=cache, progress=progress,
                             max_cores=getattr(args, "max_cores", None))
    if kind == "slurm":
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
