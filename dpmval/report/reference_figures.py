"""Figures of the reference runs in the paper's layout: Fig. 10 and Fig. 11 at 1.5 Umf,
Figs. 7-9 per velocity, and the trend of ⟨h_p⟩ and E_tot over the three velocities.

Each takes what :func:`dpmval.report.load.reference.load_references` loaded and returns a
PNG data URI, or None when the velocity it needs was not run (the template says so);
every window shaded is the one the rule decided (:mod:`dpmval.metrics.stationarity`).
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from dpmval.metrics.tables45 import VELOCITIES, u_label
from dpmval.report.figures import SOURCE_COLOURS, STYLE, to_uri

FIG10_U = 1.5  # the paper's Figs. 10 and 11 are at 1.5 Umf
N_SNAPSHOTS = 6  # the snapshot strip (Fig. 7 shows a few instants per velocity)
C_WINDOW = "#f2c14e"


def velocity_switch(run: dict[str, Any]) -> tuple[float, float] | None:
    """(time, velocity before) of the run's last switch of u_over_umf, if it started
    from another velocity's state: what its record shows before that time is that
    velocity's bed, not this one's."""
    for c in reversed(run.get("changes") or []):
        before = (c.get("changed") or {}).get("u_over_umf")
        if before:
            return float(c["at_s"]), float(before[0])
    return None


def _shade(ax: Any, run: dict[str, Any]) -> None:
    """The run's window, its last switch, and the stretch run at another velocity
    before a velocity switch, on a time axis."""
    w = run["window"]
    vs = velocity_switch(run)
    if vs is not None:
        ax.axvspan(float(run["series"]["time"][0]), vs[0], color="#cccccc", alpha=0.35,
                   lw=0, label=f"at {u_label(vs[1])} Umf (before the switch)")
    if w["n"]:
        ax.axvspan(w["start"], w["end"], color=C_WINDOW, alpha=0.25,
                   label="stationary window" + ("" if w["decided"] else " (not decided)"))
    if w["switch_at"] is not None:
        ax.axvline(w["switch_at"], color="#777777", ls=":", lw=1,
                   label=f"last switch ({w['switch_at']:g} s)")


def fig10(refs: dict[str, Any], u: float = FIG10_U) -> str | None:
    """Fig. 10 analogue: ⟨h_p⟩(t) at ``u`` with the paper's time-averaged levels."""
    run = (refs.get("runs") or {}).get(u)
    if run is None:
        return None
    s = run["series"]
    rows = run["paper_rows"]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(7.6, 3.6), constrained_layout=True)
        ax.plot(s["time"], s["mean_height_m"] * 1e3, lw=1.0, color=SOURCE_COLOURS["this run"],
                label="this project (DPMFoam)")
        _shade(ax, run)
        for src in ("Experiment", "DPM", "DPMFoam", "TFM"):
            v = (rows.get(src) or {}).get("mean_bed_height_m")
            if v:
                ax.axhline(float(v) * 1e3, color=SOURCE_COLOURS[src], ls="--", lw=1,
                           label=f"{'DPMFoam (paper)' if src == 'DPMFoam' else src} "
                                 f"⟨h_p⟩_t {float(v) * 1e3:.0f} mm")
        st = run["stats"]
        if math.isfinite(st.get("mean_bed_height_m", math.nan)):
            se = st.get("mean_bed_height_se_m", math.nan)
            ax.axhline(st["mean_bed_height_m"] * 1e3, color=SOURCE_COLOURS["this run"], lw=1.4,
                       label=f"this project over the window {st['mean_bed_height_m'] * 1e3:.1f}"
                             + (f" ± {se * 1e3:.1f} mm" if math.isfinite(se)
                                else " mm (no SE yet)"))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("⟨h_p⟩ (mm)")
        ax.set_title(f"{u_label(u)} Umf", fontsize=9.5)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        return to_uri(fig)


# one colour per energy in both panels, so the close-up reads against the main one
ENERGIES = {"E_pot": "tab:blue", "E_kin": "tab:orange", "E_gran": "tab:green",
            "E_rot": "tab:red"}


def fig11(refs: dict[str, Any], u: float = FIG10_U) -> str | None:
    """Fig. 11 analogue at ``u``: E_pot, E_kin, E_gran, E_rot against time, and the
    close-up of E_gran and E_rot (Fig. 11c)."""
    run = (refs.get("runs") or {}).get(u)
    if run is None:
        return None
    s = run["series"]
    t = s["time"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.6), constrained_layout=True)
        for key, colour in ENERGIES.items():
            axes[0].plot(t, s[f"{key}_J"], lw=0.9, color=colour, label=key)
        for key in ("E_gran", "E_rot"):
            axes[1].plot(t, s[f"{key}_J"] * 1e3, lw=0.9, color=ENERGIES[key], label=key)
        for ax in axes:
            _shade(ax, run)
            ax.set_xlabel("time (s)")
        axes[0].set_ylabel("energy (J)")
        axes[0].set_title(f"{u_label(u)} Umf: particle-phase energies (Eqs. 34-38)", fontsize=9.5)
        axes[1].set_ylabel("energy (mJ)")
        axes[1].set_title("close-up: granular and rotational", fontsize=9.5)
        axes[0].legend(loc="upper right", fontsize=7, ncol=2)
        axes[1].legend(loc="upper right", fontsize=7)
        return to_uri(fig)


def _extent(p: dict[str, Any]) -> tuple[float, float, float, float]:
    return (-p["width"] / 2 * 1e3, p["width"] / 2 * 1e3, 0.0, p["height"] * 1e3)


def maps(run: dict[str, Any] | None) -> str | None:
    """Figs. 7-9 analogues at one velocity: a strip of solid-fraction snapshots inside
    the window, and the window's time-averaged solid fraction and particle velocity."""
    if run is None:
        return None
    arr, p, w = run["arrays"], run["params"], run["window"]
    snaps = arr.get("solid_fraction_snapshots")
    times = np.asarray(arr.get("snapshot_time", []), float)
    if snaps is None or not len(times):
        return None
    inside = np.flatnonzero((times >= w["start"] - 1e-9) & (times <= w["end"] + 1e-9))
    pick = inside if len(inside) else np.arange(len(times))
    pick = pick[np.linspace(0, len(pick) - 1, min(N_SNAPSHOTS, len(pick))).round()
                .astype(int)]
    extent = _extent(p)
    top = min(p["height"], 0.3) * 1e3
    ncol = len(pick) + 2
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, ncol, figsize=(1.35 * ncol + 1.2, 3.3),
                                 constrained_layout=True, sharey=True)
        im = None
        for ax, k in zip(axes[:len(pick)], pick, strict=True):
            im = ax.imshow(snaps[k], origin="lower", extent=extent, aspect="auto",
                           cmap="viridis", vmin=0, vmax=0.64)
            ax.set_title(f"t = {times[k]:.2f} s", fontsize=8)
            ax.set_ylim(0, top)
        axes[0].set_ylabel("z (mm)")
        if im is not None:
            fig.colorbar(im, ax=axes[len(pick) - 1], shrink=0.8, label="solid fraction")
        mean = arr.get("solid_fraction_mean")
        vel = arr.get("particle_velocity_mean")
        ax = axes[-2]
        if mean is not None:
            im2 = ax.imshow(mean, origin="lower", extent=extent, aspect="auto",
                            cmap="viridis", vmin=0, vmax=0.64)
            ax.set_title("time-averaged\nsolid fraction", fontsize=8)
            fig.colorbar(im2, ax=ax, shrink=0.8)
        ax = axes[-1]
        if vel is not None:
            vz = vel[..., 2]
            lim = float(np.nanmax(np.abs(vz))) or 1.0
            im3 = ax.imshow(vz, origin="lower", extent=extent, aspect="auto", cmap="coolwarm",
                            vmin=-lim, vmax=lim)
            nz, ny = vz.shape
            gy, gz = np.meshgrid(np.linspace(extent[0], extent[1], ny),
                                 np.linspace(extent[2], extent[3], nz))
            sl = (slice(1, None, 6), slice(1, None, 4))  # an arrow every 6 x 4 cells
            ax.quiver(gy[sl], gz[sl], vel[..., 1][sl], vz[sl], width=0.006)
            ax.set_title("time-averaged particle\nvelocity (v_z colour)", fontsize=8)
            fig.colorbar(im3, ax=ax, shrink=0.8, label="m/s")
        for ax in axes:
            ax.set_xlabel("y (mm)", fontsize=8)
            ax.set_ylim(0, top)
        fig.suptitle(f"{u_label(run['u'])} Umf: snapshots inside the window, and its averages "
                     f"({w['start']:.2f}–{w['end']:.2f} s)", fontsize=9.5)
        return to_uri(fig)


def trend(refs: dict[str, Any]) -> str | None:
    """⟨h_p⟩_t and E_tot against U/Umf: the paper's four sources and this project (± 2 SE;
    open markers: window not decided). None before any velocity was run."""
    runs = refs.get("runs") or {}
    if not any(runs.values()):
        return None
    rows = refs.get("paper_rows") or {}
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.2), constrained_layout=True)
        for ax, key, se_key, scale, label in (
                (axes[0], "mean_bed_height_m", "mean_bed_height_se_m", 1e3, "⟨h_p⟩_t (mm)"),
                (axes[1], "E_tot_J", "E_tot_se_J", 1.0, "E_tot (J)")):
            for src in ("Experiment", "DPM", "DPMFoam", "TFM"):
                pts = [(u, float(rows[u][src][key])) for u in VELOCITIES
                       if (rows.get(u, {}).get(src) or {}).get(key)]
                if pts:
                    ax.plot(*zip(*[(u, v * scale) for u, v in pts], strict=True), "o--",
                            color=SOURCE_COLOURS[src], ms=4, lw=1,
                            label="DPMFoam (paper)" if src == "DPMFoam" else src)
            for u in VELOCITIES:
                run = runs.get(u)
                if run is None:
                    continue
                v, se = run["stats"].get(key, math.nan), run["stats"].get(se_key, math.nan)
                ax.errorbar([u], [v * scale], yerr=[2 * se * scale], fmt="s", ms=6,
                            color=SOURCE_COLOURS["this run"], capsize=3,
                            mfc=SOURCE_COLOURS["this run"] if run["decided"] else "white",
                            label="this project (± 2 SE)" if u == min(
                                x for x in VELOCITIES if runs.get(x)) else None)
            ax.set_xlabel("U / Umf")
            ax.set_ylabel(label)
            ax.set_xticks(VELOCITIES)
        axes[0].legend(fontsize=7, loc="upper left")
        return to_uri(fig)
