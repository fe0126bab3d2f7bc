"""``dpmval refdem verify|pack|bench|pour``: the reference DEM on its own.

``reference`` stores DPMFoam's traces of the 37 paper cases for the agreement test;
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

from dpmval.outdir import check_parent_writable, check_writable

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
    k.add_argument("--alpha", type=float, default=None, help="pair dashpot alpha "
                   "(default: from e = 0.97, the bed scene's; only enters the cache key: "
                   "settling damps harder anyway)")
    k.add_argument("--wall-alpha", type=float, default=None,
                   help="wall dashpot alpha (default: from e = 0.97, as the bed scene)")
    k.add_argument("--mu", type=float, default=0.1)
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--out", type=Path, default=Path("packing.npy"))
    k.set_defaults(func=run_pack)
    b = s.add_parser("bench", help="37 paper collisions and bed collision throughput")
    b.add_argument("--packing", type=Path, help="settled bed (.npy from `refdem pack`); "
                   "without it one is settled first (about a minute)")
    b.add_argument("--steps", type=int, default=20, help="fluid steps of 2e-5 s on the bed")
    b.set_defaults(func=run_bench)
    f = s.add_parser("reference", help="store DPMFoam's traces of the 37 paper cases "
                     "(the refdem agreement test's data; runs the collision scene)")
    f.add_argument("--out", type=Path, default=None,
                   help="npz to write (default: tests/data/refdem_dpmfoam_traces.npz)")
    from dpmval.execution import add_executor_options

    add_executor_options(f)
    f.set_defaults(func=run_reference)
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
    """Settle (or fetch from the cache) a packing; the keyword arguments are built as the
    bed scene's ``packing=settled`` builds them, so its default bed reuses this entry."""
    check_parent_writable(args.out)
    from dpmval.physics import alpha_from_restitution
    from dpmval.refdem.packing import cached_settle_packing

    kwargs = {"n": args.n, "d": args.d, "rho": args.rho, "box_min": tuple(args.box_min),
              "box_max": tuple(args.box_max), "E": args.E, "nu": args.nu,
              "alpha": (alpha_from_restitution(0.97) if args.alpha is None
                        else args.alpha),
              "mu": args.mu, "wall_E": 1e8, "wall_nu": 0.23,
              "wall_alpha": (alpha_from_restitution(0.97) if args.wall_alpha is None
                             else args.wall_alpha),
              "wall_mu": 0.09, "g": 9.81}
    if args.seed:
        kwargs["seed"] = args.seed
    t0 = time.perf_counter()
    x, rec = cached_settle_packing(log=print, **kwargs)
    np.save(args.out, x)
    how = (f"cached ({time.perf_counter() - t0:.2f} s); settled originally in "
           if rec["cached"] else "settled in ")
    print(f"{args.n} particles {how}{rec.get('cpu_s', float('nan')):.1f} s CPU "
          f"({rec.get('wall_s', float('nan')):.1f} s wall) -> {args.out}; bed height "
          f"{rec['height_m'] * 1000:.2f} mm, solid fraction {rec['phi']:.4f} "
          f"[key {rec['key'][:12]}]")
    return 0


def bench_collisions(repeat: int = 3) -> float:
    """Best wall time of all 37 paper cases (JIT warmed first)."""
    from dpmval.execution.refdem import paper_cases, run_collision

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


def run_reference(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_parent_writable(args.out)
    from dpmval.execution import get_executor
    from dpmval.refdem.reference import REFERENCE_NPZ
    from dpmval.suites.refdem_reference import write_reference

    args.progress = False
    res = write_reference(args.out or REFERENCE_NPZ, executor=get_executor(args))
    print(f"{res['cases']} DPMFoam traces -> {res['path']} ({res['bytes'] / 1e3:.0f} kB)")
    return 0


POUR_TOL = 0.01  # DPMFoam vs refdem: settled height and solid fraction within 1 %


def pour_both(n: int, out: Path, *, end_time: float | None = None,
              backends: tuple[str, ...] = ("openfoam", "refdem"), force: bool = False,
              cache=None, ensemble: int = 0, executor=None) -> dict[str, dict]:
    """Run the pour scene on each backend (cached; through ``executor``, by default in
    this thread) and write the comparison to ``out``: pour.csv (one row per backend,
    with the relative differences), ke_curves.csv (KE per step, both backends side by
    side) and ke_decay.png (the overlaid curves)."""
    import pandas as pd

    from dpmval.execution import CaseJob
    from dpmval.execution.local import LocalExecutor
    from dpmval.scenes.pour import PourScene, pour_measures

    scene = PourScene()
    over = {"n": n} | ({} if end_time is None else {"end_time": end_time})
    params = scene.resolve(over)
    out.mkdir(parents=True, exist_ok=True)
    executor = (executor or LocalExecutor(progress=False)).using(cache)
    jobs = [CaseJob(scene.name, params, out / "cases" / b, backend=b, force=force)
            for b in backends]
    res = dict(zip(backends, executor.run(jobs), strict=True))
    for r in res.values():  # measures from the stored positions: older entries lack some
        r.update(pour_measures(r["arrays"]["x"]))
    keys = ("n", "height_m", "phi", "z_mean_m", "ke_peak_J", "t_ke_peak_s", "t_settled_s",
            "ke_final_J", "substeps", "cpu_s", "wall_s", "cached", "key")
    rows = pd.DataFrame([{"backend": b} | {k: r.get(k) for k in keys}
                         for b, r in res.items()])
    if len(backends) == 2:
        a, b = (res[k] for k in backends)
        for k in ("height_m", "phi", "z_mean_m"):
            rows[f"{k}_rel_diff"] = (b[k] - a[k]) / a[k]
    rows.to_csv(out / "pour.csv", index=False)
    curves = pd.DataFrame({"t_s": res[backends[0]]["arrays"]["t"]})
    for b, r in res.items():
        if len(r["arrays"]["t"]) != len(curves) or not np.allclose(r["arrays"]["t"],
                                                                   curves["t_s"]):
            raise RuntimeError(f"pour: {b} sampled different steps")
        curves[f"ke_linear_{b}_J"] = r["arrays"]["ke_linear"]
        curves[f"ke_rotational_{b}_J"] = r["arrays"]["ke_rotational"]
        curves[f"subcycles_{b}"] = r["arrays"]["subcycles"]
    curves.to_csv(out / "ke_curves.csv", index=False, float_format="%.9g")
    _pour_figure(curves, res, out / "ke_decay.png")
    if ensemble > 0:
        pour_ensemble(params, ensemble).to_csv(out / "pour_ensemble.csv", index=False)
    return res


def pour_ensemble(params: dict, k: int, sigma: float = 1e-13):
    """k refdem pours from the scene's lattice plus N(0, sigma) m: the settled bed's
    spread from round-off alone (the pour is chaotic once the spheres touch)."""
    import pandas as pd

    from dpmval.refdem.pour import pour, pour_initial
    from dpmval.scenes.pour import pour_measures

    x0 = pour_initial(params["n"], params["seed"])
    rng = np.random.default_rng(1)
    rows = []
    for i in range(k):
        r = pour(end_time=params["end_time"], dt=params["dt"],
                 x0=x0 + rng.normal(0.0, sigma, x0.shape))
        rows.append({"member": i, "sigma_m": sigma, **pour_measures(r["x"]),
                     "cpu_s": r["cpu_seconds"]})
    return pd.DataFrame(rows)


def _pour_figure(curves, res: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = {"openfoam": "DPMFoam v1912", "refdem": "refdem"}
    styles = {"openfoam": {"lw": 2.2, "alpha": 0.6}, "refdem": {"lw": 1.0, "ls": "--"}}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b, r in res.items():
        label = (f"{names.get(b, b)}: h = {r['height_m'] * 1e3:.2f} mm, "
                 f"phi = {r['phi']:.4f}")
        ax.semilogy(curves["t_s"], curves[f"ke_linear_{b}_J"], label=label + " (linear)",
                    **styles.get(b, {}))
        ax.semilogy(curves["t_s"], curves[f"ke_rotational_{b}_J"], label="  rotational",
                    **styles.get(b, {}))
    peak = max(float(np.nanmax(curves[f"ke_linear_{b}_J"])) for b in res)
    ax.set_ylim(peak * 1e-9, peak * 3)  # rotational KE starts at 0: keep 9 decades
    n = next(iter(res.values()))["n"]
    ax.set_title(f"Pour of {n} spheres into a closed box (no fluid): kinetic energy",
                 fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("kinetic energy [J]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run_pour(args: argparse.Namespace) -> int:
    """Pour on one or both backends; with both, exit 1 if height or fraction differ > 1 %."""
    check_writable(args.out)
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    from dpmval.execution import get_executor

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
        a, b = res["openfoam"], res["refdem"]
        rel = {k: (b[k] - a[k]) / a[k] for k in ("height_m", "phi", "z_mean_m")}
        worst = max(abs(rel["height_m"]), abs(rel["phi"]))
        print(f"refdem vs DPMFoam: height {rel['height_m']:+.2%}, solid fraction "
              f"{rel['phi']:+.2%}, mean centre height {rel['z_mean_m']:+.2%} "
              f"(bound {POUR_TOL:.0%} on height and fraction)")
    if args.ensemble:
        import pandas as pd

        ens = pd.read_csv(args.out / "pour_ensemble.csv")
        print(f"refdem round-off ensemble ({len(ens)} runs, start +- 1e-13 m): height "
              f"{ens.height_m.min() * 1e3:.3f}-{ens.height_m.max() * 1e3:.3f} mm, solid "
              f"fraction {ens.phi.min():.4f}-{ens.phi.max():.4f}, mean centre height "
              f"{ens.z_mean_m.min() * 1e3:.3f}-{ens.z_mean_m.max() * 1e3:.3f} mm")
    if worst > POUR_TOL:
        return 1
    return 0
