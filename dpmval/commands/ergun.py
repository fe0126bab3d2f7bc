"""``dpmval ergun``: the pressure drop sweep of paper Fig. 12 (Sect. 4.2.5).

The files it writes and the checks: :mod:`dpmval.suites.ergun`. Exit 1 (check failed)
when a check misses its tolerance; the files are written anyway.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.errors import CheckFailed
from dpmval.execution import add_executor_options, get_executor
from dpmval.outdir import check_writable
from dpmval.suites.ergun import run_ergun


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", choices=("smoke", "test", "quick", "paper"), default="quick",
                   help="smoke = test: the small check the test suite runs")
    p.add_argument("--velocities", type=float, nargs="+", default=None, metavar="U",
                   help="superficial velocities [m/s] (default: the profile's sweep)")
    p.add_argument("--mode", choices=("auto", "fixed", "full"), default=None,
                   help="fixed-bed or full model per point (auto: fixed below "
                        "fluidization; default: the profile's, fixed for quick)")
    p.add_argument("--no-proof", dest="proof", action="store_false",
                   help="skip the fixed-vs-full comparison")
    p.add_argument("--fluidized", type=Path, action="append", default=[], metavar="PATH",
                   help="bed runs for the fluidized half (a bed case, or a `dpmval bed` "
                        "output folder: its */case); read-only, repeatable")
    p.add_argument("--window", type=float, nargs=2, default=None, metavar=("START", "END"),
                   help="their window [s] (default: from each run's average_start, or "
                        "its second half, to its last snapshot)")
    p.add_argument("--positions", type=Path, default=None, metavar="FILE",
                   help="start every point from these particle centres (x y z lines) "
                        "instead of the profile's packing")
    p.add_argument("--out", type=Path, default=Path("results/ergun"))
    p.add_argument("--runs", type=Path, default=None, help="case folders (default OUT/runs)")
    p.add_argument("--force", action="store_true", help="rerun cached points")
    p.add_argument("--timeout", type=float, default=None)
    p.add_argument("--jobs", type=int, default=None,
                   help="points run at once (default 2: the cores of a laptop; with "
                        "--executor slurm every point at once)")
    add_executor_options(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    args.progress = False  # points run side by side
    summary = run_ergun(args.profile, velocities=args.velocities, mode=args.mode,
                        out=args.out, runs=args.runs, force=args.force, timeout=args.timeout,
                        proof=args.proof, jobs=args.jobs, executor=get_executor(args),
                        fluidized=args.fluidized, window=args.window,
                        positions=args.positions)
    failed = [c for c in summary["checks"] if not c["ok"]]
    for c in summary["checks"]:
        print(f"  {'ok  ' if c['ok'] else 'FAIL'} {c['name']}: {c['detail']}")
    for w in summary["fluidized"]:
        if w["startup"]:
            print(f"  info bed run {w['case']}, start-up window {w['start']:.3g}-"
                  f"{w['end']:.3g} s (before its average_start {w['average_start_s']:g} s; "
                  f"not checked): dp/weight {w['dp_over_weight']:.3f} +- "
                  f"{w['sem_over_weight']:.3f}, less the momentum change "
                  f"{w['dp_corrected_over_weight']:.3f}")
    print(f"  time: {summary['sweep_wall_s']:.0f} s wall for the sweep")
    print(f"wrote {args.out / 'ergun.csv'}, {args.out / 'ergun.png'}")
    if failed:
        raise CheckFailed("; ".join(f"{c['name']}: {c['detail']}" for c in failed))
    return 0
