"""``dpmval doctor``: which OpenFOAM is used, its DPMFoam, mpirun and cores."""

from __future__ import annotations

import argparse
import json

from dpmval.foam.env import find_foam


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="machine-readable output")


def run(args: argparse.Namespace) -> int:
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
