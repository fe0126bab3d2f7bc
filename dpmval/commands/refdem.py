"""``dpmval refdem verify|pack|bench|reference|pour``: the reference DEM on its own.

``verify`` prints the analytic checks side by side (exit 1 if one misses its tolerance);
``pack`` settles a packing for the bed scenes (:mod:`dpmval.suites.packing`); ``bench``
times the 37 paper collisions and the collision throughput on a settled bed, DPMFoam's
measured beside it in the same run (:mod:`dpmval.bench.refdem`); ``reference`` stores
DPMFoam's traces of the 37 paper cases for the agreement test; ``pour`` pours ~1000
particles into a box on refdem and/or DPMFoam (:mod:`dpmval.suites.pour`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from dpmval.bench.refdem import bed_lines, bench_bed, goldschmidt_packing, time_paper_cases
from dpmval.execution import add_executor_options, get_executor
from dpmval.outdir import check_parent_writable, check_writable
from dpmval.refdem.reference import REFERENCE_NPZ
from dpmval.refdem.verify import run_all
from dpmval.suites.packing import BED_DEFAULTS, GOLDSCHMIDT, settle_bed_packing
from dpmval.suites.pour import POUR_TOL, ensemble_summary, pour_both, relative_differences
from dpmval.suites.refdem_reference import write_reference


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.replace("(", "").replace(")", "").split(","))


def add_args(p: argparse.ArgumentParser) -> None:
    s = p.add_subparsers(dest="refdem_command", metavar="ACTION")
    v = s.add_parser("verify", help="analytic checks, refdem vs closed form")
    v.add_argument("--json", action="store_true")
    bed = BED_DEFAULTS
    k = s.add_parser("pack", help="settle a packing in a box (default: the Goldschmidt bed)")
    k.add_argument("--n", type=int, default=GOLDSCHMIDT["n"])
    k.add_argument("--d", type=float, default=bed["particle_diameter"])
    k.add_argument("--rho", type=float, default=bed["particle_density"])
    k.add_argument("--box-min", type=_floats, default=GOLDSCHMIDT["box_min"])
    k.add_argument("--box-max", type=_floats, default=GOLDSCHMIDT["box_max"])
    k.add_argument("--E", type=float, default=bed["youngs_modulus"])
    k.add_argument("--nu", type=float, default=bed["poisson_ratio"])
    k.add_argument("--alpha", type=float, default=None, help="pair dashpot alpha "
                   "(default: from e = 0.97, the bed scene's; only enters the cache key: "
                   "settling damps harder anyway)")
    k.add_argument("--wall-alpha", type=float, default=None,
                   help="wall dashpot alpha (default: from e = 0.97, as the bed scene)")
    k.add_argument("--mu", type=float, default=bed["friction"])
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--out", type=Path, default=Path("packing.npy"))
    b = s.add_parser("bench", help="37 paper collisions and bed collision throughput "
                     "(refdem and DPMFoam, measured side by side)")
    b.add_argument("--packing", type=Path, help="settled bed (.npy from `refdem pack`); "
                   "without it one is settled first (about a minute)")
    b.add_argument("--steps", type=int, default=20, help="fluid steps of 2e-5 s on the bed")
    f = s.add_parser("reference", help="store DPMFoam's traces of the 37 paper cases "
                     "(the refdem agreement test's data; runs the collision scene)")
    f.add_argument("--out", type=Path, default=None,
                   help="npz to write (default: tests/data/refdem_dpmfoam_traces.npz)")
    add_executor_options(f)
    r = s.add_parser("pour", help="pour particles into a box; height, packing, KE curve "
                     "(refdem, DPMFoam or both, through the pour scene and its cache)")
    r.add_argument("--n", type=int, default=1000)
    r.add_argument("--end-time", type=float, default=None, help="simulated time [s] "
                   "(default: the pour scene's 0.4 s)")
    r.add_argument("--backend", choices=("refdem", "openfoam", "both"), default="refdem")
    r.add_argument("--force", action="store_true", help="rerun even if cached")
    r.add_argument("--ensemble", type=int, default=0, metavar="K",
                   help="also run K refdem pours from the lattice perturbed by 1e-13 m: "
                   "the spread round-off alone gives the settled bed (pour_ensemble.csv)")
    r.add_argument("--out", type=Path, default=Path("results/refdem/pour"),
                   help="folder for pour.csv (height, fraction per backend), "
                   "ke_curves.csv and ke_decay.png")
    add_executor_options(r)
    p.set_defaults(refdem_help=p.print_help)


def run(args: argparse.Namespace) -> int:
    actions = {"verify": run_verify, "pack": run_pack, "bench": run_bench,
               "reference": run_reference, "pour": run_pour}
    if args.refdem_command is None:
        args.refdem_help()
        return 2
    return actions[args.refdem_command](args)


def run_verify(args: argparse.Namespace) -> int:
    rows = run_all()
    if args.json:
        print(json.dumps([r.row() for r in rows], indent=2))
    else:
        print(f"{'check':18s} {'quantity':58s} {'refdem':>13s} {'analytic':>13s} "
              f"{'rel err':>9s} {'tol':>7s}")
        for r in rows:
            print(f"{r.check:18s} {r.quantity:58s} {r.refdem:13.7g} {r.analytic:13.7g} "
                  f"{r.rel_err:9.2e} {r.tol:7.0e} {'ok' if r.ok else 'FAIL'}")
    return 0 if all(r.ok for r in rows) else 1


def run_pack(args: argparse.Namespace) -> int:
    """Settle (or fetch from the cache) a packing; the bed scene's default bed reuses it."""
    check_parent_writable(args.out)
    t0 = time.perf_counter()
    x, rec = settle_bed_packing(n=args.n, d=args.d, rho=args.rho, box_min=args.box_min,
                                box_max=args.box_max, E=args.E, nu=args.nu, mu=args.mu,
                                alpha=args.alpha, wall_alpha=args.wall_alpha,
                                seed=args.seed, log=print)
    np.save(args.out, x)
    how = (f"cached ({time.perf_counter() - t0:.2f} s); settled originally in "
           if rec["cached"] else "settled in ")
    print(f"{args.n} particles {how}{rec.get('cpu_s', float('nan')):.1f} s CPU "
          f"({rec.get('wall_s', float('nan')):.1f} s wall) -> {args.out}; bed height "
          f"{rec['height_m'] * 1000:.2f} mm, solid fraction {rec['phi']:.4f} "
          f"[key {rec['key'][:12]}]")
    return 0


def run_bench(args: argparse.Namespace) -> int:
    t37 = time_paper_cases()
    print(f"37 paper collision cases on refdem: {t37:.3f} s (warm JIT)")
    print("\n".join(bed_lines(bench_bed(goldschmidt_packing(args.packing), args.steps))))
    return 0


def run_reference(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_parent_writable(args.out)
    args.progress = False
    res = write_reference(args.out or REFERENCE_NPZ, executor=get_executor(args))
    print(f"{res['cases']} DPMFoam traces -> {res['path']} ({res['bytes'] / 1e3:.0f} kB)")
    return 0


def run_pour(args: argparse.Namespace) -> int:
    """Pour on one or both backends; with both, exit 1 if height or fraction differ > 1 %."""
    check_writable(args.out)
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    args.progress = False
    res = pour_both(args.n, args.out, end_time=args.end_time, backends=backends,
                    force=args.force, ensemble=args.ensemble, executor=get_executor(args))
    for b, r in res.items():
        print(f"{b:8s}: {r['n']} spheres, bed height {r['height_m'] * 1e3:.3f} mm, solid "
              f"fraction {r['phi']:.4f}, mean centre height {r['z_mean_m'] * 1e3:.3f} mm, "
              f"settled (KE < 1e-4 peak) at {r['t_settled_s']:.3f} s;"
              f" {r['cpu_s']:.1f} s CPU, {r['wall_s']:.1f} s wall"
              + (" (cached)" if r.get("cached") else ""))
    print(f"-> {args.out / 'pour.csv'}, {args.out / 'ke_curves.csv'}, "
          f"{args.out / 'ke_decay.png'}")
    worst = 0.0
    if len(res) == 2:
        rel = relative_differences(res)
        worst = max(abs(rel["height_m"]), abs(rel["phi"]))
        print(f"refdem vs DPMFoam: height {rel['height_m']:+.2%}, solid "
              f"fraction {rel['phi']:+.2%}, mean centre height {rel['z_mean_m']:+.2%} "
              f"(bound {POUR_TOL:.0%} on height and fraction)")
    if args.ensemble:
        print(ensemble_summary(args.out))
    return 1 if worst > POUR_TOL else 0
