"""Executing cases: render, key, run (here or on SLURM), collect, store.

- :mod:`.case`: :func:`execute` (one case in this thread) and :func:`run_case`
- :mod:`.jobs`: :class:`CaseJob` and the :class:`Executor` interface
- :mod:`.local`, :mod:`.slurm`: the executors; :mod:`.node`: a batch task on a node
- :mod:`.options`: the ``--executor`` options and :func:`get_executor`
- :mod:`.key`: the cache key of a rendered case; :mod:`.result`: result assembly
"""

from dpmval.execution.case import execute, run_case
from dpmval.execution.jobs import CaseJob, Executor, Pending
from dpmval.execution.local import LocalExecutor
from dpmval.execution.options import add_executor_options, executor_argv, get_executor

__all__ = ["CaseJob", "Executor", "LocalExecutor", "Pending", "add_executor_options",
           "execute", "executor_argv", "get_executor", "run_case"]
