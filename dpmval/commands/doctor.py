"""``dpmval doctor``: which OpenFOAM is used, its DPMFoam, mpirun and cores."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("doctor", help="report the OpenFOAM installation dpmval will drive")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpmval.foam.env import find_foam

    foam = find_foam()
    info = foam.describe()
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"OpenFOAM     : {info['version']} ({info['build']})")
        print(f"project dir  : {info['project_dir']}")
        print(f"DPMFoam      : {info['solver_path']}")
        print(f"mpirun       : {info['mpirun'] or 'not found (serial runs only)'}")
        print(f"usable cores : {info['cores']}")
    return 0
