"""``dpmval exec-case CASE_DIR``: what a batch job runs on the node - one rendered case.

Same semantics as :func:`dpmval.execute.execute` (same key, cache hit returns at once, a
failure stores nothing) without re-rendering, so a chained segment resumes the run.
``--status FILE`` tells the submitting side how the case is doing.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import time
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("exec-case", help="run one already-rendered case (used by batch jobs)")
    p.add_argument("case_dir", type=Path, help="a case rendered by dpmval (has case.json)")
    p.add_argument("--np", type=int, default=None, help="MPI ranks (default: the case's np)")
    p.add_argument("--cache", type=Path, default=None, help="result cache folder")
    p.add_argument("--backend", default="openfoam")
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--timeout", type=float, default=None, help="kill the solver after S s")
    p.add_argument("--segment-seconds", type=float, default=None,
                   help="stop after S s of solver time and leave the rest to a later job")
    p.add_argument("--status", type=Path, default=None, help="JSON status file to keep")
    p.add_argument("--progress", action="store_true", help="solver progress output")
    p.set_defaults(func=run)


def _status(path: Path | None, **data: Any) -> None:
    if path is None:
        return
    from dpmval.executors.base import dump_json

    path.parent.mkdir(parents=True, exist_ok=True)
    data.update(host=socket.gethostname(), pid=os.getpid(), at=time.time(),
                slurm_job=os.environ.get("SLURM_JOB_ID"),
                slurm_array=os.environ.get("SLURM_ARRAY_JOB_ID"),
                slurm_task=os.environ.get("SLURM_ARRAY_TASK_ID"))
    dump_json(path, data)


def _terminate(signum: int, frame: object) -> None:
    # scancel/time limit: unwind so the runner kills the solver's process group
    raise SystemExit(128 + signum)


def run(args: argparse.Namespace) -> int:
    from dpmval.cache import ResultCache
    from dpmval.executors.node import execute_rendered

    signal.signal(signal.SIGTERM, _terminate)
    cache = ResultCache(args.cache) if args.cache else ResultCache()
    _status(args.status, state="running", case_dir=str(args.case_dir))
    t0 = time.monotonic()
    try:
        result = execute_rendered(args.case_dir, np=args.np, cache=cache, force=args.force,
                                  timeout=args.timeout, segment_s=args.segment_seconds,
                                  backend=args.backend, progress=args.progress)
    except BaseException as exc:
        # "message" as a local run would raise it: stress classifies failures by it
        _status(args.status, state="failed", error=f"{type(exc).__name__}: {exc}"[:4000],
                message=(str(exc) or type(exc).__name__)[:4000], case_dir=str(args.case_dir))
        raise
    if result.get("state") == "segment":
        _status(args.status, state="segment", reached=result["reached"],
                segments=result["segments"], key=result["key"],
                case_dir=str(args.case_dir))
        print(f"segment over at t={result['reached']:g}; a later job resumes")
        return 0
    _status(args.status, state="done", key=result["key"], cached=result.get("cached"),
            wall_s=result.get("wall_s"), elapsed_s=time.monotonic() - t0,
            case_dir=str(args.case_dir))
    shown = {k: v for k, v in result.items() if k not in ("arrays", "parameters")}
    print(json.dumps(shown, indent=2, default=str))
    return 0
