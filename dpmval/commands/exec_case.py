"""``dpmval exec-case CASE_DIR``: what a batch job runs on the node - one rendered case.

Same semantics as a local run (same key, cache hit returns at once, a failure stores
nothing) without re-rendering, so a chained segment resumes the run
(:func:`dpmval.execution.node.run_batch_task`). ``--status FILE`` tells the submitting side
how the case is doing.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.cache import ResultCache
from dpmval.execution.node import run_batch_task


def add_args(p: argparse.ArgumentParser) -> None:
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


def run(args: argparse.Namespace) -> int:
    result = run_batch_task(args.case_dir, status=args.status,
                            cache=ResultCache(args.cache) if args.cache else ResultCache(),
                            np=args.np, force=args.force, timeout=args.timeout,
                            segment_s=args.segment_seconds, backend=args.backend,
                            progress=args.progress)
    if result.get("state") == "segment":
        print(f"segment over at t={result['reached']:g}; a later job resumes")
        return 0
    shown = {k: v for k, v in result.items() if k not in ("arrays", "parameters")}
    print(json.dumps(shown, indent=2, default=str))
    return 0
