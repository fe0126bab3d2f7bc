"""The Ergun section's extra tables (paper Fig. 12 on the paper's own bed): the sub-Umf
points against Eq. 41 at the three voidages, the mesh study with the wall columns'
superficial velocity, the fluidized windows of the bed runs against the bed weight, the
packing and Umf; and the diagnosis the issue asks for (mesh, walls or solver), built
from those measured numbers only.

Reads what ``dpmval ergun`` writes next to ``ergun.csv``: ``ergun.json``,
``mesh_sensitivity.csv``, ``fluidized.csv``. Nothing here raises on a missing file."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.report.fmt import is_num

log = logging.getLogger(__name__)


def load_extra(table_path: Path | None) -> dict[str, Any]:
    """ergun.json, the mesh study and the fluidized windows beside ``ergun.csv``."""
    out: dict[str, Any] = {}
    if table_path is None:
        return out
    root = Path(table_path).parent
    try:
        out["summary"] = json.loads((root / "ergun.json").read_text())
    except (OSError, ValueError) as exc:
        log.info("ergun report: no ergun.json (%s)", exc)
    for key, name in (("mesh", "mesh_sensitivity.csv"), ("fluidized", "fluidized.csv")):
        try:
            out[key] = pd.read_csv(root / name)
        except (OSError, ValueError, pd.errors.EmptyDataError):
            pass
    return out


def _f(v: Any) -> float:
    return float(v) if is_num(v) else float("nan")


def diagnosis(df: pd.DataFrame | None, mesh: pd.DataFrame | None) -> str:
    """Where a sub-Umf deficit comes from, measured: the solver (Δp against DPMFoam's own
    drag law summed layer by layer: no channelling, no mesh-voidage effect), the walls
    (the wall columns' superficial velocity against the core's), the mesh (the spread of
    the deviation from Eq. 41 at the geometric voidage across the meshes)."""
    if df is None or df.empty or "dev_ergun" not in df:
        return ""
    fixed = df[df.get("mode", "fixed") == "fixed"] if "mode" in df else df
    if fixed.empty:
        return ""
    parts = []
    geo = fixed["dev_ergun"].astype(float) * 100
    parts.append(f"Below Umf Δp is {geo.min():+.1f} … {geo.max():+.1f} % off Eq. 41 at the "
                 "geometric voidage")
    if "dev_ergun_alpha_mean" in fixed:
        a = fixed["dev_ergun_alpha_mean"].astype(float) * 100
        parts[-1] += f", {a.min():+.1f} … {a.max():+.1f} % off it at DPMFoam's mean cell α"
    if "dev_ergun_alpha_layers" in fixed:
        la = fixed["dev_ergun_alpha_layers"].astype(float) * 100
        parts[-1] += (f" and {la.min():+.1f} … {la.max():+.1f} % off DPMFoam's own drag law "
                      "layer by layer (what the solver would give with the same superficial "
                      "velocity through every cell: the solver's share).")
    if "u_s_wall_over_core" in fixed and fixed["u_s_wall_over_core"].notna().any():
        r = fixed["u_s_wall_over_core"].astype(float)
        aw, ac = _f(fixed["alpha_wall"].mean()), _f(fixed["alpha_core"].mean())
        parts.append(f"The wall columns carry {r.min():.2f} … {r.max():.2f} × the core's "
                     f"superficial velocity (cell α {aw:.3f} at the walls, {ac:.3f} in the "
                     "core): the walls' share of the bypass.")
    if mesh is not None and not mesh.empty and {"cells", "dev_ergun"} <= set(mesh):
        by = mesh.groupby("cells", sort=False)["dev_ergun"].mean() * 100
        txt = ", ".join(f"{c}: {v:+.1f} %" for c, v in by.items())
        parts.append(f"Mesh study (mean deviation from Eq. 41 at the geometric voidage): "
                     f"{txt}; spread {by.max() - by.min():.1f} points: the mesh's share.")
    return " ".join(parts)


def tables(sec: Any, table_cls: Any, num: Any, cell: Any, dev_cell: Any,
           seconds: Any, tol_pct: float) -> list[Any]:
    """The extra tables, built with build.py's cell helpers (passed in, so this module
    needs nothing from build.py and build.py only adds one hook line)."""
    ex = sec.extra.get("ergun", {})
    out = []
    df = sec.df
    if df is not None and "dev_ergun_alpha_layers" in df:
        fixed = df[df["mode"] == "fixed"] if "mode" in df else df
        t = table_cls("table-ergun-voidages", "Below Umf on the paper's bed: Δp against "
                      "Eq. 41 at each voidage, and the wall columns' superficial velocity",
                      ["U (m/s)", "U/Umf", "Δp (Pa)", "Eq. 41 ε geom. (Pa)", "dev.",
                       "Eq. 41 cell α (Pa)", "dev.", "layer sum (Pa)", "dev.",
                       "αU wall / core", "wall time"])
        for _, r in fixed.iterrows():
            chk = _f(r.get("u_over_umf")) < 0.6
            t.add([num(r.get("u_m_s"), 4), num(r.get("u_over_umf"), 3),
                   num(r.get("dp_Pa"), 4), num(r.get("dp_ergun_Pa"), 4),
                   dev_cell(_f(r.get("dev_ergun")) * 100, tol_pct if chk else None, 1),
                   num(r.get("dp_ergun_alpha_mean_Pa"), 4),
                   dev_cell(_f(r.get("dev_ergun_alpha_mean")) * 100, None, 1),
                   num(r.get("dp_ergun_alpha_layers_Pa"), 4),
                   dev_cell(_f(r.get("dev_ergun_alpha_layers")) * 100, None, 1),
                   num(r.get("u_s_wall_over_core"), 3), cell(seconds(r.get("wall_s")), "num")])
        t.note = diagnosis(df, ex.get("mesh"))
        out.append(t)
    mesh = ex.get("mesh")
    if mesh is not None and not mesh.empty:
        t = table_cls("table-ergun-mesh", "Mesh study on the paper's bed (same packing): "
                      "fixed-bed Δp on each mesh",
                      ["cells", "Δx/d", "Δy/d", "Δz/d", "particles/cell", "mean cell α",
                       "U (m/s)", "Δp (Pa)", "dev. ε geom.", "dev. cell α", "dev. layers",
                       "αU wall / core", "wall time"])
        for _, r in mesh.iterrows():
            t.add([cell(str(r.get("cells"))), num(r.get("dx_over_d"), 3),
                   num(r.get("dy_over_d"), 3), num(r.get("dz_over_d"), 3),
                   num(r.get("particles_per_bulk_cell"), 3), num(r.get("alpha_mean"), 4),
                   num(r.get("u_m_s"), 4), num(r.get("dp_Pa"), 4),
                   dev_cell(_f(r.get("dev_ergun")) * 100, None, 1),
                   dev_cell(_f(r.get("dev_ergun_alpha_mean")) * 100, None, 1),
                   dev_cell(_f(r.get("dev_ergun_alpha_layers")) * 100, None, 1),
                   num(r.get("u_s_wall_over_core"), 3), cell(seconds(r.get("wall_s")), "num")])
        out.append(t)
    fl = ex.get("fluidized")
    if fl is not None and not fl.empty:
        t = table_cls("table-ergun-fluidized", "Above Umf: Δp against the bed weight over a "
                      "window of each paper-bed run (batch-means SEM; less the particles' "
                      "momentum change over the window)",
                      ["run", "U/Umf", "window (s)", "Δp (Pa)", "± SEM", "weight (Pa)",
                       "Δp / W", "corrected / W", "state"])
        for _, r in fl.iterrows():
            startup = str(r.get("startup")).lower() == "true"
            t.add([cell(Path(str(r.get("case"))).parent.name or str(r.get("case"))),
                   num(r.get("u_over_umf"), 3),
                   cell(f"{_f(r.get('start')):.3g}–{_f(r.get('end')):.3g}"),
                   num(r.get("dp_mean"), 4), num(r.get("dp_sem"), 2), num(r.get("weight"), 4),
                   num(r.get("dp_over_weight"), 4), num(r.get("dp_corrected_over_weight"), 4),
                   cell("start-up (before the run's average_start)" if startup
                        else "fluidized window")])
        t.note = ("A start-up window (the bed lifting as a plug, then collapsing) is not the "
                  "fluidized state the 3 % bed-weight check is about; it is shown, not "
                  "checked.")
        out.append(t)
    summ = ex.get("summary") or {}
    rec, umf = summ.get("packing_record") or {}, summ.get("umf") or {}
    if rec or umf:
        t = table_cls("table-ergun-packing", "The bed, its packing and Umf",
                      ["quantity", "value"])
        if summ.get("note"):
            t.add([cell(f"bed ({summ.get('profile', '')} profile)"), cell(summ["note"])])
        rows = [("solid fraction over the paper's 150 mm (paper: 0.600)",
                 rec.get("solid_fraction_over_bed_height")),
                ("bulk solid fraction (slab 3 d off floor and surface)",
                 rec.get("solid_fraction_bulk")),
                ("height holding the bed at the bulk fraction (m)",
                 rec.get("equivalent_height_m")),
                ("contacts per particle, mean", rec.get("coordination_mean")),
                ("contacts per particle, std", rec.get("coordination_std")),
                ("bond order Q6 (fcc 0.575, bcc 0.511, random → 0)", rec.get("q6")),
                ("refdem settle, wall time (s)", rec.get("wall_s")),
                ("Umf: sub-Umf fit meets the plateau (m/s)", umf.get("umf_simulated")),
                ("Umf: Eq. 41 = weight, geometric ε (m/s)", umf.get("umf_ergun")),
                ("Umf: Eq. 41 = weight, mean cell α (m/s)", umf.get("umf_ergun_alpha_mean")),
                ("Umf: paper (m/s)", umf.get("umf_paper"))]
        for name, v in rows:
            if v is not None and not (isinstance(v, float) and math.isnan(v)):
                t.add([cell(name), num(v, 4)])
        if umf.get("plateau_source"):
            t.note = f"Plateau used for the simulated Umf: {umf['plateau_source']}."
        out.append(t)
    return out


def fluidized_checks(sec: Any, check_cls: Any, tol_pct: float) -> list[Any]:
    """Δp against the bed weight over the paper-bed runs' fluidized windows (the window
    mean; the momentum-corrected value in the detail). Start-up windows are shown as
    ``n/a``: they are not the fluidized state the tolerance is about."""
    fl = sec.extra.get("ergun", {}).get("fluidized")
    if fl is None or fl.empty:
        return []
    name = ("Δp vs bed weight, paper-bed runs' fluidized windows",
            f"|deviation| ≤ {tol_pct:g} %")
    startup = fl["startup"].astype(str).str.lower() == "true"
    desc = "; ".join(
        f"{Path(str(r['case'])).parent.name} {_f(r['u_over_umf']):.3g} Umf "
        f"{_f(r['start']):.3g}–{_f(r['end']):.3g} s: Δp/W {_f(r['dp_over_weight']):.3f} "
        f"± {_f(r['sem_over_weight']):.3f}, corrected {_f(r['dp_corrected_over_weight']):.3f}"
        + (" (start-up)" if st else "") for (_, r), st in zip(fl.iterrows(), startup,
                                                               strict=True))
    steady = fl[~startup]
    if steady.empty:
        return [check_cls("ergun", *name, "n/a", detail="start-up windows only: " + desc,
                          anchor="ergun")]
    dev = (steady["dp_over_weight"].astype(float) - 1) * 100
    bad = int((dev.abs() > tol_pct).sum())
    worst = float(dev.iloc[int(dev.abs().to_numpy().argmax())])
    return [check_cls("ergun", *name, "pass" if bad == 0 else "fail",
                      measured=f"{worst:+.1f} %", detail=f"{len(dev)} window(s), {bad} "
                      f"outside: {desc}", anchor="ergun")]
