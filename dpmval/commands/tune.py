"""``dpmval tune SCENE --max-error X%``: the cheapest settings that meet an error budget.

``collision``: searches dt x collisionResolutionSteps on the reference DEM for the
physics given with ``--set`` (default: paper case 1), confirms the winner on DPMFoam and
prints both errors and costs. ``bed``: the fastest setting of the bed-levers benchmark
whose statistics stay within the budget of the stock settings (``--confirm`` reruns it
next to stock). See :mod:`dpmval.tune`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.outdir import check_writable


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="cheapest settings within an error budget")
    p.add_argument("scene", choices=("collision", "bed"))
    p.add_argument("--max-error", dest="max_error", default="1%",
                   help="error budget in percent, e.g. 1%% (default)")
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="collision: physics parameters (repeatable)")
    p.add_argument("--no-confirm", dest="confirm", action="store_false",
                   help="collision: skip the DPMFoam confirmation")
    p.add_argument("--confirm", dest="bed_confirm", action="store_true",
                   help="bed: rerun the winner next to stock on DPMFoam")
    p.add_argument("--levers", type=Path, action="append", default=None,
                   help="bed: a levers table of `dpmval bench bed-levers` (repeatable; "
                        "default results/bench/bed_levers/levers.csv)")
    p.add_argument("--out", type=Path, default=Path("results/tune"))
    from dpmval.execution import add_executor_options

    add_executor_options(p)  # the DPMFoam confirmation runs; the refdem search stays here
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.execution import get_executor
    from dpmval.params import parse_assignments
    from dpmval.tune import parse_budget, tune_bed, tune_collision

    budget = parse_budget(args.max_error)
    args.progress = False
    executor = get_executor(args)
    if args.scene == "collision":
        result = tune_collision(parse_assignments(args.assignments), budget,
                                args.out / "collision", confirm=args.confirm,
                                executor=executor)
        s, r = result["settings"], result["refdem"]
        print(f"cheapest within {budget:g}%: dt = {s['dt']:g} s, "
              f"collision_resolution_steps = {s['collision_resolution_steps']}")
        print(f"  refdem : error {r['error_pct']:.3g}%  cost {r['substeps_total']:g} "
              f"sub-steps, {r['cpu_s']:.3g} s CPU  ({result['work_ratio_vs_finest']:.3g}x "
              "less work than the finest run)")
        if "openfoam" in result:
            o = result["openfoam"]
            ratio = result.get("openfoam_cpu_ratio_vs_finest")
            print(f"  DPMFoam: error {o.get('error_pct', float('nan')):.3g}%  cost "
                  f"{o.get('substeps_total', float('nan')):g} sub-steps, "
                  f"{o.get('cpu_s') or float('nan'):.3g} s CPU"
                  + (f" ({ratio:.3g}x faster than the finest)" if ratio else "")
                  + ("  confirmed" if result["confirmed"] else "  NOT confirmed"))
    else:
        tables = args.levers or [Path("results/bench/bed_levers/levers.csv")]
        result = tune_bed(budget, tables, confirm=args.bed_confirm, work=args.out / "bed",
                          executor=executor)
        print(f"fastest bed setting within {budget:g}% of stock: {result['setting']}: "
              f"{result['speedup']:.3g}x wall ({result['cpu_speedup']:.3g}x CPU), max "
              f"deviation {result['max_dev_pct']:.3g}%")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"tune_{args.scene}.json"
    path.write_text(json.dumps(result, indent=2, default=str))
    print(f"wrote {path}")
    return 0
