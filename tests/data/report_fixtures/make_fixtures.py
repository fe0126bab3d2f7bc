"""Regenerate the committed report fixtures (small, deterministic, shaped like real results).

    .venv/bin/python tests/data/report_fixtures/make_fixtures.py

Values are plausible but synthetic: they exercise the report, they are not results.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE / "results"
from dpmval import paper as paper_data  # noqa: E402

PAPER = paper_data.files()  # the packaged tables (a folder in every supported install)
M = 2526.0 * math.pi / 6 * 0.0025**3
THEORY = {1: 4.0758e-5, 2: 3.5298e-5}
KEY = "{:064x}"


def collisions(rng: np.random.Generator) -> None:
    out = ROOT / "collisions"
    out.mkdir(parents=True, exist_ok=True)
    t1 = pd.read_csv(PAPER / "table1_normal_collision.csv")
    t2 = pd.read_csv(PAPER / "table2_tangential_collision.csv")
    rows, curves = [], []
    for tab, paper, cases in ((1, t1, (1, 7, 8, 17, 23)), (2, t2, (26, 32, 36))):
        for case in cases:
            p = paper[paper["case"] == case].iloc[0]
            imp = p["impulse_Ns"] * (1 + rng.normal(0, 0.002))
            tc = p["t_collision_s"]
            peak = 1.6 * imp / tc
            base = {
                "case": case, "impulse_Ns": imp, "impulse_theory_Ns": THEORY[tab],
                "impulse_error_pct": (imp - THEORY[tab]) / THEORY[tab] * 100,
                "paper_impulse_Ns": p["impulse_Ns"],
                "interp_max_m": p["interp_max_m"] * (1 + rng.normal(0, 0.004)),
                "paper_interp_max_m": p["interp_max_m"],
                "e_estimated": p["e_estimated"] + rng.normal(0, 2e-4),
                "paper_e_estimated": p["e_estimated"],
                "t_collision_s": tc, "paper_t_collision_s": tc, "peak_force_N": peak,
                "wall_s": 2.0 + rng.random() * 3,
            }
            rows.append({**base, "backend": "openfoam", "key": KEY.format(1000 + case)})
            dt = p["dt_s"]
            t = np.arange(0, tc + 2 * dt, min(dt, tc / 40))
            f = np.where(t <= tc, peak * np.clip(np.sin(np.pi * t / tc), 0, None) ** 1.5, 0.0)
            curves.append(pd.DataFrame({"case": case, "backend": "openfoam", "t_s": t,
                                        "force_N": f, "normal_force_N": f,
                                        "overlap_m": f / peak * p["interp_max_m"]}))
            if case in (1, 26):  # the reference DEM agrees to round-off
                ref = dict(base, backend="refdem", key=KEY.format(2000 + case),
                           wall_s=0.01)
                ref["impulse_Ns"] = imp * (1 + 3e-9)
                rows.append(ref)
                curves.append(pd.DataFrame({"case": case, "backend": "refdem", "t_s": t,
                                            "force_N": f * (1 + 1e-9), "normal_force_N": f,
                                            "overlap_m": f / peak * p["interp_max_m"]}))
    pd.concat(curves).to_csv(out / "force_time.csv", index=False, float_format="%.9g")
    df = pd.DataFrame(rows)
    cols = ["case", "impulse_Ns", "impulse_theory_Ns", "impulse_error_pct", "paper_impulse_Ns",
            "interp_max_m", "paper_interp_max_m", "e_estimated", "paper_e_estimated",
            "t_collision_s", "paper_t_collision_s", "peak_force_N", "wall_s", "backend", "key"]
    df[cols].to_csv(out / "collisions.csv", index=False, float_format="%.10g")


def bed(rng: np.random.Generator) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = ROOT / "bed"
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    g, m = 9.81, M
    for u, h0, amp, freq in ((1.25, 0.083, 0.002, 2.9), (1.5, 0.094, 0.0045, 2.6),
                             (2.0, 0.116, 0.008, 2.1)):
        t = np.round(np.arange(0, 1.0001, 0.01), 4)
        h = 0.075 + (h0 - 0.075) * (1 - np.exp(-t / 0.15)) + amp * np.sin(2 * np.pi * freq * t)
        h += rng.normal(0, amp / 10, t.size)
        n = 24750
        e_pot = n * m * g * h
        e_conv = e_pot * 0.02 * (u - 1) * (1 + 0.3 * np.sin(2 * np.pi * freq * t + 1))
        e_gran = e_pot * 0.005 * (1 + 0.2 * rng.random(t.size))
        e_rot = e_pot * 5e-4 * (1 + 0.2 * rng.random(t.size))
        e_tot = e_pot + e_conv + e_gran + e_rot
        run = out / f"u{u:g}umf"
        run.mkdir(exist_ok=True)
        pd.DataFrame({"time": t, "n_particles": n, "mass_kg": n * m, "mean_height_m": h,
                      "max_height_m": h * 2.1, "E_pot_J": e_pot, "E_kin_J": e_conv + e_gran,
                      "E_conv_J": e_conv, "E_gran_J": e_gran, "E_rot_J": e_rot,
                      "E_tot_J": e_tot}).to_csv(run / "series.csv", index=False,
                                                float_format="%.9g")
        late = t >= 0.5
        et = e_tot[late].mean()
        rows.append({"u_over_umf": u, "mean_bed_height_m": h[late].mean(),
                     "rms_bed_height_m": h[late].std(), "expansion_frequency_Hz": freq * 1.05,
                     "E_tot_J": et, "E_pot_pct": e_pot[late].mean() / et * 100,
                     "E_gran_pct": e_gran[late].mean() / et * 100,
                     "E_conv_pct": e_conv[late].mean() / et * 100,
                     "E_rot_pct": e_rot[late].mean() / et * 100, "wall_s": 600 + 200 * u,
                     "simulated_s": 1.0, "n_particles": n, "np": 4})
    pd.DataFrame(rows).to_csv(out / "bed_summary.csv", index=False, float_format="%.6g")
    y, x = np.mgrid[0:90, 0:30]
    frac = 0.6 / (1 + np.exp((y - 35 - 3 * np.sin(x / 4)) / 3)) * (1 - 0.3 * np.exp(
        -((x - 15) ** 2 + (y - 20) ** 2) / 30))
    fig, ax = plt.subplots(figsize=(2.2, 4.2), dpi=80, constrained_layout=True)
    im = ax.imshow(frac, origin="lower", extent=(0, 150, 0, 450), cmap="viridis", vmin=0,
                   vmax=0.65)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title("⟨ε_s⟩, 1.5 Umf", fontsize=9)
    fig.colorbar(im, ax=ax, label="solid fraction")
    fig.savefig(out / "u1.5umf" / "solid_fraction_mean.png")
    plt.close(fig)


def ergun(rng: np.random.Generator) -> None:
    out = ROOT / "ergun"
    out.mkdir(parents=True, exist_ok=True)
    mu, rho_f, rho_p, d, h, eps = 1.2e-5, 1.2, 2526.0, 0.0025, 0.15, 0.40
    weight = h * (1 - eps) * (rho_p - rho_f) * 9.81
    rows = []
    for r in (0.1, 0.2, 0.3, 0.4, 0.5, 0.8, 1.0, 1.25, 1.5, 2.0):
        u = 1.25 * r
        ergun_dp = h * (150 * (1 - eps) ** 2 / eps**3 * mu * u / d**2
                        + 1.75 * (1 - eps) / eps**3 * rho_f * u**2 / d)
        dp = min(ergun_dp, weight) * (1 + rng.normal(0, 0.006))
        rows.append({"u_m_s": u, "u_over_umf": r, "dp_Pa": dp,
                     "dp_std_Pa": dp * (0.01 if r < 1 else 0.04), "dp_ergun_Pa": ergun_dp,
                     "dp_bed_weight_Pa": weight, "voidage": eps,
                     "regime": "packed" if ergun_dp < weight * 0.97 else "fluidized",
                     "wall_s": 30 + 10 * r})
    pd.DataFrame(rows).to_csv(out / "ergun.csv", index=False, float_format="%.6g")


def bench() -> None:
    out = ROOT / "bench"
    out.mkdir(parents=True, exist_ok=True)
    (out / "readers.json").write_text(json.dumps({
        "benchmark": "readers", "n_particles": 24750, "fields": "positions+U+d",
        "median_ms": 11.8, "min_ms": 10.9, "target_ms": 20.0, "ratio_to_target": 0.59},
        indent=2) + "\n", encoding="utf-8")
    dts = [1e-5, 5e-6, 1e-6, 5e-7, 1e-7]
    pd.DataFrame({"backend": ["openfoam"] * 5 + ["refdem"] * 5, "dt_s": dts * 2,
                  "wall_s": [1.9, 2.4, 6.0, 11.0, 52.0, 0.002, 0.003, 0.01, 0.02, 0.09],
                  "impulse_error_pct": [0.7, 0.5, 0.69, 0.68, 0.68] * 2}).to_csv(
        out / "collision_runtime_error.csv", index=False)
    t_contact = {1e8: 9e-5, 1e9: 3.5e-5, 5e10: 8e-6}  # Table 1's collision times
    rows = [{"dt_s": dt, "youngs_modulus_Pa": e, "stable": dt <= t_contact[e] / 8}
            for dt in (1e-7, 1e-6, 1e-5, 1e-4) for e in t_contact]
    pd.DataFrame(rows).to_csv(out / "collision_stability.csv", index=False)


if __name__ == "__main__":
    rng = np.random.default_rng(20181)
    collisions(rng)
    bed(rng)
    ergun(rng)
    bench()
    print("fixtures written under", ROOT)

# producer_format/collisions/*.csv are not generated here: they are the real output of
#   dpmval collisions --cases 1,8,17,26 --backend both --out DIR
# with DPMFoam v1912 (2026-12-13), kept to pin the report to the producer's actual layout.
