"""``dpmval stress``: push each scene until it breaks, and map where it does.

The sweeps, their classification and outputs are :mod:`dpmval.suites.stress`; this
module parses the arguments and calls :func:`~dpmval.suites.stress.run_stress`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.execution import add_executor_options, get_executor
from dpmval.outdir import check_writable
from dpmval.suites.stress import BED_SWEEPS, COLLISION_SWEEPS, run_stress


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenes", nargs="*", default=["collision"],
                   help="collision, bed or all (default: collision)")
    p.add_argument("--backend", default="openfoam",
                   choices=("openfoam", "refdem", "refdem-kept"),
                   help="collision backend (refdem-kept: the tangential spring kept at the "
                        "Coulomb limit, the A/B of DPMFoam's reset)")
    p.add_argument("--sweeps", default="",
                   help="comma list of sweeps to run (default: all of the scenes'): "
                   + ", ".join([*COLLISION_SWEEPS, *BED_SWEEPS]))
    p.add_argument("--values", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="sweep only these values of a swept parameter (repeatable), e.g. "
                        "--values youngs_modulus=5e10 --values collision_resolution_steps=1,12")
    p.add_argument("--out", type=Path, default=Path("results/stress"))
    add_executor_options(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    args.progress = False
    _, summary = run_stress(args.scenes, args.out, backend=args.backend, sweeps=args.sweeps,
                            values=args.values, executor=get_executor(args))
    print(summary)
    return 0
