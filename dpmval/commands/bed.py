"""``dpmval bed``: the fluidized bed of paper Sect. 4.2 at one or more inlet velocities
(:mod:`dpmval.suites.bed`: what it writes, how a run resumes)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.commands.common import add_case_options
from dpmval.errors import ParameterError
from dpmval.execution import add_executor_options, get_executor
from dpmval.lock import add_wait_option, hold_folder
from dpmval.outdir import check_writable
from dpmval.params import parse_assignments
from dpmval.scenes.bed.scene import BED_SPEC
from dpmval.scenes.bed.state import NEUTRAL_PARAMS
from dpmval.suites.bed import plan, run_velocities


def _velocities(items: list[str]) -> list[float]:
    """``--u-umf 1.25,1.5 --u-umf 2`` as numbers; a word or an empty list is bad input."""
    out: list[float] = []
    for item in items:
        for v in item.split(","):
            if not v.strip():
                continue
            try:
                out.append(float(v))
            except ValueError:
                raise ParameterError("--u-umf", v.strip(), "a number (a multiple of Umf, "
                                     "e.g. 1.25,1.5,2.0)") from None
    if items and not out:
        raise ParameterError("--u-umf", ",".join(items), "at least one number")
    return out


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="smoke", choices=("smoke", "quick", "paper"))
    p.add_argument("--u-umf", dest="u_umf", action="append", default=[],
                   metavar="X[,Y...]", help="inlet velocity as a multiple of Umf "
                   "(repeatable or comma list; default: the profile's)")
    p.add_argument("--out", type=Path, default=Path("results/bed"),
                   help="folder for the cases and outputs")
    p.add_argument("--resume", action="store_true",
                   help="continue interrupted runs from their last written time")
    p.add_argument("--switch-setting", dest="switch", action="append", default=[],
                   metavar="NAME", help="with --resume: continue with this dynamics setting "
                   "changed (e.g. dt) from the restart time on, recorded in the run's "
                   "reduced store; without it a resume with other settings is refused")
    p.add_argument("--backend", choices=("openfoam", "refdem"), default="openfoam",
                   help="the solver: DPMFoam, or refdem's reference CFD-DEM (the same "
                   "model, docs/refdem-cfd.md; the same parameters and store)")
    p.add_argument("--state", type=Path, default=None, metavar="DIR",
                   help="with --resume and no case folder yet: restore this saved state "
                   "instead of the newest one whose settings match (e.g. when that one "
                   "does not verify)")
    p.add_argument("--collect-only", action="store_true",
                   help="do not run: write the outputs from what the cases reduced so far "
                   "(e.g. of a run still going or interrupted); nothing is cached")
    add_case_options(p)
    add_executor_options(p)
    add_wait_option(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    if args.switch and not args.resume:
        raise ParameterError("--switch-setting", ",".join(args.switch),
                             "used with --resume (it changes a run half-way)")
    if args.state is not None and not args.resume:
        raise ParameterError("--state", str(args.state), "used with --resume")
    unknown = [n for n in args.switch if n not in BED_SPEC or n in NEUTRAL_PARAMS]
    if unknown:
        raise ParameterError("--switch-setting", ",".join(unknown),
                             "names of the bed's dynamics parameters (dpmval params bed)")
    runs = plan(args.profile, _velocities(args.u_umf), parse_assignments(args.assignments),
                np=args.np)
    if not args.collect_only:  # --collect-only reads a run that may still be going
        hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    path = run_velocities(runs, args.out, profile=args.profile, resume=args.resume,
                          collect_only=args.collect_only, force=args.force,
                          timeout=args.timeout, progress=args.progress,
                          executor=get_executor(args), switch=args.switch,
                          backend=args.backend, state=args.state)
    print(f"wrote {path}")
    return 0
