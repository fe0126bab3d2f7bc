"""``dpmval ergun``: the pressure drop sweep of paper Fig. 12 (Sect. 4.2.5).

Writes ``DIR/ergun.csv`` (one row per velocity), ``DIR/ergun.png`` (Fig. 12 analogue),
``DIR/fixed_vs_full.csv`` (the fixed-bed proof) and ``DIR/ergun.json`` (setup, Umf, checks).
Exit 1 (check failed) when a check misses its tolerance; the files are written anyway.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import time
from pathlib import Path

log = logging.getLogger(__name__)

CSV_COLUMNS = ("u_m_s", "u_over_umf", "dp_Pa", "dp_std_Pa", "dp_ergun_Pa",
               "dp_bed_weight_Pa", "voidage", "regime", "wall_s",
               # extra columns after the documented ones
               "mode", "dp_sem_Pa", "window_start_s", "window_end_s", "window_n",
               "simulated_s", "bed_height_m", "cached")
TOL_ERGUN, TOL_WEIGHT, TOL_PROOF = 0.05, 0.03, 0.02
ERGUN_BELOW, WEIGHT_ABOVE = 0.6, 1.2  # in multiples of the nominal umf


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ergun", help="pressure drop vs gas velocity (paper Fig. 12)")
    p.add_argument("--profile", choices=("smoke", "test", "quick", "paper"), default="quick",
                   help="smoke = test: the small check the test suite runs")
    p.add_argument("--velocities", type=float, nargs="+", default=None, metavar="U",
                   help="superficial velocities [m/s] (default: the profile's sweep)")
    p.add_argument("--mode", choices=("auto", "fixed", "full"), default="auto",
                   help="fixed-bed or full model per point (auto: fixed below fluidization)")
    p.add_argument("--no-proof", dest="proof", action="store_false",
                   help="skip the fixed-vs-full comparison")
    p.add_argument("--out", type=Path, default=Path("results/ergun"))
    p.add_argument("--runs", type=Path, default=None, help="case folders (default OUT/runs)")
    p.add_argument("--force", action="store_true", help="rerun cached points")
    p.add_argument("--timeout", type=float, default=None)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpmval.errors import CheckFailed

    summary = sweep(args.profile, velocities=args.velocities, mode=args.mode,
                    out=args.out, runs=args.runs, force=args.force, timeout=args.timeout,
                    proof=args.proof)
    failed = [c for c in summary["checks"] if not c["ok"]]
    for c in summary["checks"]:
        print(f"  {'ok  ' if c['ok'] else 'FAIL'} {c['name']}: {c['detail']}")
    print(f"wrote {args.out / 'ergun.csv'}, {args.out / 'ergun.png'}")
    if failed:
        raise CheckFailed("; ".join(f"{c['name']}: {c['detail']}" for c in failed))
    return 0


def sweep(profile: str, *, velocities=None, mode: str = "auto", out: Path,
          runs: Path | None = None, force: bool = False, timeout: float | None = None,
          proof: bool = True) -> dict:
    from dpmval.scenes import ergun as es

    t0 = time.monotonic()
    prof = es.PROFILES[profile]
    out.mkdir(parents=True, exist_ok=True)
    runs = runs or out / "runs"
    setup = es.setup_sweep(prof)
    us = list(velocities) if velocities else [round(f * prof.umf, 6) for f in prof.u_over_umf]
    points = []
    for u in us:
        m = es.choose_mode(setup, u, mode)
        log.info("ergun: u = %.4f m/s (%.2f umf), %s model", u, u / prof.umf, m)
        points.append(es.run_point(setup, u, m, runs, force=force, timeout=timeout))
    proof_row = None
    if proof:
        u = round(prof.proof_u_over_umf * prof.umf, 6)
        fixed = next((p for p in points if p.mode == "fixed" and abs(p.u - u) < 1e-9), None)
        if fixed is None:
            fixed = es.run_point(setup, u, "fixed", runs, force=force, timeout=timeout)
        full = es.run_point(setup, u, "full", runs, end_time=prof.proof_end_time,
                            min_start=prof.proof_min_start, force=force, timeout=timeout)
        proof_row = {"u_m_s": u, "u_over_umf": u / prof.umf,
                     "dp_fixed_Pa": fixed.dp, "dp_fixed_std_Pa": fixed.dp_std,
                     "dp_full_Pa": full.dp, "dp_full_std_Pa": full.dp_std,
                     "rel_diff": fixed.dp / full.dp - 1,
                     "wall_fixed_s": fixed.wall_s, "wall_full_s": full.wall_s,
                     "simulated_fixed_s": fixed.simulated_s,
                     "simulated_full_s": full.simulated_s,
                     "wall_per_sim_s_fixed": fixed.wall_s / fixed.simulated_s,
                     "wall_per_sim_s_full": full.wall_s / full.simulated_s}
    umf = es.estimate_umf(setup, points)
    rows = [_row(setup, p) for p in points]
    write_csv(out / "ergun.csv", rows, CSV_COLUMNS)
    if proof_row:
        write_csv(out / "fixed_vs_full.csv", [proof_row], tuple(proof_row))
    checks = make_checks(setup, rows, proof_row)
    figure(out / "ergun.png", setup, rows, umf)
    summary = {
        "profile": profile, "note": prof.note, "umf_nominal": prof.umf,
        "packing": setup.packed.as_dict(), "voidage_definition":
            "gas volume fraction of the bulk slab (exact sphere caps), Eq. 41's epsilon; "
            "Eq. 40 uses the solids fraction 1 - epsilon with h = N Vp / (A (1 - eps))",
        "dp_bed_weight_Pa": setup.dp_weight, "dp_bed_weight_buoyant_Pa":
            setup.dp_weight_buoyant, "gas_head_removed_Pa":
            setup.bed["gas_density"] * setup.bed["gravity"] * setup.bed["height"],
        "umf": umf, "proof": proof_row, "checks": checks,
        "window_method": points[0].window.method if points else "",
        "bed": {k: v for k, v in setup.bed.items() if k != "positions_file"},
        "positions_file": setup.bed["positions_file"],
        "sweep_wall_s": time.monotonic() - t0,
    }
    (out / "ergun.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def _row(setup, p) -> dict:
    from dpmval.scenes.ergun import regime

    return {"u_m_s": p.u, "u_over_umf": p.u_over_umf, "dp_Pa": p.dp, "dp_std_Pa": p.dp_std,
            "dp_ergun_Pa": float(setup.ergun(p.u)), "dp_bed_weight_Pa": setup.dp_weight,
            "voidage": setup.packed.voidage, "regime": regime(setup, p), "wall_s": p.wall_s,
            "mode": p.mode, "dp_sem_Pa": p.dp_sem, "window_start_s": p.window.start,
            "window_end_s": p.window.end, "window_n": p.window.n,
            "simulated_s": p.simulated_s, "bed_height_m": setup.packed.height,
            "cached": p.cached}


def write_csv(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()
                        if k in columns})


def make_checks(setup, rows: list[dict], proof_row: dict | None) -> list[dict]:
    umf = setup.profile.umf
    checks = []
    for r in rows:
        if r["u_m_s"] < ERGUN_BELOW * umf:
            e = r["dp_Pa"] / r["dp_ergun_Pa"] - 1
            checks.append({"name": f"Ergun at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_ERGUN, "ok": abs(e) <= TOL_ERGUN,
                           "detail": f"dp {r['dp_Pa']:.2f} Pa vs Ergun "
                                     f"{r['dp_ergun_Pa']:.2f} Pa ({e:+.1%}, tol "
                                     f"{TOL_ERGUN:.0%})"})
        elif r["u_m_s"] > WEIGHT_ABOVE * umf:
            e = r["dp_Pa"] / r["dp_bed_weight_Pa"] - 1
            checks.append({"name": f"bed weight at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_WEIGHT, "ok": abs(e) <= TOL_WEIGHT,
                           "detail": f"dp {r['dp_Pa']:.1f} +- {r['dp_sem_Pa']:.1f} (sem) Pa "
                                     f"vs weight {r['dp_bed_weight_Pa']:.1f} Pa ({e:+.1%}, "
                                     f"tol {TOL_WEIGHT:.0%})"})
    if proof_row:
        e = proof_row["rel_diff"]
        checks.append({"name": f"fixed vs full at u = {proof_row['u_m_s']:.4g} m/s",
                       "value": e, "tolerance": TOL_PROOF, "ok": abs(e) <= TOL_PROOF,
                       "detail": f"fixed {proof_row['dp_fixed_Pa']:.2f} Pa "
                                 f"({proof_row['wall_fixed_s']:.1f} s wall) vs full "
                                 f"{proof_row['dp_full_Pa']:.2f} Pa "
                                 f"({proof_row['wall_full_s']:.1f} s wall), {e:+.2%}"})
    return checks


def figure(path: Path, setup, rows: list[dict], umf: dict) -> None:
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    u_max = max([r["u_m_s"] for r in rows] + [2.0 * setup.profile.umf])
    u = np.linspace(0, u_max * 1.05, 200)
    ax.plot(u, setup.ergun(u), "k-", lw=1.2,
            label=f"Ergun Eq. 41 (ε = {setup.packed.voidage:.3f} measured)")
    ax.axhline(setup.dp_weight, color="tab:red", ls="--", lw=1.2, label="bed weight Eq. 40")
    for mode, mk, col in (("fixed", "o", "tab:blue"), ("full", "s", "tab:orange")):
        sel = [r for r in rows if r["mode"] == mode]
        if sel:
            ax.errorbar([r["u_m_s"] for r in sel], [r["dp_Pa"] for r in sel],
                        yerr=[r["dp_std_Pa"] for r in sel], fmt=mk, color=col, capsize=3,
                        label=f"DPMFoam, {mode} {'bed' if mode == 'fixed' else 'model'}")
    for key, ls, lab in (("umf_simulated", ":", "Umf simulated"),
                         ("umf_ergun", "-.", "Umf Ergun = weight"),
                         ("umf_paper", "--", "Umf paper (1.25 m/s)")):
        v = umf.get(key)
        if v is not None and math.isfinite(v):
            ax.axvline(v, color="gray", ls=ls, lw=1, label=f"{lab}: {v:.3g} m/s")
    ax.set_xlabel("superficial gas velocity U [m/s]")
    ax.set_ylabel("pressure drop Δp [Pa]")
    ax.set_ylim(0, 1.5 * setup.dp_weight)
    ax.set_xlim(0, u_max * 1.05)
    ax.set_title("Pressure drop through the bed (cf. paper Fig. 12)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
