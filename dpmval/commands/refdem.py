"""``dpmval refdem verify|pack|bench|pour``: the reference DEM on its own.

``verify`` prints the analytic checks side by side (exit 1 if one misses its tolerance);
``pack`` settles a packing for the bed scenes; ``bench`` times the 37 paper collisions
and the collision throughput on a settled bed; ``pour`` pours ~1000 particles into a box
and writes the settled height, packing fraction and KE decay curve.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

GOLDSCHMIDT = {"n": 24750, "box_min": (-0.0075, -0.075, 0.0), "box_max": (0.0075, 0.075, 0.45)}
DPMFOAM_THROUGHPUT = 1.8e5  # particle-substeps/s, DPMFoam's collision cost on the bed


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.replace("(", "").replace(")", "").split(","))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("refdem", help="the reference soft-sphere DEM (OpenFOAM's contact "
                                      "models, no CFD)")
    s = p.add_subparsers(dest="refdem_command", metavar="ACTION")
    v = s.add_parser("verify", help="analytic checks, refdem vs closed form")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=run_verify)
    k = s.add_parser("pack", help="settle a packing in a box (default: the Goldschmidt bed)")
    k.add_argument("--n", type=int, default=GOLDSCHMIDT["n"])
    k.add_argument("--d", type=float, default=0.0025)
    k.add_argument("--rho", type=float, default=2526.0)
    k.add_argument("--box-min", type=_floats, default=GOLDSCHMIDT["box_min"])
    k.add_argument("--box-max", type=_floats, default=GOLDSCHMIDT["box_max"])
    k.add_argument("--E", type=float, default=1e8)
    k.add_argument("--nu", type=float, default=0.35)
    k.add_argument("--alpha", type=float, default=0.02)
    k.add_argument("--mu", type=float, default=0.1)
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--out", type=Path, default=Path("packing.npy"))
    k.set_defaults(func=run_pack)
    b = s.add_parser("bench", help="37 paper collisions and bed collision throughput")
    b.add_argument("--packing", type=Path, help="settled bed (.npy from `refdem pack`); "
                   "without it one is settled first (about a minute)")
    b.add_argument("--steps", type=int, default=20, help="fluid steps of 2e-5 s on the bed")
    b.set_defaults(func=run_bench)
    r = s.add_parser("pour", help="pour particles into a box; height, packing, KE curve")
    r.add_argument("--n", type=int, default=1000)
    r.add_argument("--out", type=Path, default=Path("refdem_pour.csv"))
    r.set_defaults(func=run_pour)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def run_verify(args: argparse.Namespace) -> int:
    from dpmval.refdem.verify import run_all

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
    from dpmval.refdem.packing import bed_height, packing_fraction, settle_packing

    t0 = time.perf_counter()
    x = settle_packing(args.n, args.d, args.rho, args.box_min, args.box_max, args.E,
                       args.nu, args.alpha, args.mu, seed=args.seed, log=print)
    np.save(args.out, x)
    print(f"{args.n} particles settled in {time.perf_counter() - t0:.1f} s -> {args.out}; "
          f"bed height {bed_height(x, args.d) * 1000:.2f} mm, solid fraction "
          f"{packing_fraction(x, args.d, args.box_min, args.box_max):.4f}")
    return 0


def bench_collisions(repeat: int = 3) -> float:
    """Best wall time of all 37 paper cases (JIT warmed first)."""
    from dpmval.refdem.backend import run_collision
    from dpmval.refdem.cases import paper_cases

    cases = paper_cases()
    run_collision(cases[1]["params"])
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for c in cases.values():
            run_collision(c["params"])
        best = min(best, time.perf_counter() - t0)
    return best


def bench_bed(x: np.ndarray, steps: int = 20, dt: float = 2e-5) -> dict[str, float]:
    """Particle-substeps per second of the Goldschmidt bed at rest under gravity."""
    from dpmval.refdem.contact import pair_material, wall_material
    from dpmval.refdem.integrate import DemSystem, Material
    from dpmval.refdem.packing import box_planes

    n = len(x)
    mat = Material(np.array(pair_material(1e8, 0.35, 0.02, 1.5, 0.1, 0.0, 12.0)),
                   np.array(wall_material(1e8, 0.35, 1e8, 0.23, 0.01, 1.5, 0.09, 0.0, 12.0)))
    sysm = DemSystem(x=x, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), d=np.full(n, 0.0025),
                     rho=np.full(n, 2526.0), material=mat,
                     planes=box_planes(GOLDSCHMIDT["box_min"], GOLDSCHMIDT["box_max"]),
                     gravity=(0.0, 0.0, -9.81))
    sysm.step(dt, 2)  # JIT + first list build
    s0 = sysm.substeps
    t0 = time.perf_counter()
    c0 = time.process_time()  # CPU time: the machine is shared, wall time over-counts
    _, nsub = sysm.step(dt, steps)
    sec = time.perf_counter() - t0
    cpu = time.process_time() - c0
    rate = n * (sysm.substeps - s0) / cpu
    return {"particles": n, "substeps": sysm.substeps - s0, "seconds": sec,
            "cpu_seconds": cpu, "mean_subcycles": float(nsub.mean()),
            "particle_substeps_per_s": rate,
            "particle_substeps_per_wall_s": n * (sysm.substeps - s0) / sec,
            "ratio_vs_dpmfoam": rate / DPMFOAM_THROUGHPUT}


def run_bench(args: argparse.Namespace) -> int:
    from dpmval.refdem.packing import settle_packing

    t37 = bench_collisions()
    print(f"37 paper collision cases on refdem: {t37:.3f} s (warm JIT)")
    if args.packing:
        x = np.load(args.packing)
    else:
        g = GOLDSCHMIDT
        x = settle_packing(g["n"], 0.0025, 2526.0, g["box_min"], g["box_max"])
    res = bench_bed(x, args.steps)
    print(f"bed: {res['particles']} particles, {res['substeps']} sub-cycles "
          f"(mean {res['mean_subcycles']:.1f} per 2e-5 s step) in {res['cpu_seconds']:.2f} s "
          f"CPU ({res['seconds']:.2f} s wall) = {res['particle_substeps_per_s']:.3g} "
          f"particle-substeps per CPU second on one core "
          f"({res['particle_substeps_per_wall_s']:.3g} per wall second); "
          f"{res['ratio_vs_dpmfoam']:.1f}x DPMFoam's {DPMFOAM_THROUGHPUT:.2g}")
    return 0


def run_pour(args: argparse.Namespace) -> int:
    from dpmval.refdem.pour import pour

    res = pour(args.n)
    res["curve"].to_csv(args.out, index=False)
    print(f"{args.n} particles poured: bed height {res['height'] * 1000:.3f} mm, solid "
          f"fraction {res['phi']:.4f}, {res['seconds']:.1f} s; KE curve -> {args.out}")
    return 0
