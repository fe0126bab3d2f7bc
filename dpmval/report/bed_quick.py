"""What the quick bed (0.1 s of start-up) can check for real, beyond finite numbers.

1. **Regression against the reference run.** The quick profile is the reference run's
   settings (paper bed, E = 1e7, CRS 6, 2 ranks) over its first 0.1 s, so its ⟨h_p⟩(t),
   E_tot(t), E_kin(t) and Δp(t) must repeat the reference run's store. The tolerance is the
   solver's own run-to-run noise, measured once by running the same 0.1 s on 1 rank instead
   of 2 (a different summation order: round-off that the granular dynamics amplify);
   it is kept with the reference run (``regression_noise.csv``), not derived from the run
   under test.
2. **Balances at every instant.** The particle mass is constant to round-off (no particle
   may leave the closed box). Δp·A against the bed weight plus the particles' rate of
   momentum change (:func:`dpmval.metrics.bed.momentum_balance`), interval by interval.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics import bed as bm
from dpmval.report.data import Check
from dpmval.scenes.bed_reduce import read_pressure, read_series
from dpmval.scenes.bed_state import block_means, momentum_series, reference_root

REFERENCE = "bed-u2umf"
NOISE_FILE = "regression_noise.csv"
QUANTITIES = ("mean_height_m", "E_tot_J", "E_kin_J")
PRESSURE_BLOCK_S = 1e-3
# the box is closed: only round-off may change the particles' summed mass (float sums of
# 24 750 masses, ~1e-12 relative)
TOL_MASS_REL = 1e-9
# the terms Δp·A = W + dP/dt leaves out - the gas's weight (0.24 % of W), its inertia and
# wall shear (< 0.05 %) - and the standard error of a 10 ms mean of the per-step Δp
# (±1 N step-to-step scatter over 500 steps: ~1 % of W) sum to < 2 %
TOL_BALANCE_PCT = 2.0


def _params(case: Path) -> dict[str, Any]:
    meta = json.loads((case / "case.json").read_text())
    return meta.get("parameters", meta)


def compare(case: Path, ref: Path, t_max: float) -> dict[str, float]:
    """Max |deviation| of each quantity on the sample times both share up to ``t_max``:
    relative to the reference's range over that time (⟨h_p⟩, energies), and Δp on its
    1 ms means relative to the bed weight."""
    a, b = read_series(case), read_series(ref)
    ta, tb = np.round(a["time"], 9), np.round(b["time"], 9)
    common = np.intersect1d(ta[ta <= t_max + 1e-9], tb)
    out: dict[str, float] = {"n_times": float(len(common))}
    if not len(common):
        return out
    ia, ib = np.searchsorted(ta, common), np.searchsorted(tb, common)
    for q in QUANTITIES:
        scale = float(np.ptp(b[q][tb <= t_max + 1e-9])) or 1.0
        out[q] = float(np.max(np.abs(a[q][ia] - b[q][ib])) / scale)
    pa, pb = read_pressure(case), read_pressure(ref)
    if pa and pb:
        params = _params(ref)
        dps = []
        for p in (pa, pb):
            sel = p["time"] <= t_max + 1e-9
            dp = bm.pressure_drop(p["p_bottom"][sel], p["p_top"][sel], params["gas_density"])
            tm, (dpm,) = block_means(p["time"][sel], [dp], PRESSURE_BLOCK_S)
            dps.append((np.round(np.ceil(tm / PRESSURE_BLOCK_S - 1e-6)), dpm))
        common_b, ja, jb = np.intersect1d(dps[0][0], dps[1][0], return_indices=True)
        weight = bed_weight_pa(params)
        out["pressure_drop"] = (float(np.max(np.abs(dps[0][1][ja] - dps[1][1][jb])) / weight)
                                if len(common_b) else math.nan)
    return out


def bed_weight_pa(params: dict[str, Any]) -> float:
    m = params["n_particles"] * bm.sphere_mass(params["particle_diameter"],
                                               params["particle_density"])
    return float(m * (1 - params["gas_density"] / params["particle_density"])
                 * params["gravity"] / (params["width"] * params["depth"]))


def read_noise(ref: Path) -> dict[str, float]:
    path = ref / NOISE_FILE
    if not path.is_file():
        return {}
    with open(path) as fh:
        return {r["quantity"]: float(r["noise"]) for r in csv.DictReader(fh)}


def write_noise(ref: Path, noise: dict[str, float], how: str) -> Path:
    """Keep a measured run-to-run noise with the reference run (how: the command)."""
    path = ref / NOISE_FILE
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["quantity", "noise", "measured_by"])
        for q, v in noise.items():
            if q != "n_times":
                w.writerow([q, f"{v:.6g}", how])
    return path


def balances(case: Path) -> dict[str, Any]:
    params = _params(case)
    series = read_series(case)
    mass = series["mass_kg"]
    n0 = params["n_particles"]
    m0 = n0 * float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    out: dict[str, Any] = {"mass_error_rel": float(np.max(np.abs(mass / m0 - 1)))
                           if len(mass) else math.nan}
    pressure = read_pressure(case)
    t, pz = momentum_series(case, params)
    if pressure and len(t) >= 2:
        area = params["width"] * params["depth"]
        dp = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"], params["gas_density"])
        out["momentum"] = bm.momentum_balance(t, pz, pressure["time"], dp,
                                              bed_weight_pa(params) * area, area)
    return out


def quick_case(results: Path) -> Path | None:
    case = results / "bed" / "u2umf" / "case"
    return case if (case / "reduced" / "series.csv").is_file() else None


def checks(results: Path, ref_root: Path | None = None) -> list[Check]:
    case = quick_case(results)
    ref = (ref_root or reference_root()) / REFERENCE
    names = ("Quick bed repeats the reference run's first 0.1 s",
             "Quick bed: particle mass constant", "Quick bed: Δp·A = W + dP/dt")
    if case is None:
        return [Check("bed", n, "–", "missing", detail="run `dpmval bed --profile quick`",
                      anchor="bed") for n in names]
    out = []
    noise = read_noise(ref)
    if not (ref / "reduced" / "series.csv").is_file() or not noise:
        out.append(Check("bed", names[0], "run-to-run noise (1 vs 2 ranks)", "missing",
                         detail=f"no reference store or {NOISE_FILE} in {ref}", anchor="bed"))
    else:
        t_max = float(read_series(case)["time"][-1])
        dev = compare(case, ref, t_max)
        worst = [(q, dev.get(q, math.nan), noise.get(q, math.nan)) for q in
                 (*QUANTITIES, "pressure_drop")]
        bad = [q for q, d, n in worst if not (d <= n)]
        out.append(Check(
            "bed", names[0], "≤ the 1-vs-2-rank noise per quantity",
            "fail" if bad else "pass",
            measured="; ".join(f"{q} {d:.2g} (noise {n:.2g})" for q, d, n in worst),
            detail=(f"{int(dev['n_times'])} shared snapshot times up to {t_max:g} s"
                    + (f"; beyond the noise: {', '.join(bad)}" if bad else "")),
            anchor="bed"))
    bal = balances(case)
    me = bal["mass_error_rel"]
    out.append(Check("bed", names[1], f"≤ {TOL_MASS_REL:g} relative (round-off)",
                     "pass" if me <= TOL_MASS_REL else "fail", measured=f"{me:.2g}",
                     detail="max over every snapshot", anchor="bed"))
    mb = bal.get("momentum")
    if mb is None or not len(mb["time"]):
        out.append(Check("bed", names[2], f"|residual| ≤ {TOL_BALANCE_PCT:g} % of W",
                         "missing", detail="no pressure probes or snapshots", anchor="bed"))
    else:
        r = mb["residual_pct"]
        k = int(np.argmax(np.abs(r)))
        out.append(Check(
            "bed", names[2], f"|residual| ≤ {TOL_BALANCE_PCT:g} % of W per interval",
            "pass" if np.all(np.abs(r) <= TOL_BALANCE_PCT) else "fail",
            measured=f"worst {r[k]:+.1f} % at {mb['time'][k]:.4f} s; median "
                     f"{np.median(r):+.1f} %",
            detail=(f"{len(r)} intervals between snapshots; Δp·A {mb['dp_area_N'][k]:.3f} N "
                    f"vs W + dP/dt {mb['weight_plus_dPdt_N'][k]:.3f} N there (docs/bed.md: "
                    "what the solver's own force fields show)"),
            anchor="bed"))
    return out


__all__ = ["checks", "compare", "balances", "read_noise", "write_noise"]
