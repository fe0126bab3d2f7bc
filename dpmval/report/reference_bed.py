"""The project's reference bed run in the report: Tables 4-5 with standard errors.

The reference run (2.0 Umf, the paper's bed, E = 1e7, CRS 6, 2 ranks; see docs/bed.md) is
too long for any one machine, so its state is committed as it grows
(:mod:`dpmval.scenes.bed_state`) and its folded reduced store ships in the package. This
module reads that store - no results folder needed - and holds its statistics against the
paper's DPMFoam row: ⟨h_p⟩ and E_tot must lie within max(5 %, 2 SE) of it, the 5 % being
the paper's own spread between DPMFoam, DPM and TFM at 2.0 Umf (0.116-0.120 m,
0.619-0.660 J) and 2 SE the statistical resolution of the window. The checks are decided
only once the window holds the minimum of :data:`MIN_WINDOW_S` seconds of bubbling after
:data:`STARTUP_S`; before that they say how far the run has got.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from dpmval import paper
from dpmval.report.data import Check
from dpmval.report.figures import STYLE, to_uri
from dpmval.scenes.bed_collect import STARTUP_S, collect_bed, statistics_with_se
from dpmval.scenes.bed_reduce import read_series
from dpmval.scenes.bed_state import STATE_FILE, reference_root

log = logging.getLogger(__name__)

REFERENCE = "bed-u2umf"
U_OVER_UMF = 2.0
MIN_WINDOW_S = 3.0  # issue 13's minimum; the paper averages 5 s (15-20 s)
GOAL_WINDOW_S = 5.0
TOL_PCT = paper.tolerance("bed_reference_pct")
TOL_SE = paper.tolerance("bed_reference_se")


def state_dir(root: Path | None = None) -> Path:
    return (root or reference_root()) / REFERENCE


def window(t_last: float) -> tuple[float, float, bool]:
    """(start, end, decided): the last GOAL_WINDOW_S s after the start-up, and whether it
    is long enough (MIN_WINDOW_S) for the checks; a run still in its start-up averages
    its second half, shown but not checked."""
    if t_last - STARTUP_S >= 0.5:
        start = max(STARTUP_S, t_last - GOAL_WINDOW_S)
    else:
        start = t_last / 2
    return start, t_last, t_last - start >= MIN_WINDOW_S - 1e-9


def load(root: Path | None = None) -> dict[str, Any] | None:
    """Statistics, maps and provenance of the reference run (None when not shipped)."""
    sdir = state_dir(root)
    if not (sdir / STATE_FILE).is_file():
        return None
    state = json.loads((sdir / STATE_FILE).read_text())
    params = dict(state["parameters"])
    series = read_series(sdir)
    if not len(series["time"]):
        return None
    t_last = float(series["time"][-1])
    w0, w1, decided = window(t_last)
    stats = statistics_with_se(sdir, params, w0, w1)
    result, arrays = collect_bed(sdir, {**params, "average_start": w0})
    return {"dir": sdir, "state": state, "params": params, "stats": stats,
            "decided": decided, "t_last": t_last, "series": series, "arrays": arrays,
            "particles_lost": result.get("particles_lost"),
            "mass_error_rel": result.get("mass_error_rel")}


def paper_rows() -> dict[str, dict[str, dict[str, str]]]:
    """Table 4 and 5 rows at 2.0 Umf by source (values as printed)."""
    out: dict[str, dict[str, dict[str, str]]] = {}
    for key in ("table4", "table5"):
        for r in paper.table(key):
            if abs(float(r["u_over_umf"]) - U_OVER_UMF) < 1e-6:
                out.setdefault(r["source"], {}).update(r)
    return out


def deviation(value: float, ref: float) -> float:
    return 100.0 * (value - ref) / ref if ref else math.nan


def checks(ref: dict[str, Any] | None) -> list[Check]:
    """⟨h_p⟩ and E_tot against the paper's DPMFoam, within max(5 %, 2 SE)."""
    names = (("mean_bed_height_m", "mean_bed_height_se_m", "⟨h_p⟩_t", "m"),
             ("E_tot_J", "E_tot_se_J", "E_tot", "J"))
    tol_text = f"|dev| ≤ max({TOL_PCT:g} %, {TOL_SE:g} SE)"
    if ref is None:
        return [Check("bed", f"Reference run: {label} vs paper DPMFoam (2.0 Umf)", tol_text,
                      "missing", detail=f"no reference state {REFERENCE} in the package",
                      anchor="bed-reference") for _, _, label, _ in names]
    foam = paper_rows()["DPMFoam"]
    s = ref["stats"]
    out = []
    for key, se_key, label, unit in names:
        value, se, target = s[key], s.get(se_key, math.nan), float(foam[key])
        dev = deviation(value, target)
        tol = max(TOL_PCT, TOL_SE * 100 * se / target if math.isfinite(se) else 0.0)
        measured = (f"{value:.4g} ± {se:.2g} {unit} vs {foam[key]} ({dev:+.1f} %, "
                    f"tolerance {tol:.1f} %)")
        window_text = (f"window {s['window_start_s']:.2f}–{s['window_end_s']:.2f} s "
                       f"({s['window_s']:.2f} s, {s['n_batches']} batches of 0.5 s)")
        if not ref["decided"]:
            status = "n/a"
            detail = (f"the reference run has reached {ref['t_last']:.2f} s; the check needs "
                      f"{MIN_WINDOW_S:g} s of bubbling after {STARTUP_S:g} s, i.e. "
                      f"≥ {STARTUP_S + MIN_WINDOW_S:g} s ({window_text}); resume it with "
                      "`dpmval bed --resume` (docs/bed.md)")
        else:
            status = "pass" if abs(dev) <= tol else "fail"
            detail = window_text
        out.append(Check("bed", f"Reference run: {label} vs paper DPMFoam (2.0 Umf)",
                         tol_text, status, measured=measured, detail=detail,
                         anchor="bed-reference"))
    return out


__all__ = ["load", "checks", "paper_rows", "window", "state_dir", "REFERENCE"]


def figure(ref: dict[str, Any]) -> str | None:
    """⟨h_p⟩(t) with the window and its mean ± SE, and the window's time-averaged solid
    fraction and vertical particle velocity (Figs. 8-10 analogues)."""
    s, st = ref["series"], ref["stats"]
    t, h = s["time"], s["mean_height_m"]
    p = ref["params"]
    extent = (-p["width"] / 2 * 1e3, p["width"] / 2 * 1e3, 0, p["height"] * 1e3)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.6),
                                 gridspec_kw={"width_ratios": [2.2, 1, 1]})
        ax = axes[0]
        ax.plot(t, h * 1e3, lw=1.0, color="#1f4e79")
        ax.axvspan(st["window_start_s"], st["window_end_s"], color="#f2c14e", alpha=0.25,
                   label="window")
        m, se = st["mean_bed_height_m"] * 1e3, st["mean_bed_height_se_m"] * 1e3
        se_text = f" ± {se:.1f}" if math.isfinite(se) else ""
        ax.axhline(m, color="#c0392b", lw=1, label=f"window mean {m:.1f}{se_text} mm")
        foam = float(paper_rows()["DPMFoam"]["mean_bed_height_m"]) * 1e3
        ax.axhline(foam, color="k", ls="--", lw=1, label=f"paper DPMFoam {foam:.0f} mm")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("⟨h_p⟩ (mm)")
        ax.legend(loc="best", fontsize=8)
        arr = ref["arrays"]
        for ax, key, title, cmap in ((axes[1], "solid_fraction_mean", "solid fraction",
                                      "viridis"),
                                     (axes[2], "particle_velocity_mean", "v_z (m/s)",
                                      "coolwarm")):
            if key not in arr:
                ax.set_axis_off()
                continue
            data = arr[key] if key == "solid_fraction_mean" else arr[key][..., 2]
            lim = np.nanmax(np.abs(data)) if key != "solid_fraction_mean" else None
            im = ax.imshow(data, origin="lower", extent=extent, aspect="auto", cmap=cmap,
                           vmin=-lim if lim else 0, vmax=lim if lim else 0.64)
            ax.set_title(f"time-averaged {title}", fontsize=9)
            ax.set_xlabel("y (mm)")
            ax.set_ylim(0, min(p["height"], 0.3) * 1e3)
            fig.colorbar(im, ax=ax, shrink=0.8)
        axes[1].set_ylabel("z (mm)")
        fig.tight_layout()
        return to_uri(fig)
