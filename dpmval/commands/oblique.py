"""``dpmval oblique --profile smoke|quick|paper``: friction in oblique impacts.

Incidence 0-85 deg x three decades of contact resolution, sphere-sphere and sphere-wall,
a glass-like and an alumina-like material, on DPMFoam, refdem and refdem with the
tangential spring kept at the Coulomb limit (:mod:`dpmval.suites.oblique`). Writes
``DIR/oblique.csv``, ``oblique_summary.json``, ``fig_oblique_psi.png`` and
``fig_oblique_convergence.png``. Exit 1 when a DPMFoam gross-sliding case misses
rigid-body theory by more than 2 % (tangential impulse or spin).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.execution import add_executor_options, get_executor
from dpmval.lock import add_wait_option, hold_folder
from dpmval.outdir import check_writable
from dpmval.suites.oblique import check_gross_sliding, run_oblique, summary


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", choices=("smoke", "quick", "paper"), default="quick")
    p.add_argument("--out", type=Path, default=Path("results/oblique"))
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--perturb", type=float, default=0.0, metavar="REL",
                   help="scale every impact speed by (1 + REL): a round-off member of the "
                   "baseline's noise band, e.g. 1e-12 (`dpmval baseline update --member`)")
    add_executor_options(p)
    add_wait_option(p)


def run(args: argparse.Namespace) -> int:
    if args.max_cores is not None and args.max_cores < 1:
        raise ParameterError("max-cores", args.max_cores, "an integer >= 1")
    if not (math.isfinite(args.perturb) and abs(args.perturb) < 1e-3):
        raise ParameterError("--perturb", args.perturb, "a relative change below 1e-3 (a "
                             "round-off member: 1e-12)")
    check_writable(args.out)
    hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    args.progress = False
    result = run_oblique(args.profile, args.out, executor=get_executor(args), force=args.force,
                         perturb=args.perturb)
    print(summary(result))
    print(f"{len(result['rows'])} runs; wrote {args.out / 'oblique.csv'}")
    check_gross_sliding(result)
    return 0
