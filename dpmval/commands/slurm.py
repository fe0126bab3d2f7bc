"""``dpmval slurm submit|status|cancel``: send any scene (or a sweep of it) to SLURM.

``submit`` renders the cases here and submits one job array per rank count; it waits
with a progress line unless ``--no-wait``, which prints the job record folder for
``dpmval collect``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dpmval.cache import ResultCache
from dpmval.commands.common import add_case_options, readable
from dpmval.execution import Pending, add_executor_options, get_executor
from dpmval.execution.slurm import cancel as cancel_record
from dpmval.execution.slurm import case_states, load_record
from dpmval.outdir import check_writable
from dpmval.params import parse_assignments
from dpmval.suites.cases import sweep_jobs


def add_args(p: argparse.ArgumentParser) -> None:
    ssub = p.add_subparsers(dest="slurm_command", metavar="ACTION", required=True)

    s = ssub.add_parser("submit", help="render and submit cases (a sweep is one job array)")
    s.add_argument("scene", help="scene name (collision, bed, ...)")
    s.add_argument("--profile", default=None, help="smoke, quick or paper")
    s.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="one case per value (repeat for a cartesian product)")
    s.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder for the cases (must be on a file system the nodes share)")
    add_case_options(s)
    add_executor_options(s)
    s.set_defaults(executor="slurm")

    st = ssub.add_parser("status", help="state of each case of a job record")
    st.add_argument("record", type=Path)

    c = ssub.add_parser("cancel", help="scancel every job of a record")
    c.add_argument("record", type=Path)


def run(args: argparse.Namespace) -> int:
    return {"submit": submit, "status": status, "cancel": cancel}[args.slurm_command](args)


def submit(args: argparse.Namespace) -> int:
    check_writable(args.out)
    args.executor = "slurm"
    executor = get_executor(args)
    jobs = sweep_jobs(args.scene, parse_assignments(args.assignments), args.sweep, args.out,
                      profile=args.profile, np=args.np, force=args.force,
                      timeout=args.timeout)
    try:
        results = executor.run(jobs)
    except Pending as exc:
        print(exc.record)
        print(str(exc), file=sys.stderr)
        return 0
    print(json.dumps([readable(r) for r in results], indent=2, default=str))
    return 0


def status(args: argparse.Namespace) -> int:
    record, data = load_record(args.record)
    for s in case_states(record, data, ResultCache(data["cache"])):
        extra = s.get("slurm_state") or s["status"].get("error", "")
        print(f"{s['index']:4d}  {s['state']:8s}  {s['label']}  {extra}".rstrip())
    return 0


def cancel(args: argparse.Namespace) -> int:
    ids = cancel_record(args.record)
    print("cancelled " + (", ".join(ids) if ids else "nothing"))
    return 0
