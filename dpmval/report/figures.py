"""Report figures: matplotlib (Agg) rendered to PNG and embedded as base64 data URIs.

Every drawing function returns ``None`` when it has nothing to draw, never raises for bad
data (the :class:`FigureMaker` the caller passes around wraps it), and labels axes with
units. Whether anything is drawn at all is the maker's ``enabled``, handed to the
renderers as an argument (checks-only callers and tests draw nothing).
"""

from __future__ import annotations

import base64
import io
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from dpmval.report.fmt import case_range, sig  # noqa: E402

if TYPE_CHECKING:  # typing only (matplotlib.typing is not in matplotlib 3.7, the oldest supported)
    from matplotlib.typing import RcKeyType

log = logging.getLogger(__name__)

DPI = 110
STYLE: dict[RcKeyType, Any] = {
    "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False, "font.size": 9.5, "legend.fontsize": 8,
    "legend.framealpha": 0.85, "figure.dpi": DPI, "savefig.dpi": DPI,
}
C_RUN, C_PAPER, C_REF, C_BAND = "#1f5fa8", "#d0672a", "#2a9d4b", "#b9d3ee"
SOURCE_COLOURS = {"Experiment": "#444444", "DPM": "#2a9d4b", "DPMFoam": C_PAPER,
                  "TFM": "#8a5bb5", "this run": C_RUN}


@dataclass
class Figure:
    """A drawn figure as the template embeds it."""

    id: str
    uri: str
    caption: str


class FigureMaker:
    """Draws one figure per call, or none when not ``enabled``; a broken plot is logged
    and left out, it never breaks the report."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled

    def __call__(self, fid: str, caption: str, fn: Callable[..., str | None], *args: Any,
                 **kw: Any) -> Figure | None:
        if not self.enabled:
            return None
        try:
            uri = fn(*args, **kw)
        except Exception as exc:  # noqa: BLE001 - a broken plot must not break the report
            log.warning("figure %s failed: %s: %s", fid, type(exc).__name__, exc)
            return None
        return Figure(fid, uri, caption) if uri else None


def embedded(images: list[Path], root: Path, prefix: str) -> list[Figure]:
    """Image files a producer wrote, embedded as they are (captioned with their path)."""
    out = []
    for i, p in enumerate(images):
        uri = file_uri(p)
        if uri:
            rel = p.relative_to(root) if p.is_relative_to(root) else p
            out.append(Figure(f"{prefix}-img{i}", uri, f"{p.stem.replace('_', ' ')} "
                              f"(from {rel})"))
    return out


def to_uri(fig: plt.Figure) -> str:
    buf = io.BytesIO()
    # constrained_layout already fits the labels; bbox_inches="tight" would draw twice
    fig.savefig(buf, format="png")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def file_uri(path: Path) -> str | None:
    mime = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg",
            ".jpeg": "image/jpeg"}.get(path.suffix.lower())
    if mime is None:
        return None
    try:
        return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()
    except OSError:
        return None


def _fig(w: float = 7.6, h: float = 3.8, **kw: Any) -> tuple[plt.Figure, Any]:
    with plt.rc_context(STYLE):
        return plt.subplots(figsize=(w, h), constrained_layout=True, **kw)


# ---------------------------------------------------------------------------- collisions

def impulse_errors(df: pd.DataFrame, tol: float, exempt: tuple[int, ...]) -> str | None:
    """Impulse error vs m·Δv per case, this run vs the paper, with the tolerance band."""
    if df is None or df.empty or "impulse_error_pct" not in df:
        return None
    with plt.rc_context(STYLE):
        fig, ax = _fig(7.6, 3.4)
        cases = df["case"].to_numpy()
        ax.axhspan(-tol, tol, color=C_BAND, alpha=0.5, lw=0, label=f"±{tol:g} % tolerance")
        colours = [("#bbbbbb" if c in exempt else C_RUN) for c in cases]
        err = df["impulse_error_pct"].to_numpy(float)
        perr = (df["paper_own_error_pct"].to_numpy(float)
                if "paper_own_error_pct" in df else np.full(len(df), np.nan))
        # scale to the checked cases; the exempt ones (−34 % in the paper) are clipped
        checked = np.concatenate([err[~np.isin(cases, exempt)], perr[~np.isin(cases, exempt)]])
        checked = checked[np.isfinite(checked)]
        lim = max(2.5 * tol, 1.25 * np.max(np.abs(checked)) if checked.size else 0)
        ax.bar(cases, np.clip(err, -lim, lim), width=0.7, color=colours,
               label=f"this run (grey: cases {case_range(exempt)}, exempt)")
        if np.isfinite(perr).any():
            ax.plot(cases, np.clip(perr, -lim, lim), "D", ms=4, color=C_PAPER,
                    label="paper (Tables 1–2)")
        for c, v in zip(cases, err, strict=True):
            if np.isfinite(v) and abs(v) > lim:  # its value, upright inside its clipped bar
                ax.text(c, np.sign(v) * lim * 0.95, f"{v:+.0f} % (clipped)", rotation=90,
                        ha="center", va="top" if v > 0 else "bottom", fontsize=6.5,
                        color="#222222")
        ax.set_ylim(-lim * 1.1, lim * 1.1)
        ax.axhline(0, color="k", lw=0.6)
        if (df["case"] >= 26).any() and (df["case"] <= 25).any():
            ax.axvline(25.5, color="k", lw=0.6, ls=":")
            ax.text(25.7, -lim * 1.05, "tangential →", va="bottom", fontsize=8)
        ax.set_xlabel("case (Table 1: 1–25 normal, Table 2: 26–37 tangential)")
        ax.set_ylabel("impulse error vs m·Δv (%)")
        ax.set_xticks(cases)
        ax.tick_params(axis="x", labelsize=7)
        ax.legend(loc="lower left", bbox_to_anchor=(0, 1.01), ncol=3, fontsize=7.5,
                  frameon=False)
        return to_uri(fig)


def _case_label(case: int | None, params: dict[int, dict[str, Any]]) -> str:
    p = params.get(case or -1, {})
    bits = [f"case {case}"]
    if "dt_s" in p:
        bits.append(f"Δt={sig(p['dt_s'], 2)} s")
    if "youngs_modulus_Pa" in p:
        bits.append(f"E={sig(p['youngs_modulus_Pa'], 2)} Pa")
    if p.get("ced_J_m3"):
        bits.append(f"CED={sig(p['ced_J_m3'], 2)}")
    if "collision_resolution_steps" in p:
        bits.append(f"CRS={int(p['collision_resolution_steps'])}")
    return ", ".join(bits)


def contact_onset(t: np.ndarray, f: np.ndarray) -> float:
    """Time of the last sample before the force first becomes non-zero (curves align)."""
    nz = np.flatnonzero(np.abs(f) > 1e-9 * max(np.max(np.abs(f)), 1e-300))
    if nz.size == 0:
        return float(t[0])
    return float(t[max(nz[0] - 1, 0)])


def force_curves(curves: list[Any], params: dict[int, dict[str, Any]],
                 main: str = "openfoam", max_per_panel: int = 8) -> str | None:
    """Fig. 5 analogue: contact force against time, (a) no cohesion, (b) with, (c) tangential."""
    mine = [c for c in curves if c.backend != "refdem" or main == "refdem"]
    if not mine:
        return None
    groups: dict[str, list[Any]] = {"a  normal, no cohesion": [], "b  normal, with cohesion": [],
                                    "c  tangential": []}
    for c in mine:
        p = params.get(c.case or -1, {})
        if (c.case or 0) >= 26:
            groups["c  tangential"].append(c)
        elif p.get("ced_J_m3", 0) and float(p.get("ced_J_m3", 0)) > 0:
            groups["b  normal, with cohesion"].append(c)
        else:
            groups["a  normal, no cohesion"].append(c)
    groups = {k: v for k, v in groups.items() if v}
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(groups), 1, figsize=(9.0, 2.8 * len(groups)),
                                 constrained_layout=True, squeeze=False)
        for ax, (title, cs) in zip(axes[:, 0], groups.items(), strict=True):
            cs = sorted(cs, key=lambda c: (c.case or 0))
            for c in cs[:max_per_panel]:
                t0 = contact_onset(c.t, c.f)
                ax.plot((c.t - t0) * 1e6, c.f, lw=1.2, marker="." if len(c.t) < 40 else None,
                        ms=3, label=_case_label(c.case, params))
            ax.set_title(title, loc="left", fontsize=9.5)
            ax.set_xlabel("time from the last sample before contact (µs)")
            ax.set_ylabel("contact force (N)")
            # beside the panel, not over the curves (a legend inside covered half of them)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
                      frameon=False, borderaxespad=0)
            if len(cs) > max_per_panel:
                ax.text(1.01, 0.0, f"{len(cs) - max_per_panel} more case(s) not drawn",
                        transform=ax.transAxes, ha="left", va="bottom", fontsize=7)
        return to_uri(fig)


def refdem_overlay(curves: list[Any], main: str = "openfoam", max_cases: int = 4) -> str | None:
    """DPMFoam vs reference DEM force curves and their relative difference."""
    by_case: dict[int | None, dict[str, Any]] = {}
    for c in curves:
        by_case.setdefault(c.case, {})[c.backend] = c
    pairs = [(k, v[main], v["refdem"]) for k, v in sorted(by_case.items(),
             key=lambda kv: kv[0] or 0) if main in v and "refdem" in v]
    if not pairs:
        return None
    pairs = pairs[:max_cases]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, len(pairs), figsize=(3.9 * len(pairs), 5.0),
                                 constrained_layout=True, squeeze=False,
                                 gridspec_kw={"height_ratios": [2.2, 1]})
        for j, (case, foam, ref) in enumerate(pairs):
            t0 = contact_onset(foam.t, foam.f)
            ax = axes[0, j]
            ax.plot((foam.t - t0) * 1e6, foam.f, "-", color=C_RUN, lw=2.2, label="DPMFoam")
            ax.plot((ref.t - t0) * 1e6, ref.f, "--", color=C_REF, lw=1.3,
                    label="reference DEM")
            ax.set_title(f"case {case}", fontsize=9.5)
            ax.set_ylabel("contact force (N)")
            ax.legend(loc="best")
            f_ref = np.interp(foam.t, ref.t, ref.f)
            scale = max(np.max(np.abs(foam.f)), 1e-300)
            rel = np.abs(foam.f - f_ref) / scale
            ax2 = axes[1, j]
            ax2.semilogy((foam.t - t0) * 1e6, np.maximum(rel, 1e-17), color="k", lw=1)
            ax2.set_xlabel("time from contact onset (µs)")
            ax2.set_ylabel("|ΔF| / max|F|")
        return to_uri(fig)


# ---------------------------------------------------------------------------- bed

def bed_heights(series: list[dict[str, Any]]) -> str | None:
    """Fig. 10 analogue: mean particle height against time, one line per velocity."""
    series = [s for s in series if np.isfinite(s["h"]).any()]
    if not series:
        return None
    with plt.rc_context(STYLE):
        fig, ax = _fig(7.6, 3.4)
        for s in sorted(series, key=lambda s: s["u"] or 0):
            lab = f"{sig(s['u'], 3)} Umf" if s["u"] is not None else s["path"].stem
            ax.plot(s["t"], s["h"] * 1e3, lw=1.2, label=lab)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("mean particle height ⟨h_p⟩ (mm)")
        ax.legend(title="inlet velocity", loc="best")
        return to_uri(fig)


ENERGY_LABELS = {"E_pot": "potential", "E_conv": "convective", "E_gran": "granular",
                 "E_rot": "rotational", "E_tot": "total", "E_kin": "kinetic"}


def bed_energies(series: list[dict[str, Any]], max_panels: int = 3) -> str | None:
    """Fig. 11 analogue: particle-phase energies against time (log scale shows E_gran, E_rot)."""
    series = sorted(series, key=lambda s: s["u"] or 0)[:max_panels]
    if not series:
        return None
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(series), figsize=(3.9 * len(series) + 0.4, 3.4),
                                 constrained_layout=True, squeeze=False, sharey=True)
        for ax, s in zip(axes[0], series, strict=True):
            for name, e in s["E"].items():
                base = name.rsplit("_", 1)[0] if name.endswith("_J") else name
                good = np.isfinite(e) & (e > 0)
                if good.any():
                    ax.semilogy(s["t"][good], e[good], lw=1.1,
                                label=ENERGY_LABELS.get(base, base))
            ax.set_title(f"{sig(s['u'], 3)} Umf" if s["u"] is not None else s["path"].stem,
                         fontsize=9.5)
            ax.set_xlabel("time (s)")
        axes[0, 0].set_ylabel("energy (J)")
        axes[0, -1].legend(loc="best")
        return to_uri(fig)


def bed_bars(rows: list[dict[str, Any]], metric: str, ylabel: str, scale: float = 1.0
             ) -> str | None:
    """Grouped bars: one group per velocity, one bar per source (experiment, models, run)."""
    rows = [r for r in rows if r.get(metric) is not None and not pd.isna(r.get(metric))]
    if not any(r["kind"] == "run" for r in rows):
        return None
    us = sorted({r["u"] for r in rows})
    sources = list(dict.fromkeys(r["source"] for r in rows))
    width = 0.8 / max(len(sources), 1)
    with plt.rc_context(STYLE):
        fig, ax = _fig(4.2, 3.0)
        for k, src in enumerate(sources):
            xs, ys = [], []
            for i, u in enumerate(us):
                for r in rows:
                    if r["u"] == u and r["source"] == src:
                        xs.append(i + (k - (len(sources) - 1) / 2) * width)
                        ys.append(float(r[metric]) * scale)
            ax.bar(xs, ys, width=width, label=src if src != "DPMFoam" else "DPMFoam (paper)",
                   color=SOURCE_COLOURS.get(src, None))
        ax.set_xticks(range(len(us)), [f"{sig(u, 3)} Umf" for u in us])
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        return to_uri(fig)


# ---------------------------------------------------------------------------- ergun

def ergun(df: pd.DataFrame, below: float, above: float) -> str | None:
    """Fig. 12 analogue: Δp against U with Ergun's curve and the bed weight."""
    if df is None or df.empty or "dp_Pa" not in df:
        return None
    xcol = "u_m_s" if "u_m_s" in df and df["u_m_s"].notna().any() else "u_over_umf"
    x = df[xcol].to_numpy(float)
    with plt.rc_context(STYLE):
        fig, ax = _fig(7.6, 4.3)
        if "dp_ergun_Pa" in df and df["dp_ergun_Pa"].notna().any():
            ax.plot(x, df["dp_ergun_Pa"], "-", color=C_PAPER, lw=1.4,
                    label="Ergun (Eq. 41)")
        if "dp_bed_weight_Pa" in df and df["dp_bed_weight_Pa"].notna().any():
            ax.plot(x, df["dp_bed_weight_Pa"], "--", color="#444444", lw=1.2,
                    label="bed weight (Eq. 40)")
        yerr = df["dp_std_Pa"] if "dp_std_Pa" in df else None
        ax.errorbar(x, df["dp_Pa"], yerr=yerr, fmt="o", color=C_RUN, ms=5, capsize=3,
                    label="DPMFoam (this run, ±1 std)")
        ymax = np.nanmax(df[[c for c in ("dp_Pa", "dp_bed_weight_Pa") if c in df]]
                         .to_numpy(float))
        if math.isfinite(ymax):
            ax.set_ylim(0, ymax * 1.35)
        if "u_over_umf" in df and df["u_over_umf"].notna().all() and xcol == "u_m_s":
            ratio = np.nanmedian(df["u_m_s"] / df["u_over_umf"])
            if np.isfinite(ratio) and ratio > 0:
                sec = ax.secondary_xaxis("top", functions=(lambda u: u / ratio,
                                                           lambda r: r * ratio))
                sec.set_xlabel("U / Umf")
                ax.axvspan(0, below * ratio, color=C_BAND, alpha=0.35, lw=0,
                           label=f"Ergun check (< {below:g} Umf)")
                ax.axvspan(above * ratio, np.nanmax(x) * 1.05, color="#e8e8e8", alpha=0.6,
                           lw=0, label=f"bed-weight check (> {above:g} Umf)")
        ax.set_xlim(0, np.nanmax(x) * 1.05)
        ax.set_xlabel("superficial gas velocity U (m/s)" if xcol == "u_m_s" else "U / Umf")
        ax.set_ylabel("bed pressure drop Δp (Pa)")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
        return to_uri(fig)


# ---------------------------------------------------------------------------- bench

def _find(df: pd.DataFrame, *needles: str) -> str | None:
    for n in needles:
        for c in df.columns:
            if n in c.lower() and pd.api.types.is_numeric_dtype(df[c]):
                return c
    return None


def runtime_vs_error(df: pd.DataFrame, title: str) -> str | None:
    """Run time against error, log-log, one series per backend/method if given."""
    ecol = _find(df, "error_pct", "error", "max_dev_pct", "dev_pct", "err")
    tcol = _find(df, "cpu_s", "wall", "runtime", "run_time", "time_s", "seconds")
    if ecol is None or tcol is None or ecol == tcol:
        return None
    group = next((c for c in ("backend", "method", "setting", "scene", "solver")
                  if c in df.columns and df[c].nunique() <= 12), None)
    with plt.rc_context(STYLE):
        fig, ax = _fig(6.4, 3.8)
        groups = df.groupby(group) if group else [(title, df)]
        for name, g in groups:
            e = np.abs(g[ecol].to_numpy(float))
            t = g[tcol].to_numpy(float)
            ok = np.isfinite(e) & np.isfinite(t) & (t > 0)
            e, t = e[ok], t[ok]
            floor = 1e-6
            order = np.argsort(t)
            style = "o" if len(t) > 12 else "o-"
            ax.plot(t[order], np.maximum(e[order], floor), style, ms=3.5, lw=1, alpha=0.8,
                    label=f"{name}" if group else str(name))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"run time: {tcol} (s)" if tcol.endswith("_s") else f"run time: {tcol}")
        ax.set_ylabel(f"|{ecol}|" + (" (%)" if ecol.endswith("pct") else ""))
        ax.set_title(title, fontsize=9.5)
        ax.legend(fontsize=7, title=group)
        return to_uri(fig)


STABLE_WORDS = ("true", "1", "yes", "ok", "pass", "passed", "stable")


def stability_map(df: pd.DataFrame, title: str) -> str | None:
    """Where runs were stable: time step against stiffness, one panel per backend."""
    scol = next((c for c in df.columns if c.lower() in ("stable", "status", "ok", "converged",
                                                        "passed")), None)
    if scol is None:
        return None
    xcol = next((c for c in df.columns if c.lower() in ("dt", "dt_s", "time_step")), None)
    ycol = next((c for c in df.columns if c.lower() in ("youngs_modulus", "youngs_modulus_pa",
                                                        "e_pa", "stiffness")), None)
    # only a map over (time step, stiffness): other status tables are shown as tables
    if xcol is None or ycol is None:
        return None
    d = df.copy()
    d["_ok"] = d[scol].astype(str).str.strip().str.lower().isin(STABLE_WORDS)
    group = "backend" if "backend" in d.columns else None
    panels = list(d.groupby(group)) if group else [(None, d)]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(panels), figsize=(3.9 * len(panels) + 0.6, 3.6),
                                 constrained_layout=True, squeeze=False, sharey=True)
        for ax, (name, g) in zip(axes[0], panels, strict=True):
            agg = g.groupby([xcol, ycol])["_ok"].agg(["sum", "count"]).reset_index()
            frac = agg["sum"] / agg["count"]
            for sel, marker, colour, label in ((frac == 1, "o", C_REF, "stable"),
                                               ((frac > 0) & (frac < 1), "s", "#e0a030",
                                                "partly stable"),
                                               (frac == 0, "x", "#c0392b", "unstable")):
                if sel.any():
                    ax.scatter(agg.loc[sel, xcol], agg.loc[sel, ycol], marker=marker, s=46,
                               color=colour, label=label)
            if agg["count"].max() > 1:
                for _, r in agg.iterrows():
                    ax.annotate(f"{int(r['sum'])}/{int(r['count'])}", (r[xcol], r[ycol]),
                                xytext=(4, 3), textcoords="offset points", fontsize=6.5)
            for c, setter in ((xcol, ax.set_xscale), (ycol, ax.set_yscale)):
                v = g[c].to_numpy(float)
                if (v > 0).all() and v.max() / v.min() > 50:
                    setter("log")
            ax.set_xlabel(xcol + (" (s)" if xcol.lower().startswith("dt") else ""))
            if name is not None:
                ax.set_title(f"{group} = {name}", fontsize=9.5)
            ax.legend(fontsize=7, loc="best")
        axes[0, 0].set_ylabel(ycol + (" (Pa)" if "modulus" in ycol.lower() else ""))
        fig.suptitle(title, fontsize=9.5)
        return to_uri(fig)
