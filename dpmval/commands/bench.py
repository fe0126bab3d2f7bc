"""``dpmval bench TARGET``: benchmarks that print measured figures and ratios
(:mod:`dpmval.bench.targets` lists them)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.bench import bed_levers, bed_state_levers
from dpmval.bench.targets import BENCHES, check_levers, run_bench, select_targets
from dpmval.errors import ParameterError
from dpmval.execution import add_executor_options, get_executor
from dpmval.outdir import check_writable


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("targets", nargs="*", default=["readers"],
                   help=f"what to benchmark: {', '.join(BENCHES)} or all")
    p.add_argument("--out", type=Path, default=Path("results/bench"))
    p.add_argument("--levers", default=None, metavar="NAME[,NAME...]",
                   help="bed-levers, bed-state-levers: only these settings (and stock)")
    p.add_argument("--repeat", type=int, default=None, metavar="N",
                   help="overhead: timed pairs per row (default 3; medians)")
    p.add_argument("--reanalyze", action="store_true",
                   help="bed-levers, bed-state-levers: rebuild levers.csv/png from the "
                        "finished bench's cases in OUT (no solver run)")
    p.add_argument("--case", type=Path, action="append", default=[], metavar="DIR",
                   help="bed-cost: a running or finished bed case (repeatable)")
    # collision-grid, bed-levers: here one case at a time (timings must not compete),
    # with --executor slurm as one job array timed by the nodes
    add_executor_options(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    targets = select_targets(args.targets)
    if args.repeat is not None and args.repeat < 1:
        raise ParameterError("repeat", args.repeat, "an integer >= 1")
    levers = [x.strip() for x in (args.levers or "").split(",") if x.strip()]
    if levers:  # a misspelt lever is refused before anything runs or is written
        check_levers(targets, levers)
    if args.reanalyze:
        again = {"bed-levers": bed_levers.reanalyze,
                 "bed-state-levers": bed_state_levers.reanalyze}
        if not targets or any(t not in again for t in targets):
            raise ParameterError("targets", ",".join(targets),
                                 "bed-levers or bed-state-levers with --reanalyze")
        for target in targets:
            print(json.dumps(again[target](args.out), indent=2, default=str))
        return 0
    args.progress = False
    executor = get_executor(args)
    for target in targets:
        result = run_bench(target, args.out, executor=executor, levers=levers,
                           cases=args.case, repeat=args.repeat)
        lines = result.pop("lines", None)
        print("\n".join(lines) if lines else json.dumps(result, indent=2, default=str))
    return 0
