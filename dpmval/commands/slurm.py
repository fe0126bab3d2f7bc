"""``dpmval slurm submit|status|cancel``: send any scene (or a sweep of it) to SLURM.

``submit`` renders the cases here and submits one job array per rank count; it waits
with a progress line unless ``--no-wait``, which prints the job record folder for
``dpmval collect``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

from dpmval.outdir import check_writable


def register(sub: argparse._SubParsersAction) -> None:
    from dpmval.commands.run import add_case_options
    from dpmval.execution import add_executor_options

    p = sub.add_parser("slurm", help="submit scene cases to SLURM, watch or cancel them")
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
    s.set_defaults(func=submit, executor="slurm")

    st = ssub.add_parser("status", help="state of each case of a job record")
    st.add_argument("record", type=Path)
    st.set_defaults(func=status)

    c = ssub.add_parser("cancel", help="scancel every job of a record")
    c.add_argument("record", type=Path)
    c.set_defaults(func=cancel)


def sweep_points(items: list[str]) -> list[dict[str, str]]:
    """``["a=1,2", "b=x,y"]`` -> the 4 combinations as assignment dicts."""
    from dpmval.errors import ParameterError

    axes = []
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not values:
            raise ParameterError("sweep", item, "NAME=V1,V2,...")
        axes.append([(name.strip(), v.strip()) for v in values.split(",")])
    return [dict(combo) for combo in itertools.product(*axes)] if axes else [{}]


def _jobs(args: argparse.Namespace):
    from dpmval.execution import CaseJob
    from dpmval.params import parse_assignments
    from dpmval.scenes import get_scene

    scene = get_scene(args.scene)
    base = parse_assignments(args.assignments)
    if args.np is not None and "np" in scene.spec:
        base["np"] = args.np
    jobs = []
    for point in sweep_points(args.sweep):
        params = scene.resolve({**base, **point}, profile=args.profile)
        tag = "-".join(f"{k}={v}" for k, v in point.items()) or (args.profile or "custom")
        jobs.append(CaseJob(scene=scene.name, params=params,
                            case_dir=args.out / f"{scene.name}-{tag}",
                            np=int(params.get("np", 1)), force=args.force,
                            timeout=args.timeout, label=tag))
    return jobs


def submit(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.commands.collect import summary
    from dpmval.execution import Pending, get_executor

    args.executor = "slurm"
    executor = get_executor(args)
    try:
        results = executor.run(_jobs(args))
    except Pending as exc:
        print(exc.record)
        print(str(exc), file=sys.stderr)
        return 0
    print(json.dumps([summary(r) for r in results], indent=2, default=str))
    return 0


def status(args: argparse.Namespace) -> int:
    from dpmval.cache import ResultCache
    from dpmval.execution.slurm import case_states, load_record

    record, data = load_record(args.record)
    for s in case_states(record, data, ResultCache(data["cache"])):
        extra = s.get("slurm_state") or s["status"].get("error", "")
        print(f"{s['index']:4d}  {s['state']:8s}  {s['label']}  {extra}".rstrip())
    return 0


def cancel(args: argparse.Namespace) -> int:
    from dpmval.execution.slurm import cancel as cancel_record

    ids = cancel_record(args.record)
    print("cancelled " + (", ".join(ids) if ids else "nothing"))
    return 0
