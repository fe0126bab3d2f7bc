"""The Ergun sweep (paper Sect. 4.2.5, Fig. 12): steady pressure drop of a bed against the
superficial gas velocity, from a packed bed to a fluidized one.

:func:`run_ergun` writes ``DIR/ergun.csv`` (one row per velocity; Eq. 41 at the geometric
voidage and at DPMFoam's cell alpha, the bed weight, deviations), ``DIR/ergun.png``
(Fig. 12 analogue), ``DIR/fixed_vs_full.csv`` (the fixed-bed proof, wall and solver-CPU
costs), ``DIR/mesh_sensitivity.csv`` (the fixed bed on other meshes, same packing, with
the superficial velocity of the wall columns against the core), ``DIR/fluidized.csv`` (Δp
against the bed weight over a window of each ``fluidized`` bed run, with its SEM and the
momentum-change correction) and ``DIR/ergun.json`` (the packing, the pre-settle if any,
both voidages, Umf, checks). ``dpmval ergun`` exits 1 (check failed) when a check misses
its tolerance; the files are written anyway.

Profiles: ``quick`` (``make validate``) is the paper's own bed below Umf: 24 750 particles,
2 x 30 x 90 cells, ``cellPoint``, a random pour settled by refdem between the six walls
to the paper's solid fraction (0.60 over 150 mm), fixed-bed points 0.1-0.8 Umf and a
mesh study; its fluidized half comes from the bed runs
(:mod:`dpmval.scenes.ergun.fluidized`). ``test``/``smoke`` is a narrow proxy bed that
runs every mode in ~3 minutes (the test suite's). ``paper`` is the paper's whole sweep on
its bed (a cluster). docs/ergun.md has the measured numbers.

The bed: a refdem packing (:func:`dpmval.scenes.ergun.scene.packing_for`), then (profiles whose
points move the bed) brought to rest by DPMFoam itself with the gas off
(:func:`dpmval.suites.ergun_points.dpm_settled_packing`, cached by content hash);
every point, fixed or full (:mod:`dpmval.scenes.ergun.scene` has the two modes), starts from
those positions, and the voidages are measured on them.

``auto`` runs the cheap fixed bed first and keeps it when its Δp is below ``fixed_below``
(0.9) of the bed weight (drag < weight: the full bed stays packed), else runs ``full``.

Findings on the narrow proxy bed (the ``test`` profile; measured, numbers in its
ergun.json):

- frontAndBack are ``symmetry`` patches (as in the OpenFOAM Goldschmidt tutorial), which
  DPMFoam's wall model does not see: particles rest with centres anywhere up to those
  planes, half outside the domain, while their whole volume counts in alpha. A packing
  settled between walls one radius in therefore slumps in DPMFoam (geometric voidage over
  W x D 0.394 -> 0.257 for 600 particles); refdem now settles in a box one radius deeper
  on each side, and DPMFoam holds that bed still (v_rms ~6 mm/s of contact vibration).
  The voidage over W x D is then 0.28-0.33 (the same inputs gave 0.284 and 0.328 from two
  versions of refdem's settle_packing an hour apart; each is deterministic), denser than
  a real packing of the same spheres (~0.38 over the (D + d) deep slab the centres
  occupy), so Eq. 41's Umf falls below the paper's 1.25 m/s.
- Below Umf the fixed bed's Δp is 12-15 % below DPMFoam's own drag law summed layer by
  layer, 22-24 % below Eq. 41 at the mean cell alpha and 31-33 % below Eq. 41 at the
  geometric voidage, on the paper-like mesh (cells 2-3 d, ~15 particles per cell). Two
  causes: the gas channels through the looser wall columns (alpha 0.35-0.40 vs
  0.27-0.30 inside; superficial 0.28-0.37 vs 0.15-0.19 m/s at 0.25 m/s), and the
  cell-centred gas velocity the drag uses is not the face flux's: layer means of
  alpha U_z are 0.21 (bottom and surface layers) instead of 0.25 m/s, with an odd-even
  oscillation above the surface. Coarser meshes make it worse (1 x 2 x 12: -50 %;
  1 x 1 x 6, cells 8 d: -93 %, bed-cell superficial 0.04 instead of 0.25 m/s), so the
  mesh-voidage effect cannot be removed by coarsening (``mesh_sensitivity``).
- ``interpolation=cellPoint`` (the tutorial's) takes the noSlip walls' zero point values
  into the gas velocity seen by the wall-column particles; in a 6-cell-wide bed that cut
  the fixed-bed Δp by a further ~15 % against ``cell``. The narrow profiles use ``cell``;
  the paper profile keeps ``cellPoint``.
- Above Umf the narrow (8 d) bed slugs: from rest the whole bed lifts as one plug for
  ~0.2 s (Δp << weight while it flies, then rains onto the floor), and after that the
  window mean is ~8-12 % below the weight and the inertia-corrected mean (particles'
  momentum change over the window removed, from the solver log) 12-17 % below: the floor
  and the walls carry that share of the weight in a slugging Geldart-D bed. E = 1e7
  (10 collision steps) halves the cost per step against 1e8 here and leaves the
  sub-Umf proof within 0.2 %.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from dpmval import ast_guard, paper
from dpmval.metrics import ergun as em
from dpmval.plotting import pyplot
from dpmval.scenes.ergun.fluidized import windows as fluidized_windows
from dpmval.suites.ergun_points import (
    PROFILES,
    estimate_umf,
    flow_columns,
    mesh_sensitivity,
    regime,
    run_auto,
    run_point,
    setup_sweep,
)

ast_guard.install()  # this module runs cases in threads, and they parse (see ast_guard)

log = logging.getLogger(__name__)

CSV_COLUMNS = ("u_m_s", "u_over_umf", "dp_Pa", "dp_std_Pa", "dp_ergun_Pa",
               "dp_bed_weight_Pa", "voidage", "regime", "wall_s",
               # extra columns after the documented ones
               "mode", "dp_sem_Pa", "window_start_s", "window_end_s", "window_n",
               "simulated_s", "bed_height_m", "cached",
               # Eq. 41 with DPMFoam's own cell alpha (mean of the bulk layers; layer sum)
               "alpha_mean", "dp_ergun_alpha_mean_Pa", "dp_ergun_alpha_layers_Pa",
               "dev_ergun", "dev_ergun_alpha_mean", "dev_ergun_alpha_layers", "dev_weight",
               # window mean less the particles' momentum change over the window
               "dp_inertia_corrected_Pa", "dev_weight_inertia_corrected",
               # solver CPU seconds of the run: the cost on an idle core
               "solver_cpu_s",
               # the solved superficial velocity alpha U_z: wall columns against the core
               "u_s_wall", "u_s_core", "u_s_wall_over_core", "u_s_layer_mean",
               "alpha_wall", "alpha_core")
# the checks' bounds and ranges (in multiples of the nominal umf): dpmval/paper/tolerances.csv
TOL_ERGUN = paper.tolerance("ergun_pct") / 100
TOL_WEIGHT = paper.tolerance("bed_weight_pct") / 100
ERGUN_BELOW = paper.tolerance("ergun_below_umf")
WEIGHT_ABOVE = paper.tolerance("bed_weight_above_umf")
TOL_PROOF = 0.02  # the fixed-bed mode against the full model


def run_ergun(profile: str, *, velocities=None, mode: str | None = None, out: Path,
              runs: Path | None = None, force: bool = False, timeout: float | None = None,
              proof: bool = True, jobs: int | None = None, executor=None,
              fluidized: list[Path] | None = None, window=None,
              positions: Path | None = None) -> dict:
    """The refdem packing, its DPMFoam pre-settle, then every velocity (and the proof)
    from the settled bed, ``jobs`` points at a time (default 2; all at once on a cluster)
    through ``executor`` (default: in this process); writes the files, returns the
    summary."""
    t0 = time.monotonic()
    prof = PROFILES[profile]
    mode = mode or prof.mode
    proof = proof and prof.proof
    # the fluidized runs are read before anything runs: a wrong path fails at once
    fl_windows = fluidized_windows(fluidized or [], *(window or (None, None)))
    out.mkdir(parents=True, exist_ok=True)
    runs = runs or out / "runs"
    setup = setup_sweep(prof, runs, force=force, timeout=timeout, executor=executor,
                        positions=positions)
    log.info("ergun: bed: voidage %.4f (geometric), %.4f (mean cell alpha); packing %s",
             setup.packed.voidage, setup.cells.alpha_mean, setup.packing)
    us = list(velocities) if velocities else [round(f * prof.umf, 6) for f in prof.u_over_umf]
    remote = executor is not None and executor.name != "local"
    # a cluster queues what it cannot run yet: every point (and the proof's two) at once
    jobs = jobs or (len(us) + 2 if remote else 2)
    kw = dict(force=force, timeout=timeout, executor=executor)
    u_proof = round(prof.proof_u_over_umf * prof.umf, 6)

    def point(u: float):
        log.info("ergun: u = %.4f m/s (%.2f umf), %s", u, u / prof.umf, mode)
        return run_auto(setup, u, runs, mode, **kw)

    def proof_full():
        return run_point(setup, u_proof, "full", runs, end_time=prof.proof_end_time,
                         min_start=prof.proof_min_start, **kw)

    # longest first, so two workers finish together: full-model points, then the rest
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        order = sorted(range(len(us)), key=lambda k: -us[k])
        futs = {k: pool.submit(point, us[k]) for k in order}
        proof_fut = pool.submit(proof_full) if proof else None
        proof_fixed = (pool.submit(run_point, setup, u_proof, "fixed", runs, **kw)
                       if proof else None)
        points = [futs[k].result() for k in range(len(us))]
        proof_row = None
        if proof_fixed is not None and proof_fut is not None:  # with proof
            fixed, full = proof_fixed.result(), proof_fut.result()
            proof_row = {"u_m_s": u_proof, "u_over_umf": u_proof / prof.umf,
                         "dp_fixed_Pa": fixed.dp, "dp_fixed_std_Pa": fixed.dp_std,
                         "dp_full_Pa": full.dp, "dp_full_std_Pa": full.dp_std,
                         "dp_full_sem_Pa": full.dp_sem,
                         "rel_diff": fixed.dp / full.dp - 1,
                         "full_window_s": f"{full.window.start:g}-{full.window.end:g}",
                         "wall_fixed_s": fixed.wall_s, "wall_full_s": full.wall_s,
                         "simulated_fixed_s": fixed.simulated_s,
                         "simulated_full_s": full.simulated_s,
                         "wall_per_sim_s_fixed": fixed.wall_s / fixed.simulated_s,
                         "wall_per_sim_s_full": full.wall_s / full.simulated_s,
                         "cost_ratio_full_over_fixed":
                             (full.wall_s / full.simulated_s)
                             / (fixed.wall_s / fixed.simulated_s),
                         "cpu_per_step_fixed_s": fixed.cpu_per_step_s,
                         "cpu_per_step_full_s": full.cpu_per_step_s,
                         "cpu_ratio_full_over_fixed":
                             full.cpu_per_step_s / fixed.cpu_per_step_s,
                         "cached": fixed.cached or full.cached}
    u_sens = ([round(f * prof.umf, 6) for f in prof.mesh_u_over_umf]
              if prof.mesh_u_over_umf is not None else
              [p.u for p in points if p.mode == "fixed" and p.u < ERGUN_BELOW * prof.umf])
    n_mesh = len(u_sens) * (1 + len(prof.mesh_sensitivity))
    mesh_rows = (mesh_sensitivity(setup, u_sens, runs, jobs=n_mesh if remote else jobs,
                                  **kw)
                 if prof.mesh_sensitivity and u_sens else [])
    if mesh_rows:
        write_csv(out / "mesh_sensitivity.csv", mesh_rows, tuple(mesh_rows[0]))
    umf = estimate_umf(setup, points)
    rows = [_row(setup, p) for p in points]
    write_csv(out / "ergun.csv", rows, CSV_COLUMNS)
    fl_rows = [w.row() for w in fl_windows]
    if fl_rows:
        write_csv(out / "fluidized.csv", fl_rows, tuple(fl_rows[0]))
    if proof_row:
        write_csv(out / "fixed_vs_full.csv", [proof_row], tuple(proof_row))
    checks = make_checks(setup, rows, proof_row, fl_rows)
    figure(out / "ergun.png", setup, rows, umf, fl_rows)
    summary = {
        "profile": profile, "note": prof.note, "umf_nominal": prof.umf,
        "packing": setup.packed.as_dict(), "cell_voidage": setup.cells.as_dict(),
        "settle": setup.settle.as_dict() if setup.settle else None,
        "packing_record": setup.packing, "fluidized": fl_rows,
        "voidage_definition": {
            "check": "geometric: gas fraction of the settled bed's bulk slab (exact sphere "
                     "caps over the W x D cross-section), Eq. 41's epsilon; Eq. 40 uses "
                     "1 - epsilon with h = N Vp / (A (1 - eps))",
            "alpha_mean": "DPMFoam's alpha.air (each particle's volume in its centre's "
                          "cell) averaged over the cell layers inside the same slab; "
                          "height N Vp / (A (1 - alpha))",
            "alpha_layers": "DPMFoam's drag law (Ergun below alpha 0.8) summed over the "
                            "cell layers at each layer's mean alpha, the same superficial "
                            "velocity through every layer (no channelling)"},
        "dp_bed_weight_Pa": setup.dp_weight, "dp_bed_weight_buoyant_Pa":
            setup.dp_weight_buoyant, "gas_head_removed_Pa":
            setup.bed["gas_density"] * setup.bed["gravity"] * setup.bed["height"],
        "umf": umf, "proof": proof_row, "checks": checks, "mesh_sensitivity": mesh_rows,
        "window_method": points[0].window.method if points else "",
        "bed": {k: v for k, v in setup.bed.items() if k != "positions_file"},
        "positions_file": setup.bed["positions_file"],
        "sweep_wall_s": time.monotonic() - t0, "jobs": jobs,
        "solver_cpu_s": {"points": float(np.nansum([p.cpu_s for p in points])),
                         "longest_point": float(np.nanmax([p.cpu_s for p in points]))
                         if points else float("nan"),
                         "note": "solver CPU seconds from the logs (cached points keep "
                                 "theirs): the wall time on idle cores, less start-up"},
    }
    (out / "ergun.json").write_text(json.dumps(summary, indent=2, default=str) + "\n",
                                    encoding="utf-8")
    return summary


def _row(setup, p) -> dict:
    erg, erg_a, erg_l = (float(setup.ergun(p.u)), float(setup.ergun_alpha_mean(p.u)),
                         float(setup.ergun_alpha_layers(p.u)))
    return {"u_m_s": p.u, "u_over_umf": p.u_over_umf, "dp_Pa": p.dp, "dp_std_Pa": p.dp_std,
            "dp_ergun_Pa": erg, "dp_bed_weight_Pa": setup.dp_weight,
            "voidage": setup.packed.voidage, "regime": regime(setup, p), "wall_s": p.wall_s,
            "mode": p.mode, "dp_sem_Pa": p.dp_sem, "window_start_s": p.window.start,
            "window_end_s": p.window.end, "window_n": p.window.n,
            "simulated_s": p.simulated_s, "bed_height_m": setup.packed.height,
            "cached": p.cached, "alpha_mean": setup.cells.alpha_mean,
            "dp_ergun_alpha_mean_Pa": erg_a, "dp_ergun_alpha_layers_Pa": erg_l,
            "dev_ergun": p.dp / erg - 1, "dev_ergun_alpha_mean": p.dp / erg_a - 1,
            "dev_ergun_alpha_layers": p.dp / erg_l - 1,
            "dev_weight": p.dp / setup.dp_weight - 1,
            "dp_inertia_corrected_Pa": p.dp_corrected,
            "dev_weight_inertia_corrected": p.dp_corrected / setup.dp_weight - 1,
            "solver_cpu_s": p.cpu_s, **flow_columns(p.flow)}


def write_csv(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    """``rows`` in ``columns`` order (other keys dropped), floats to 6 significant figures."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()
                        if k in columns})


def make_checks(setup, rows: list[dict], proof_row: dict | None,
                fluidized: list[dict] | None = None) -> list[dict]:
    """Issue 6: Δp within 5 % of Eq. 41 (geometric voidage of the settled bed) below
    0.6 Umf, within 3 % of the bed weight above 1.2 Umf (the sweep's points and the bed
    runs' fluidized windows; a start-up window is reported, not checked), fixed bed
    within 2 % of the full model; and the pre-settled bed at rest. Umf is the nominal
    (paper) one."""
    umf = setup.profile.umf
    st = setup.settle
    checks = [] if st is None else [
        {"name": "pre-settled bed at rest", "value": st.v_rms_end_m_s,
         "tolerance": st.v_rms_tol_m_s, "ok": st.at_rest,
         "detail": f"rms particle speed {st.v_rms_end_m_s:.3g} m/s after "
                   f"{st.simulated_s:g} s of DPMFoam with the gas off (peak kinetic "
                   f"energy {st.ke_max_J:.3g} J, end {st.ke_end_J:.3g} J; tol "
                   f"{st.v_rms_tol_m_s:g} m/s)"}]
    for r in rows:
        kind = str(em.check_range(r["u_m_s"] / umf, ERGUN_BELOW, WEIGHT_ABOVE))
        if kind == "ergun":
            e = r["dev_ergun"]
            checks.append({"name": f"Ergun at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_ERGUN, "ok": abs(e) <= TOL_ERGUN,
                           "detail": f"dp {r['dp_Pa']:.2f} Pa vs Ergun "
                                     f"{r['dp_ergun_Pa']:.2f} Pa at the geometric voidage "
                                     f"{r['voidage']:.4f} ({e:+.1%}, tol {TOL_ERGUN:.0%}); "
                                     f"at the mean cell alpha {r['alpha_mean']:.4f}: "
                                     f"{r['dp_ergun_alpha_mean_Pa']:.2f} Pa "
                                     f"({r['dev_ergun_alpha_mean']:+.1%}); layer by layer: "
                                     f"{r['dp_ergun_alpha_layers_Pa']:.2f} Pa "
                                     f"({r['dev_ergun_alpha_layers']:+.1%})"})
        elif kind == "weight":
            e = r["dev_weight"]
            checks.append({"name": f"bed weight at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_WEIGHT, "ok": abs(e) <= TOL_WEIGHT,
                           "detail": f"dp {r['dp_Pa']:.1f} +- {r['dp_sem_Pa']:.1f} (sem) Pa "
                                     f"over {r['window_start_s']:.3g}-{r['window_end_s']:.3g}"
                                     f" s vs weight {r['dp_bed_weight_Pa']:.1f} Pa ({e:+.1%}"
                                     f", tol {TOL_WEIGHT:.0%}); less the particles' momentum "
                                     f"change: {r['dp_inertia_corrected_Pa']:.1f} Pa "
                                     f"({r['dev_weight_inertia_corrected']:+.1%})"})
    for w in fluidized or []:
        if w["startup"] or w["u_over_umf"] <= WEIGHT_ABOVE:
            continue
        verdict, e = em.window_verdict(w["dp_corrected_over_weight"],
                                       w["corrected_sem_over_weight"], TOL_WEIGHT)
        if verdict == "n/a":  # the window is too short to judge (its SEM > the tolerance)
            continue
        checks.append({"name": f"bed weight, bed run {w['case']}", "value": e,
                       "tolerance": TOL_WEIGHT, "ok": verdict == "pass",
                       "detail": f"dp {w['dp_mean']:.1f} +- {w['dp_sem']:.1f} (sem) Pa over "
                                 f"{w['start']:.3g}-{w['end']:.3g} s; less the particles' "
                                 f"momentum change {w['dp_corrected']:.1f} +- "
                                 f"{w['dp_corrected_sem']:.1f} Pa vs weight "
                                 f"{w['weight']:.1f} Pa ({e:+.1%}, tol {TOL_WEIGHT:.0%})"})
    if proof_row:
        e = proof_row["rel_diff"]
        checks.append({"name": f"fixed vs full at u = {proof_row['u_m_s']:.4g} m/s",
                       "value": e, "tolerance": TOL_PROOF, "ok": abs(e) <= TOL_PROOF,
                       "detail": f"fixed {proof_row['dp_fixed_Pa']:.2f} Pa "
                                 f"({proof_row['wall_per_sim_s_fixed']:.0f} s wall per "
                                 f"simulated s) vs full {proof_row['dp_full_Pa']:.2f} +- "
                                 f"{proof_row['dp_full_sem_Pa']:.2f} Pa "
                                 f"({proof_row['wall_per_sim_s_full']:.0f} s wall per "
                                 f"simulated s; solver CPU per step "
                                 f"{proof_row['cpu_ratio_full_over_fixed']:.2g} x the fixed"
                                 f" bed's), {e:+.2%}"})
    return checks


def figure(path: Path, setup, rows: list[dict], umf: dict,
           fluidized: list[dict] | None = None) -> None:
    """The Fig. 12 analogue: Δp against U, Eq. 41 three ways, the bed weight, Umf."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    u_max = max([r["u_m_s"] for r in rows] + [2.0 * setup.profile.umf])
    u = np.linspace(0, u_max * 1.05, 200)
    ax.plot(u, setup.ergun(u), "k-", lw=1.2,
            label=f"Ergun Eq. 41 (ε = {setup.packed.voidage:.3f} geometric)")
    ax.plot(u, setup.ergun_alpha_mean(u), "k--", lw=0.9,
            label=f"Ergun Eq. 41 (mean cell α = {setup.cells.alpha_mean:.3f})")
    ax.plot(u, [setup.ergun_alpha_layers(v) for v in u], "k:", lw=0.9,
            label="DPMFoam drag law, cell layer by layer")
    ax.axhline(setup.dp_weight, color="tab:red", ls="--", lw=1.2, label="bed weight Eq. 40")
    for mode, mk, col in (("fixed", "o", "tab:blue"), ("full", "s", "tab:orange")):
        sel = [r for r in rows if r["mode"] == mode]
        if sel:
            # error bar: the standard error of the window mean (batch means); the
            # samples' std (a slugging bed: ~80 % of the weight) is in the CSV
            ax.errorbar([r["u_m_s"] for r in sel], [r["dp_Pa"] for r in sel],
                        yerr=[r["dp_sem_Pa"] for r in sel], fmt=mk, color=col, capsize=3,
                        label=f"DPMFoam, {mode} {'bed' if mode == 'fixed' else 'model'} "
                              "(± SEM)")
    for startup, mk in ((False, "D"), (True, "d")):
        sel = [r for r in fluidized or [] if bool(r["startup"]) == startup]
        if sel:  # the bed runs' windows, against the bed weight of their own inventory
            ax.errorbar([r["u_m_s"] for r in sel], [r["dp_mean"] for r in sel],
                        yerr=[r["dp_sem"] for r in sel], fmt=mk, color="tab:green",
                        mfc="none" if startup else "tab:green", capsize=3,
                        label="bed run window (± SEM)" + (", start-up" if startup else ""))
    for key, ls, lab in (("umf_simulated", ":", "Umf simulated"),
                         ("umf_ergun", "-.", "Umf Ergun = weight"),
                         ("umf_paper", "--", "Umf paper (1.25 m/s)")):
        v = umf.get(key)
        if v is not None and math.isfinite(v):
            ax.axvline(v, color="gray", ls=ls, lw=1, label=f"{lab}: {v:.3g} m/s")
    ax.set_xlabel("superficial gas velocity U [m/s]")
    ax.set_ylabel("pressure drop Δp [Pa]")
    ax.set_ylim(0, max([1.5 * setup.dp_weight]
                       + [1.15 * (r["dp_mean"] + r["dp_sem"]) for r in fluidized or []]))
    ax.set_xlim(0, u_max * 1.05)
    ax.set_title("Pressure drop through the bed (cf. paper Fig. 12)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
