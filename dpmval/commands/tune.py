"""``dpmval tune SCENE --max-error X%``: the cheapest settings that meet an error budget.

``collision``: searches dt x collisionResolutionSteps on the reference DEM for the
physics given with ``--set`` (default: paper case 1), confirms the winner on DPMFoam and
prints both errors and costs; an oblique impact's budget covers its tangential impulse
and spin too, under the tangential model of DPMFoam (the spring reset when sliding),
which the output names. ``bed``: the fastest setting of the bed-levers benchmark
whose statistics stay within the budget of the stock settings (``--confirm`` reruns it
next to stock; ``--tables``: the benchmark's levers tables). See :mod:`dpmval.bench.tune`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.bench.tune import LEVERS_TABLE, run_tune
from dpmval.execution import add_executor_options, get_executor
from dpmval.outdir import check_writable
from dpmval.params import parse_assignments


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", choices=("collision", "bed"))
    p.add_argument("--max-error", dest="max_error", default="1%",
                   help="error budget in percent, e.g. 1%% (default)")
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="collision: physics parameters (repeatable)")
    p.add_argument("--no-confirm", dest="confirm", action="store_false",
                   help="collision: skip the DPMFoam confirmation")
    p.add_argument("--confirm", dest="bed_confirm", action="store_true",
                   help="bed: rerun the winner next to stock on DPMFoam")
    p.add_argument("--tables", type=Path, action="append", default=None, metavar="CSV",
                   help="bed: a levers table of `dpmval bench bed-levers` (repeatable; "
                        f"default {LEVERS_TABLE})")
    # the option's first name, kept for existing scripts; in `bench` --levers means names
    p.add_argument("--levers", dest="tables", type=Path, action="append",
                   help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, default=Path("results/tune"))
    add_executor_options(p)  # the DPMFoam confirmation runs; the refdem search stays here


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    args.progress = False
    result, path = run_tune(args.scene, args.max_error, args.out,
                            overrides=parse_assignments(args.assignments),
                            confirm=args.confirm, bed_confirm=args.bed_confirm,
                            tables=args.tables, executor=get_executor(args))
    budget = result["max_error_pct"]
    if args.scene == "collision":
        s, r = result["settings"], result["refdem"]
        print(f"cheapest within {budget:g}% ({result['budget']}): dt = {s['dt']:g} s, "
              f"collision_resolution_steps = {s['collision_resolution_steps']}")
        print(f"  refdem : error {r['error_pct']:.3g}% (normal {r['normal_error_pct']:.3g}%, "
              f"tangential {r['tangential_error_pct']:.3g}%)  cost "
              f"{r['substeps_total']:g} sub-steps, {r['cpu_s']:.3g} s CPU  "
              f"({result['work_ratio_vs_finest']:.3g}x less work than the finest run)")
        for where, model in result["tangential_model"].items():
            print(f"  tangential model, {where}: {model}")
        alone = result.get("cheapest_on_normal_errors_alone")
        if alone:
            print(f"  (on the normal errors alone: dt = {alone['dt']:g} s, "
                  f"collision_resolution_steps = {alone['collision_resolution_steps']}, "
                  f"whose tangential error is {alone['tangential_error_pct']:.3g}%)")
        if "openfoam" in result:
            o = result["openfoam"]
            ratio = result.get("openfoam_cpu_ratio_vs_finest")
            print(f"  DPMFoam: error {o.get('error_pct', float('nan')):.3g}%  cost "
                  f"{o.get('substeps_total', float('nan')):g} sub-steps, "
                  f"{o.get('cpu_s') or float('nan'):.3g} s CPU"
                  + (f" ({ratio:.3g}x faster than the finest)" if ratio else "")
                  + ("  confirmed" if result["confirmed"] else "  NOT confirmed"))
    else:
        print(f"fastest bed setting within {budget:g}% of stock: {result['setting']}: "
              f"{result['speedup']:.3g}x wall ({result['cpu_speedup']:.3g}x CPU), max "
              f"deviation {result['max_dev_pct']:.3g}%")
    print(f"wrote {path}")
    return 0
