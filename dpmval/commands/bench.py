"""``dpmval bench TARGET``: benchmarks that print measured figures and ratios."""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import logging
from pathlib import Path

from dpmval.outdir import check_writable

log = logging.getLogger(__name__)

# target -> "module:function(out_dir) -> dict"
BENCHES = {
    "readers": "dpmval.bench.readers:bench_readers",
    "collisions": "dpmval.bench_collisions:bench_collisions",
    "collision-grid": "dpmval.bench.collision_grid:bench_collision_grid",
    "bed-levers": "dpmval.bench.bed_levers:bench_bed_levers",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (run time, ratios)")
    p.add_argument("targets", nargs="*", default=["readers"],
                   help=f"what to benchmark: {', '.join(BENCHES)} or all")
    p.add_argument("--out", type=Path, default=Path("results/bench"))
    p.add_argument("--levers", default=None, metavar="NAME[,NAME...]",
                   help="bed-levers: only these settings (between the two stock runs)")
    p.add_argument("--reanalyze", action="store_true",
                   help="bed-levers: rebuild levers.csv/png from the finished bench's "
                        "cases in OUT (no solver run)")
    from dpmval.execution import add_executor_options

    # collision-grid, bed-levers: here one case at a time (timings must not compete),
    # with --executor slurm as one job array timed by the nodes
    add_executor_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.errors import ParameterError

    targets = list(BENCHES) if args.targets == ["all"] else args.targets
    for target in targets:
        if target not in BENCHES:
            raise ParameterError("target", target, "one of " + ", ".join(BENCHES) + ", all")
    levers = [x.strip() for x in (args.levers or "").split(",") if x.strip()]
    if levers:  # a misspelt lever is refused before anything runs or is written
        from dpmval.bench.bed_levers import select_settings

        select_settings(levers)
    from dpmval.execution import get_executor

    if args.reanalyze:
        if targets != ["bed-levers"]:
            raise ParameterError("targets", ",".join(targets), "bed-levers with --reanalyze")
        from dpmval.bench.bed_levers import reanalyze

        result = reanalyze(args.out)
        print(json.dumps(result, indent=2, default=str))
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    args.progress = False
    executor = get_executor(args)
    for target in targets:
        module, func = BENCHES[target].split(":")
        bench = getattr(importlib.import_module(module), func)
        # benches of this machine itself (readers, the local suite) take no executor
        accepts = inspect.signature(bench).parameters
        kw = {"executor": executor} if "executor" in accepts else {}
        if levers and "levers" in accepts:
            kw["levers"] = levers
        if not kw and executor.name != "local":
            log.warning("bench %s measures this machine: it runs here", target)
        result = bench(args.out, **kw)
        (args.out / f"{target}.json").write_text(json.dumps(result, indent=2, default=str))
        print(json.dumps(result, indent=2, default=str))
    return 0
