"""The two figures of the oblique-impact sweep: psi2 against psi1, and dt-convergence."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.plotting import pyplot

STYLE = {"openfoam": ("C0", "o", "DPMFoam v1912"),
         "refdem": ("C1", "x", "refdem (OpenFOAM's reset)"),
         "refdem-kept": ("C2", "+", "refdem, spring kept at the Coulomb limit")}


def _groups(rows: list[dict[str, Any]]) -> list[tuple[str, str]]:
    seen: list[tuple[str, str]] = []
    for r in rows:
        key = (r["material"], r["target"])
        if key not in seen:
            seen.append(key)
    return seen


def psi_figure(rows: list[dict[str, Any]], curves: dict[tuple, dict[str, np.ndarray]],
               path: Path) -> None:
    """psi2 vs psi1 per material and target: the continuous-time theory, the
    gross-sliding line, and each backend at the coarsest and finest resolution."""
    plt = pyplot()
    groups = _groups(rows)
    ncol = min(2, len(groups))
    nrow = math.ceil(len(groups) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.6 * ncol, 4.4 * nrow), squeeze=False)
    crs_all = sorted({r["crs"] for r in rows})
    for ax, (mat, tgt) in zip(axes.flat, groups, strict=False):  # spare panels hidden
        c = curves[(mat, tgt)]
        ax.plot(c["psi1"], c["psi2"], "k-", lw=1.2, label="theory (spring kept, dt→0)")
        e = next(r for r in rows if r["material"] == mat)["e_normal"] or 1.0
        x = float(c["chi"][0])
        p1 = np.linspace(0, float(np.nanmax(c["psi1"])), 50)
        ax.plot(p1, p1 - 2 * x * (1 + e), "k--", lw=0.8, label="gross sliding ψ1 − 2χ(1+e)")
        for backend, (color, marker, name) in STYLE.items():
            for crs, alpha in ((crs_all[0], 0.45), (crs_all[-1], 1.0)):
                sel = [r for r in rows if (r["material"], r["target"], r["backend"],
                                           r["crs"]) == (mat, tgt, backend, crs)]
                if not sel:
                    continue
                n = np.median([r["steps_per_contact"] for r in sel])
                ax.plot([r["psi1"] for r in sel], [r["psi2"] for r in sel], marker,
                        color=color, alpha=alpha, ms=5, ls="none",
                        label=f"{name}, N≈{n:.0f}")
        top = float(np.nanmax(c["psi1"]))
        ax.set_xlim(0, min(top, 25))
        ax.set_ylim(-6, min(top, 25) - 2 * x)
        ax.set_title(f"{mat}, {'sphere–wall' if tgt == 'wall' else 'sphere–sphere'}",
                     fontsize=10)
        ax.set_xlabel("ψ1 = (κ/μ) V_t/V_n (incidence)")
        ax.set_ylabel("ψ2 = (κ/μ) V_t'/V_n (rebound)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(groups):]:
        ax.set_visible(False)
    axes[0][0].legend(fontsize=6.5, loc="upper left")
    fig.suptitle("Normalised rebound vs incidence (Maw, Barber & Fawcett); N = steps per "
                 "contact; ψ1 ≤ 25 shown (grazing alumina impacts reach ψ1 ≈ 110)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def convergence_figure(rows: list[dict[str, Any]], path: Path) -> None:
    """Tangential impulse error against the continuous-time theory vs steps per
    contact: one line per incidence, per regime and backend."""
    plt = pyplot()
    regimes = ("sliding", "sticking")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3), squeeze=False, sharey=False)
    for ax, regime in zip(axes[0], regimes, strict=True):
        keys = sorted({(r["material"], r["target"], r["angle_deg"]) for r in rows
                       if r["regime"] == regime})
        for backend, (color, marker, name) in STYLE.items():
            first = True
            for key in keys:
                sel = sorted((r for r in rows if r["backend"] == backend
                              and (r["material"], r["target"], r["angle_deg"]) == key),
                             key=lambda r: r["steps_per_contact"])
                ys = [r["jt_vs_compliant_pct"] for r in sel]
                if not sel or not all(math.isfinite(y) for y in ys):
                    continue
                ax.plot([r["steps_per_contact"] for r in sel], ys, marker=marker,
                        color=color, lw=0.7, ms=4, alpha=0.6,
                        ls="-" if backend != "refdem" else ":",
                        label=name if first else None)
                first = False
        ax.axhspan(-2, 2, color="0.85", zorder=0, label="±2 %")
        ax.set_xscale("log")
        ax.set_title(f"{regime} ({len(keys)} incidences × materials × targets)",
                     fontsize=10)
        ax.set_xlabel("contact resolution N = Hertz contact time / collision sub-step")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("J_t error vs continuous-time theory [%]")
    fig.suptitle("dt-convergence of the tangential impulse", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
