"""PNG figures of a bed run (matplotlib Agg): Figs. 7-11 analogues and the pressure drop.

Written beside the run's CSVs by :func:`dpmval.scenes.bed.outputs.write_run_outputs`;
the report embeds the files, it does not draw them again.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.plotting import pyplot
from dpmval.scenes.bed.scene import FIG7_TIMES


def snapshot_indices(times: np.ndarray, u_over_umf: float, n: int = 6) -> list[int]:
    """Evenly spread snapshots plus the one nearest the paper's Fig. 7 time, if reached."""
    if not len(times):
        return []
    idx = set(np.round(np.linspace(0, len(times) - 1, min(n, len(times)))).astype(int))
    for u, t7 in FIG7_TIMES.items():
        if math.isclose(u, u_over_umf) and times[-1] >= t7:
            idx.add(int(np.argmin(np.abs(times - t7))))
    return sorted(idx)


def write_figures(result: dict[str, Any], out: Path, paper: dict[str, Any]) -> list[Path]:
    plt = pyplot()
    params = result["parameters"]
    a = result.get("arrays", {})
    w, h = params["width"], params["height"]
    extent = (-w / 2 * 1e3, w / 2 * 1e3, 0, h * 1e3)
    written: list[Path] = []
    w0, w1 = result.get("window_start_s", 0.0), result.get("window_end_s", 0.0)

    def save(fig, name: str) -> None:
        path = out / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    t = a.get("series_time", np.zeros(0))
    if len(t):
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.plot(t, a["series_mean_height_m"] * 1e3, label="DPMFoam (this run)")
        ax.axvspan(w0, w1, color="0.9", label="averaging window")
        ref = paper.get("paper_DPMFoam_mean_bed_height_m")
        if ref:
            ax.axhline(ref * 1e3, ls="--", c="C1", label="paper DPMFoam <h_p>_t")
        exp = paper.get("paper_Experiment_mean_bed_height_m")
        if exp:
            ax.axhline(exp * 1e3, ls=":", c="C2", label="experiment <h_p>_t")
        ax.set(xlabel="t (s)", ylabel="<h_p> (mm)",
               title=f"mean particle height, {params['u_over_umf']:g} Umf (Eq. 32)")
        ax.legend(fontsize=7)
        save(fig, "bed_height.png")

    if len(t) and "series_E_tot_J" in a:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.2))
        ax1.plot(t, a["series_E_tot_J"], label="E_tot")
        ax1.plot(t, a["series_E_pot_J"], label="E_pot")
        ax1.set(xlabel="t (s)", ylabel="J", title="energies (Eqs. 33-34)")
        ax1.legend(fontsize=7)
        for k in ("E_conv", "E_gran", "E_rot"):
            ax2.semilogy(t, np.maximum(a[f"series_{k}_J"], 1e-12), label=k)
        ax2.set(xlabel="t (s)", ylabel="J", title="kinetic parts (Eqs. 36-38)")
        ax2.legend(fontsize=7)
        save(fig, "energies.png")

    if "pressure_time" in a:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.plot(a["pressure_time"], a["pressure_drop_Pa"], lw=0.5)
        ax.axhline(result.get("bed_weight_pressure_Pa", math.nan), ls="--", c="k",
                   label="bed weight / area")
        dp = a["pressure_drop_Pa"]
        if len(dp) > 10:  # the start-up spike (gas hitting a packed bed) would hide the rest
            ax.set_ylim(min(0.0, float(np.percentile(dp, 1))),
                        1.2 * max(float(np.percentile(dp, 99)),
                                  result.get("bed_weight_pressure_Pa", 0.0)))
        ax.set(xlabel="t (s)", ylabel="p_bottom - p_top (Pa)", title="bed pressure drop")
        ax.legend(fontsize=7)
        save(fig, "pressure_drop.png")

    if "solid_fraction_snapshots" in a:
        times = a["snapshot_time"]
        idx = snapshot_indices(times, params["u_over_umf"])
        fig, axes = plt.subplots(1, len(idx), figsize=(1.6 * len(idx) + 1, 4.2),
                                 squeeze=False)
        for ax, i in zip(axes[0], idx, strict=True):
            im = ax.imshow(a["solid_fraction_snapshots"][i], origin="lower", extent=extent,
                           vmin=0, vmax=0.65, cmap="viridis", aspect="equal")
            ax.set_title(f"t = {times[i]:.3g} s", fontsize=8)
            ax.set_xticks([])
        axes[0][0].set_ylabel("z (mm)")
        for ax in axes[0][1:]:
            ax.set_yticklabels([])
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="solid fraction")
        fig.suptitle("solid fraction snapshots (Fig. 7 analogue)", fontsize=9)
        save(fig, "solid_fraction_snapshots.png")

    if "solid_fraction_mean" in a:
        panels = [("particles", a["solid_fraction_mean"])]
        if "solid_fraction_mean_solver" in a:
            panels.append(("solver fieldAverage", a["solid_fraction_mean_solver"]))
        fig, axes = plt.subplots(1, len(panels), figsize=(2.4 * len(panels) + 1, 4.2),
                                 squeeze=False)
        for ax, (name, data) in zip(axes[0], panels, strict=True):
            im = ax.imshow(data, origin="lower", extent=extent, vmin=0, vmax=0.65,
                           cmap="viridis")
            ax.set_title(name, fontsize=8)
        for ax in axes[0][1:]:
            ax.set_yticklabels([])
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="solid fraction")
        fig.suptitle(f"time-average solid fraction, t = {w0:g}-{w1:g} s (Fig. 8)", fontsize=9)
        save(fig, "solid_fraction_mean.png")

    if "particle_velocity_mean" in a:
        v = a["particle_velocity_mean"]
        nz, ny = v.shape[:2]
        y = (np.arange(ny) + 0.5) / ny * w * 1e3 - w / 2 * 1e3
        z = (np.arange(nz) + 0.5) / nz * h * 1e3
        yy, zz = np.meshgrid(y, z)
        fig, ax = plt.subplots(figsize=(3.2, 5))
        speed = np.hypot(v[..., 1], v[..., 2])
        im = ax.imshow(speed, origin="lower", extent=extent, cmap="magma")
        ax.quiver(yy[::2, ::2], zz[::2, ::2], v[::2, ::2, 1], v[::2, ::2, 2], color="w",
                  scale=None, width=0.004)
        fig.colorbar(im, ax=ax, shrink=0.8, label="|v_p| (m/s)")
        ax.set(title=f"particle velocity, t = {w0:g}-{w1:g} s (Fig. 9)", xlabel="y (mm)",
               ylabel="z (mm)")
        ax.title.set_fontsize(8)
        save(fig, "particle_velocity_mean.png")
    return written
