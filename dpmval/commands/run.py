"""``dpmval run SCENE``: render, run and store one case of any scene."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.commands.common import add_case_options, readable
from dpmval.execution import add_executor_options, get_executor, run_case
from dpmval.lock import add_wait_option, hold_folder
from dpmval.outdir import check_writable
from dpmval.params import parse_assignments
from dpmval.suites.cases import case_folder, resolve_case


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="scene name (collision, bed, ...)")
    p.add_argument("--profile", default=None, help="smoke, quick or paper")
    p.add_argument("--out", type=Path, default=Path("runs"), help="folder for the case")
    p.add_argument("--render-only", action="store_true",
                   help="write the case (with its Allrun) and stop")
    add_case_options(p)
    add_executor_options(p)
    add_wait_option(p)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    scene, params = resolve_case(args.scene, parse_assignments(args.assignments),
                                 np=args.np, profile=args.profile)
    case_dir = case_folder(args.out, scene, args.profile)
    hold_folder(case_dir, wait=args.wait_lock)  # one dpmval per case, until we return
    if args.render_only:
        scene.render(params, case_dir)
        print(f"rendered {case_dir} (run it with {case_dir}/Allrun)")
        return 0
    result = run_case(get_executor(args), scene, params, case_dir,
                      np=int(params.get("np", 1)), force=args.force, timeout=args.timeout,
                      strict=args.strict)
    print(json.dumps(readable(result), indent=2, default=str))
    return 0
