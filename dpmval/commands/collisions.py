"""``dpmval collisions``: paper cases 1–37 (Tables 1–2), checked against their bounds.

Writes ``DIR/collisions.csv`` (one row per case and backend), ``DIR/checks.csv``,
``DIR/force_time.csv`` and the Fig. 5 analogues ``DIR/fig5a_no_cohesion.png`` /
``DIR/fig5b_cohesion.png``. Cases run concurrently (each is a separate small DPMFoam)
and go through :func:`dpmval.execution.execute`, so an unchanged case is a cache hit.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import logging
import time
from pathlib import Path
from typing import Any

from dpmval.outdir import check_writable

log = logging.getLogger(__name__)

ROW_FIELDS = (
    "case", "table", "backend", "key", "impulse_Ns", "impulse_theory_Ns",
    "impulse_error_pct", "paper_impulse_Ns", "paper_impulse_theory_Ns",
    "impulse_vs_paper_pct", "interp_max_m", "paper_interp_max_m", "interp_vs_paper_pct",
    "e_estimated", "paper_e_estimated", "t_collision_s", "paper_t_collision_s",
    "peak_force_N", "impulse_total_Ns", "impulse_tangential_Ns", "impulse_momentum_Ns",
    "paper_impulse_error_pct", "e_normal",
    "rebound_angle_deg", "spin1_rad_s", "contact_samples",
    # friction (collision_oblique.oblique_fields): J_t against rigid-body theory
    "regime", "psi1", "psi2", "jt_Ns", "jt_theory_Ns", "jt_error_pct", "spin1_axial_rad_s",
    "spin1_theory_rad_s", "et_centre", "beta_contact", "rebound_angle_theory_deg",
    "vn_in_m_s", "slip_in_m_s", "hertz_t_contact_s", "wall_s",
    "cached", "checks_passed", "failed_checks",
)


def annotate(case: Any, result: dict[str, Any], backend: str) -> dict[str, Any]:
    """Add the paper's values for ``case``, the deviations from them and the checks."""
    result = dict(result)
    result.update(case=case.case, table=case.table, backend=backend,
                  paper_impulse_Ns=case.paper["impulse_Ns"],
                  paper_impulse_theory_Ns=case.paper["impulse_theory_Ns"],
                  paper_interp_max_m=case.paper["interp_max_m"],
                  paper_e_estimated=case.paper["e_estimated"],
                  paper_t_collision_s=case.paper["t_collision_s"])
    result["paper_impulse_error_pct"] = 100 * (result["impulse_Ns"]
                                               / case.paper["impulse_theory_Ns"] - 1)
    result["impulse_vs_paper_pct"] = 100 * (result["impulse_Ns"] / case.paper["impulse_Ns"] - 1)
    result["interp_vs_paper_pct"] = 100 * (result["interp_max_m"]
                                           / case.paper["interp_max_m"] - 1)
    result["check_results"] = [c.evaluate(result) for c in case.checks]
    failed = [c["check"] for c in result["check_results"] if not c["passed"]]
    result["checks_passed"] = not failed
    result["failed_checks"] = ";".join(failed)
    return result


def run_suite(numbers: list[int], out_dir: Path, *, backends: tuple[str, ...] = ("openfoam",),
              force: bool = False, executor: Any = None,
              approach_speed: float | None = None, cache: Any = None) -> list[dict[str, Any]]:
    """Run (or fetch from the cache) every case and write the CSVs and figures.

    Cases go to ``executor`` (default: concurrently on this machine's cores; SLURM with
    ``--executor slurm``). The outputs are rewritten only when a result changed (their
    digest is kept in ``DIR/.outputs-digest``): redrawing two figures would otherwise
    dominate a warm run.
    """
    from dpmval.execution import CaseJob
    from dpmval.execution.local import LocalExecutor
    from dpmval.scenes.collision import CollisionScene
    from dpmval.scenes.paper_cases import PAPER_FIT_SPEED, load_cases

    cases = load_cases(approach_speed=approach_speed or PAPER_FIT_SPEED)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    executor = executor or LocalExecutor(cache=cache, progress=False)
    scene = CollisionScene()
    tasks = [(cases[n], b) for n in numbers for b in backends]
    jobs = [CaseJob("collision", scene.resolve(c.params),
                    out_dir / "cases" / f"case{c.case:02d}-{b}", backend=b, force=force,
                    label=f"case{c.case:02d}-{b}")
            for c, b in tasks]
    t0 = time.monotonic()
    raw = executor.run(jobs)
    results = [annotate(c, r, b) for (c, b), r in zip(tasks, raw, strict=True)]
    log.info("%d case runs in %.2f s (%s)", len(results), time.monotonic() - t0,
             type(executor).__name__)
    digest = hashlib.sha256(json.dumps(
        [(r["case"], r["backend"], r["key"], r["checks_passed"])
         for r in results]).encode()).hexdigest()
    stamp = out_dir / ".outputs-digest"
    outputs = ("collisions.csv", "checks.csv", "force_time.csv")
    fresh = all(not r.get("cached") for r in results)
    if (fresh or not stamp.is_file() or stamp.read_text() != digest
            or not all((out_dir / n).is_file() for n in outputs)):
        write_outputs(results, out_dir)
        stamp.write_text(digest)
    return results


def write_outputs(results: list[dict[str, Any]], out_dir: Path) -> None:
    """collisions.csv, checks.csv, force_time.csv and the two Fig. 5 analogues."""
    from dpmval.metrics.collision import force_curve
    from dpmval.metrics.trace import CollisionTrace

    with open(out_dir / "collisions.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=ROW_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in results:
            w.writerow({k: r.get(k) for k in ROW_FIELDS})
    with open(out_dir / "checks.csv", "w", newline="") as fh:
        fields = ("case", "backend", "check", "metric", "value", "reference", "diff_pct",
                  "tol_pct", "kind", "passed")
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in results:
            for c in r["check_results"]:
                w.writerow({"case": r["case"], "backend": r["backend"], **c})
    curves: dict[tuple[int, str], dict[str, Any]] = {}
    with open(out_dir / "force_time.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("case", "backend", "t_s", "force_N", "normal_force_N", "overlap_m"))
        for r in results:
            if "arrays" not in r:
                continue
            curve = force_curve(CollisionTrace.from_arrays(r["arrays"]))
            curves[(r["case"], r["backend"])] = curve
            for row in zip(curve["t_s"], curve["force_N"], curve["normal_force_N"],
                           curve["overlap_m"], strict=True):
                w.writerow((r["case"], r["backend"], *(f"{v:.9g}" for v in row)))
    _figures(results, curves, out_dir)


def _figures(results: list[dict[str, Any]], curves: dict, out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {"fig5a_no_cohesion.png": ("Normal collision, no cohesion", False),
              "fig5b_cohesion.png": ("Normal collision, with cohesion", True)}
    for name, (title, cohesive) in groups.items():
        sel = [r for r in results if r["table"] == 1
               and (r["parameters"]["cohesion_energy_density"] > 0) == cohesive
               and (r["case"], r["backend"]) in curves]
        if not sel:
            continue
        moduli = sorted({r["parameters"]["youngs_modulus"] for r in sel})
        fig, axes = plt.subplots(1, len(moduli), figsize=(4.2 * len(moduli), 4.2),
                                 squeeze=False)
        for ax, modulus in zip(axes[0], moduli, strict=True):
            for r in (r for r in sel if r["parameters"]["youngs_modulus"] == modulus):
                c = curves[(r["case"], r["backend"])]
                p = r["parameters"]
                label = (f"{r['case']}: dt={p['dt']:g}, CRS={p['collision_resolution_steps']}"
                         + (f", CED={p['cohesion_energy_density']:g}" if cohesive else "")
                         + ("" if r["backend"] == "openfoam" else f" [{r['backend']}]"))
                ax.plot(c["t_s"] * 1e6, c["normal_force_N"], marker=".", ms=3, lw=1,
                        label=label)
            ax.set_title(f"E = {modulus:g} Pa", fontsize=10)
            ax.set_xlabel("time from first contact sample [µs]")
            ax.set_xlim(left=-0.1 * max(r["hertz_t_contact_s"] for r in sel
                                        if r["parameters"]["youngs_modulus"] == modulus)
                        * 1e6)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("normal contact force on particle 1 [N]")
        fig.suptitle(title + " (DPMFoam samples, one per time step)", fontsize=11)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=130)
        plt.close(fig)


def summary(results: list[dict[str, Any]]) -> str:
    lines = [f"{'case':>4} {'backend':>8} {'impulse':>11} {'err%':>7} {'vs paper%':>9} "
             f"{'interp':>10} {'vs paper%':>9} {'e':>8} {'t_coll':>9} {'wall_s':>6} ok"]
    for r in results:
        lines.append(
            f"{r['case']:>4} {r['backend']:>8} {r['impulse_Ns']:11.5g} "
            f"{r['impulse_error_pct']:7.2f} {r['impulse_vs_paper_pct']:9.2f} "
            f"{r['interp_max_m']:10.4g} {r['interp_vs_paper_pct']:9.2f} "
            f"{r['e_estimated']:8.5f} {r['t_collision_s']:9.3g} {r['wall_s']:6.2f} "
            + ("yes" if r["checks_passed"] else "NO " + r["failed_checks"]))
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    from dpmval.execution import add_executor_options
    from dpmval.lock import add_wait_option

    p = sub.add_parser("collisions", help="paper cases 1-37 (Tables 1-2) with their checks")
    p.add_argument("--cases", default="1-37", help="case numbers/ranges, e.g. 1-37 or 1,14,26")
    p.add_argument("--out", type=Path, default=Path("results/collisions"))
    p.add_argument("--backend", choices=("openfoam", "refdem", "both"), default="openfoam")
    p.add_argument("--force", action="store_true", help="rerun even if cached")
    p.add_argument("--approach-speed", type=float, default=None,
                   help="speed of each sphere [m/s] (default 0.9932, what the paper's "
                   "numbers imply; 1 = as the paper states)")
    add_executor_options(p)
    add_wait_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out)
    from dpmval.errors import CheckFailed, ParameterError
    from dpmval.execution import get_executor
    from dpmval.lock import hold_folder
    from dpmval.scenes.paper_cases import parse_case_list

    if args.max_cores is not None and args.max_cores < 1:
        raise ParameterError("max-cores", args.max_cores, "an integer >= 1")
    numbers = parse_case_list(args.cases)
    backends = ("openfoam", "refdem") if args.backend == "both" else (args.backend,)
    t0 = time.monotonic()
    if args.approach_speed is not None and not 0 < args.approach_speed < 1e3:
        raise ParameterError("approach-speed", args.approach_speed, "a speed > 0 [m/s]")
    args.progress = False
    hold_folder(args.out, wait=args.wait_lock)  # one dpmval per folder, until we return
    results = run_suite(numbers, args.out, backends=backends, force=args.force,
                        executor=get_executor(args), approach_speed=args.approach_speed)
    print(summary(results))
    print(f"{len(results)} runs in {time.monotonic() - t0:.2f} s; "
          f"wrote {args.out / 'collisions.csv'}")
    failed = [f"{r['case']}/{r['backend']}: {r['failed_checks']}" for r in results
              if not r["checks_passed"]]
    if failed:
        raise CheckFailed("cases outside their bounds: " + ", ".join(failed))
    return 0
