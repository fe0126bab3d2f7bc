"""``dpmval run SCENE``: render, run and store one case of any scene."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.outdir import check_writable


def add_case_options(p: argparse.ArgumentParser, *, default_np: int | None = None) -> None:
    """Options every case-running command shares."""
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="override a scene parameter (repeatable)")
    p.add_argument("--np", type=int, default=default_np,
                   help="MPI ranks (default: the profile's or 1)")
    p.add_argument("--force", action="store_true", help="rerun even if a cached result exists")
    p.add_argument("--timeout", type=float, default=None, help="seconds before the run is killed")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress output")
    p.add_argument("--strict", action="store_true",
                   help="refuse settings predicted unstable or inaccurate (dt against the "
                        "Hertz contact time, gas Courant number, ...) instead of warning")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="render, run and store one case of a scene")
    p.add_argument("scene", help="scene name (collision, bed, ...)")
    p.add_argument("--profile", default=None, help="smoke, quick or paper")
    p.add_argument("--out", type=Path, default=Path("runs"), help="folder for the case")
    p.add_argument("--render-only", action="store_true",
                   help="write the case (with its Allrun) and stop")
    add_case_options(p)
    from dpmval.execution import add_executor_options
    from dpmval.lock import add_wait_option

    add_executor_options(p)
    add_wait_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.execution import get_executor, run_case
    from dpmval.lock import hold_folder
    from dpmval.params import parse_assignments
    from dpmval.scenes import get_scene

    scene = get_scene(args.scene)
    overrides = parse_assignments(args.assignments)
    if args.np is not None and "np" in scene.spec:
        overrides["np"] = args.np
    params = scene.resolve(overrides, profile=args.profile)
    np_ranks = int(params.get("np", 1))
    case_dir = args.out / f"{scene.name}-{args.profile or 'custom'}"
    hold_folder(case_dir, wait=args.wait_lock)  # one dpmval per case, until we return
    if args.render_only:
        scene.render(params, case_dir)
        print(f"rendered {case_dir} (run it with {case_dir}/Allrun)")
        return 0
    result = run_case(get_executor(args), scene, params, case_dir, np=np_ranks,
                      force=args.force, timeout=args.timeout, strict=args.strict)
    shown = {k: v for k, v in result.items() if k not in ("arrays", "parameters")}
    print(json.dumps(shown, indent=2, default=str))
    return 0
