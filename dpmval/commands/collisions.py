"""``dpmval collisions``: paper cases 1–37 (Tables 1–2), checked against their bounds
(:mod:`dpmval.suites.collisions`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.execution import add_executor_options, get_executor
from dpmval.lock import add_wait_option, hold_folder
from dpmval.outdir import check_writable
from dpmval.scenes.collision.paper_cases import parse_case_list
from dpmval.suites.collisions import check_bounds, run_collisions, summary


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cases", default="1-37", help="case numbers/ranges, e.g. 1-37 or 1,14,26")
    p.add_argument("--out", type=Path, default=Path("results/collisions"))
    p.add_argument("--backend", choices=("openfoam", "refdem", "both"), default="openfoam")
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--approach-speed", type=float, default=None,
                   help="speed of each sphere [m/s] (default 0.9932, what the paper's "
                   "numbers imply; 1 = as the paper states)")
    add_executor_options(p)
    add_wait_option(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    if args.max_cores is not None and args.max_cores < 1:
        raise ParameterError("max-cores", args.max_cores, "an integer >= 1")
    numbers = parse_case_list(args.cases)
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    if args.approach_speed is not None and not 0 < args.approach_speed < 1e3:
        raise ParameterError("approach-speed", args.approach_speed, "a speed > 0 [m/s]")
    t0 = time.monotonic()
    args.progress = False
    hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    results = run_collisions(numbers, args.out, backends=backends, force=args.force,
                             executor=get_executor(args), approach_speed=args.approach_speed)
    print(summary(results))
    print(f"{len(results)} runs in {time.monotonic() - t0:.2f} s; "
          f"wrote {args.out / 'collisions.csv'}")
    check_bounds(results)
    return 0
