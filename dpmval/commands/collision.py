"""``dpmval collision --set name=value ...``: one impact with any parameters, its metrics.

Parameters are the collision scene's (``dpmval collision --list``); they are checked
before anything is written or run. The result goes through the content-hash cache.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.outdir import check_writable


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("collision", help="one two-body impact (particle-particle or wall)")
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="override a scene parameter (repeatable)")
    p.add_argument("--backend", choices=("openfoam", "refdem", "both"), default="openfoam")
    p.add_argument("--out", type=Path, default=Path("runs/collision"),
                   help="folder for the rendered case(s)")
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--timeout", type=float, default=None, help="seconds before a run is killed")
    p.add_argument("--list", action="store_true", help="list the parameters and exit")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    from dpmval.execution import add_executor_options
    from dpmval.lock import add_wait_option

    add_executor_options(p)
    add_wait_option(p)
    p.set_defaults(func=run)


SHOWN = ("impulse_Ns", "impulse_theory_Ns", "impulse_error_pct", "interp_max_m",
         "hertz_delta_max_m", "e_estimated", "e_input", "e_normal", "t_collision_s",
         "hertz_t_contact_s", "peak_force_N", "hertz_f_max_N", "impulse_tangential_Ns",
         "rebound_angle_deg", "spin1_rad_s", "spin2_rad_s", "samples", "wall_s", "cached",
         "key",
         # friction (collision_oblique.oblique_fields), against rigid-body theory
         "regime", "psi1", "psi2", "jt_Ns", "jt_theory_Ns", "jt_error_pct",
         "spin1_axial_rad_s", "spin1_theory_rad_s", "spin1_error_pct", "et_centre",
         "et_centre_theory", "beta_contact", "beta_contact_theory",
         "rebound_angle_theory_deg")


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.execution import CaseJob, get_executor
    from dpmval.lock import hold_folder
    from dpmval.params import parse_assignments
    from dpmval.scenes.collision import CollisionScene

    scene = CollisionScene()
    if args.list:
        for prm in scene.spec.params:
            print(f"{prm.name:32s} {prm.default!s:22s} {prm.doc} ({prm.allowed()})")
        return 0
    params = scene.resolve(parse_assignments(args.assignments))
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    args.progress = False
    jobs = [CaseJob(scene.name, params, args.out / b, force=args.force, timeout=args.timeout,
                    backend=b) for b in backends]
    hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    for backend, result in zip(backends, get_executor(args).run(jobs), strict=True):
        if args.json:
            print(json.dumps({k: v for k, v in result.items() if k != "arrays"},
                             indent=2, default=str))
            continue
        print(f"[{backend}] {args.out / backend}")
        for k in SHOWN:
            if k in result:
                v = result[k]
                print(f"  {k:24s} {v:.6g}" if isinstance(v, float) else f"  {k:24s} {v}")
    return 0
