"""``dpmval collision --set name=value ...``: one impact with any parameters, its metrics.

Parameters are the collision scene's (``dpmval collision --list``); they are checked
before anything is written or run (:func:`dpmval.suites.collisions.run_impact`). The
result goes through the content-hash cache.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.execution import add_executor_options, get_executor
from dpmval.lock import add_wait_option, hold_folder
from dpmval.outdir import check_writable
from dpmval.params import parse_assignments
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.suites.collisions import impact_lines, run_impact
from dpmval.suites.oblique import tangential_verdict


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="override a scene parameter (repeatable)")
    p.add_argument("--backend", choices=("openfoam", "refdem", "both"), default="openfoam")
    p.add_argument("--out", type=Path, default=Path("runs/collision"),
                   help="folder for the rendered case(s)")
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--timeout", type=float, default=None, help="seconds before a run is killed")
    p.add_argument("--list", action="store_true", help="list the parameters and exit")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    add_executor_options(p)
    add_wait_option(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    if args.list:
        for prm in CollisionScene.spec.params:
            print(f"{prm.name:32s} {prm.default!s:22s} {prm.doc} ({prm.allowed()})")
        return 0
    params = CollisionScene().resolve(parse_assignments(args.assignments))
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    args.progress = False
    hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    for backend, result in run_impact(params, args.out, backends=backends,
                                      force=args.force, timeout=args.timeout,
                                      executor=get_executor(args)):
        if args.json:
            print(json.dumps({k: v for k, v in result.items() if k != "arrays"},
                             indent=2, default=str))
        else:
            print("\n".join(impact_lines(backend, args.out / backend, result)))
            verdict = tangential_verdict(params, backend, result)
            if verdict:
                print(f"  {verdict}")
    return 0
