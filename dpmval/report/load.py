"""Read whatever results exist into plain data (:mod:`dpmval.report.model`).

The first step of the report (load → checks → rendering): the producers' tables and
time series under a results root, joined with the paper's tables, the oblique suite's
output, the reference bed run the package ships and the quick bed measured against it.
Nothing here raises on missing or malformed results: a loader returns empty data and
records why in ``problems``, so the report can say so; nothing here decides pass or fail.
"""

from __future__ import annotations

import io
import json
import logging
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpmval import paper as paper_data
from dpmval.metrics import bed as bm
from dpmval.metrics.coupling import budget_split
from dpmval.report import paths
from dpmval.report.checks import MIN_WINDOW_S, ergun_range
from dpmval.report.fmt import is_num, to_float
from dpmval.report.model import Curve, Results, SectionData, col
from dpmval.report.provenance import freshness
from dpmval.scenes.bed.collect import (
    STARTUP_S,
    bed_weight_pa,
    collect_bed,
    gas_weight_n,
    statistics_with_se,
)
from dpmval.scenes.bed.coupling import read_budget
from dpmval.scenes.bed.outputs import TABLE4, TABLE5
from dpmval.scenes.bed.reduce import read_pressure, read_pressure_blocks, read_series
from dpmval.scenes.bed.regression import (
    ALL_QUANTITIES,
    deviations,
    noise_members,
    not_round_off,
    read_noise,
)
from dpmval.scenes.bed.state import (
    NOISE_FILE,
    REFERENCE_BED,
    STATE_FILE,
    case_params,
    momentum_series,
    reference_root,
)
from dpmval.scenes.collision.paper_cases import load_cases
from dpmval.suites.oblique import continuous_theory

log = logging.getLogger(__name__)

# Paper constants (Sect. 4.1) used only when a results table does not carry them
THEORY_IMPULSE_NORMAL = paper_data.setup("impulse_theory_normal")
THEORY_IMPULSE_TANGENTIAL = paper_data.setup("impulse_theory_tangential")
TANGENTIAL_CASES = range(26, 38)

BACKEND_MAIN = ("openfoam", "dpmfoam")
COLLISION_METRICS = ("impulse_Ns", "interp_max_m", "e_estimated", "t_collision_s",
                     "peak_force_N")

OBLIQUE_COMMAND = "dpmval oblique --profile quick"
OBLIQUE_FIGURES = (
    ("fig_oblique_psi.png", "ψ2 against ψ1 (Maw, Barber & Fawcett's normalised "
     "rebound and incidence angles) per material and target: the continuous-time "
     "theory (spring kept at the Coulomb limit, dt → 0), the gross-sliding line, and "
     "each backend at the coarsest and finest contact resolution."),
    ("fig_oblique_convergence.png", "dt-convergence: tangential impulse error against "
     "the continuous-time theory vs contact resolution N (Hertz contact time over the "
     "collision sub-step), one line per incidence, material and target; gross "
     "sliding left, sticking right."))

REFERENCE_U_OVER_UMF = 2.0
GOAL_WINDOW_S = 5.0  # the reference run's statistics: its last 5 s, as the paper's 15-20 s



# ---------------------------------------------------------------------------- helpers

def read_csv(path: Path, problems: list[str]) -> pd.DataFrame | None:
    try:
        df = pd.read_csv(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is reported, not raised
        problems.append(f"{path.name}: unreadable ({type(exc).__name__}: {exc})")
        return None
    df.columns = [str(c).strip() for c in df.columns]
    return df


def numeric(df: pd.DataFrame, cols: tuple[str, ...] | list[str]) -> pd.DataFrame:
    for c in cols:
        if c in df.columns:
            df[c] = pd.to_numeric(df[c], errors="coerce")
    return df


def _case_number(text: str) -> int | None:
    m = re.search(r"case[_\- ]?0*(\d+)", text, re.I) or re.search(r"(?<![\d.])0*(\d+)(?![\d.])",
                                                                     text)
    return int(m.group(1)) if m else None


def _backend_of(text: str, default: str = "openfoam") -> str:
    low = text.lower()
    if "refdem" in low or "reference" in low:
        return "refdem"
    if "openfoam" in low or "dpmfoam" in low:
        return "openfoam"
    return default


def _time_col(df: pd.DataFrame) -> str | None:
    for c in df.columns:
        if re.fullmatch(r"(t|time)(_\w+)?", c, re.I):
            return c
    return None


def _rel_pct(a: pd.Series, b: pd.Series) -> pd.Series:
    return (a - b) / b.where(b != 0) * 100


# ---------------------------------------------------------------------------- everything

def load_all(results: Path) -> Results:
    """Every section under ``results``, the oblique suite, the reference and quick bed.

    A section whose loader raises is kept, empty, with the error among its problems.
    """
    layout = paths.Layout(results)
    problems: list[str] = []
    paper = load_paper()
    secs: dict[str, SectionData] = {}
    for name, loader in (("collisions", lambda: load_collisions(layout, paper)),
                         ("bed", lambda: load_bed(layout)),
                         ("ergun", lambda: load_ergun(layout)),
                         ("bench", lambda: load_bench(layout))):
        try:
            secs[name] = loader()
        except Exception as exc:  # noqa: BLE001 - a broken section must not break the rest
            log.exception("loading %s results failed", name)
            s = SectionData(name, paths.SECTIONS[name].command)
            s.problems.append(f"could not load the results: {type(exc).__name__}: {exc}")
            secs[name] = s
    try:
        reference = load_reference()
    except Exception as exc:  # noqa: BLE001 - a broken state must not break the report
        log.exception("loading the reference bed run failed")
        problems.append(f"reference bed run: {type(exc).__name__}: {exc}")
        reference = None
    try:
        quick = load_quick_bed(results)
    except Exception as exc:  # noqa: BLE001 - the checks then say it raised
        log.exception("quick bed checks failed")
        quick = {"error": exc}
    # the Table 4/5 analogues' rows: the paper's sources and this run, per velocity
    secs["bed"].extra["comparison"] = {
        "rows4": bed_comparison(secs["bed"], paper, "table4", TABLE4),
        "rows5": bed_comparison(secs["bed"], paper, "table5", TABLE5)}
    oblique = load_oblique(results, secs["collisions"])
    return Results(root=results, paper=paper, sections=secs, oblique=oblique,
                   reference=reference, quick_bed=quick, problems=problems)


# ---------------------------------------------------------------------------- paper

def load_paper() -> dict[str, pd.DataFrame]:
    """The paper's Tables 1-5 (packaged with dpmval, :mod:`dpmval.paper`) as frames, and
    each as printed (``<name>_raw``: 0.0020 keeps its trailing zero)."""
    out: dict[str, pd.DataFrame] = {}
    for name, fname in paper_data.TABLES.items():
        text = paper_data.read_text(fname)
        df = pd.read_csv(io.StringIO(text))
        df.columns = [str(c).strip() for c in df.columns]
        out[name] = df
        out[f"{name}_raw"] = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    return out


# ---------------------------------------------------------------------------- collisions

def read_curves(files: list[Path], problems: list[str]) -> list[Curve]:
    curves: list[Curve] = []
    for path in files:
        df = read_csv(path, problems)
        if df is None or df.empty:
            continue
        tcol = _time_col(df)
        fcols = [c for c in df.columns if "force" in c.lower()]
        if tcol is None or not fcols:
            continue
        exact = [c for c in fcols if c.lower() in ("force_n", "force", "f_n")]
        named = [c for c in fcols if _backend_of(c, "") in ("refdem", "openfoam")]
        fcols = exact or named or fcols[:1]
        groups: list[tuple[Any, pd.DataFrame]] = [(None, df)]
        if "backend" in df.columns or "case" in df.columns:
            keys = [c for c in ("case", "backend") if c in df.columns]
            groups = list(df.groupby(keys))
        for gkey, g in groups:
            gkey = gkey if isinstance(gkey, tuple) else (gkey,)
            gmap = dict(zip([c for c in ("case", "backend") if c in df.columns], gkey,
                            strict=False))
            case = gmap.get("case")
            case = int(case) if case is not None and is_num(case) else \
                _case_number(path.stem)
            for fc in fcols:
                backend = gmap.get("backend") or _backend_of(fc, _backend_of(path.stem))
                t = pd.to_numeric(g[tcol], errors="coerce").to_numpy(float)
                f = pd.to_numeric(g[fc], errors="coerce").to_numpy(float)
                ok = np.isfinite(t) & np.isfinite(f)
                if ok.sum() < 2:
                    continue
                curves.append(Curve(case=case, backend=str(backend).lower(), t=t[ok],
                                    f=f[ok], path=path, label=fc))
    return curves


def load_collisions(layout: paths.Layout, paper: dict[str, pd.DataFrame]) -> SectionData:
    sec = paths.SECTIONS["collisions"]
    data = SectionData("collisions", sec.command)
    data.table_path = layout.table("collisions")
    data.images = layout.images("collisions")
    data.series = layout.series("collisions")
    data.extra["curves"] = read_curves(data.series, data.problems)
    data.extra["agreement_files"] = layout.extra("collisions")
    note = paths.note("collision_inferences")
    data.extra["inferences"] = note.read_text() if note else None
    if data.table_path is None:
        return data
    df = read_csv(data.table_path, data.problems)
    data.freshness = freshness("collisions", data.table_path, df)
    if df is None or "case" not in df.columns:
        if df is not None:
            data.problems.append(f"{data.table_path.name} has no 'case' column")
        return data
    df = numeric(df, ["case", "impulse_Ns", "impulse_theory_Ns", "impulse_error_pct",
                      "paper_impulse_Ns", "interp_max_m", "paper_interp_max_m",
                      "e_estimated", "paper_e_estimated", "t_collision_s",
                      "paper_t_collision_s", "peak_force_N", "wall_s"])
    df = df.dropna(subset=["case"])
    df["case"] = df["case"].astype(int)
    if "backend" not in df.columns:
        df["backend"] = "openfoam"
    df["backend"] = df["backend"].fillna("openfoam").astype(str).str.lower()
    backends = list(dict.fromkeys(df["backend"]))
    main = next((b for b in backends if b in BACKEND_MAIN), backends[0])
    data.extra["backends"] = backends
    data.extra["main_backend"] = main
    data.extra["all_rows"] = df
    mine = df[df["backend"] == main].drop_duplicates("case", keep="last").copy()
    data.df = _join_paper_collisions(mine, paper)
    data.extra["agreement"] = refdem_agreement(df, main, data.extra["agreement_files"],
                                               data.problems)
    scene_checks = data.table_path.parent / "checks.csv"  # the scene's own per-case checks
    if scene_checks.is_file():
        sc = read_csv(scene_checks, data.problems)
        if sc is not None and "passed" in sc.columns:
            sc["passed"] = sc["passed"].astype(str).str.lower().isin(("true", "1", "yes"))
            data.extra["scene_checks"] = sc
    return data


def _join_paper_collisions(df: pd.DataFrame, paper: dict[str, pd.DataFrame]) -> pd.DataFrame:
    frames = []
    for name in ("table1", "table2"):
        if name in paper:
            t = paper[name].copy()
            t["table"] = 1 if name == "table1" else 2
            frames.append(t)
    ptab = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["case"])
    ptab = ptab.rename(columns={c: f"p_{c}" for c in ptab.columns if c not in ("case",)})
    out = df.merge(ptab, on="case", how="left")
    # fill the paper columns from the paper's tables where the results table lacks them
    for mine, pcol in (("paper_impulse_Ns", "p_impulse_Ns"), ("paper_interp_max_m",
                       "p_interp_max_m"), ("paper_e_estimated", "p_e_estimated"),
                       ("paper_t_collision_s", "p_t_collision_s")):
        have = col(out, mine)
        out[mine] = have.fillna(col(out, pcol))
    table = col(out, "p_table")
    guess = np.where(out["case"].isin(list(TANGENTIAL_CASES)), 2, 1)
    out["table"] = table.fillna(pd.Series(guess, index=out.index)).astype(int)
    theory = col(out, "impulse_theory_Ns")
    default = np.where(out["table"] == 2, THEORY_IMPULSE_TANGENTIAL, THEORY_IMPULSE_NORMAL)
    out["impulse_theory_Ns"] = theory.fillna(pd.Series(default, index=out.index))
    err = col(out, "impulse_error_pct")
    calc = (col(out, "impulse_Ns") - out["impulse_theory_Ns"]) / out["impulse_theory_Ns"] * 100
    out["impulse_error_pct"] = err.fillna(calc)
    # the paper's own error, against the paper's theory (4.0758e-5 / 3.5298e-5 N·s); the
    # producer's `paper_impulse_error_pct` (this run against the paper's theory) is kept
    ptheory = col(out, "paper_impulse_theory_Ns").fillna(
        pd.Series(np.where(out["table"] == 2, THEORY_IMPULSE_TANGENTIAL,
                           THEORY_IMPULSE_NORMAL), index=out.index))
    out["paper_theory_Ns"] = ptheory
    out["paper_own_error_pct"] = (out["paper_impulse_Ns"] - ptheory) / ptheory * 100
    out["dev_impulse_pct"] = _rel_pct(col(out, "impulse_Ns"), out["paper_impulse_Ns"])
    out["dev_interp_pct"] = _rel_pct(col(out, "interp_max_m"), out["paper_interp_max_m"])
    out["dev_e"] = col(out, "e_estimated") - out["paper_e_estimated"]
    out["dev_t_pct"] = _rel_pct(col(out, "t_collision_s"), out["paper_t_collision_s"])
    return out.sort_values("case").reset_index(drop=True)


def refdem_agreement(df: pd.DataFrame, main: str, files: list[Path],
                     problems: list[str]) -> pd.DataFrame | None:
    """Per case: the largest relative difference between the reference DEM and DPMFoam."""
    rows = []
    ref = df[df["backend"] == "refdem"].drop_duplicates("case", keep="last").set_index("case")
    foam = df[df["backend"] == main].drop_duplicates("case", keep="last").set_index("case")
    if main != "refdem":
        for case in sorted(set(ref.index) & set(foam.index)):
            worst, which = 0.0, ""
            for m in COLLISION_METRICS:
                if m not in df.columns:
                    continue
                a, b = ref.at[case, m], foam.at[case, m]
                if not (is_num(a) and is_num(b)):
                    continue
                rel = abs(a - b) / max(abs(b), 1e-300) if (a != b) else 0.0
                if rel >= worst:
                    worst, which = rel, m
            rows.append({"case": int(case), "max_rel_diff": worst, "quantity": which,
                         "source": "collisions.csv (backend rows)"})
    for path in files:
        try:
            if path.suffix == ".csv":
                t = pd.read_csv(path)
                rel_cols = [c for c in t.columns if "rel" in c.lower()]
                if not rel_cols:
                    continue
                for _, r in t.iterrows():
                    vals = [abs(float(r[c])) for c in rel_cols if is_num(r[c])]
                    if vals:
                        rows.append({"case": int(r["case"]) if is_num(r.get("case")) else None,
                                     "max_rel_diff": max(vals),
                                     "quantity": str(r.get("quantity", ", ".join(rel_cols))),
                                     "source": path.name})
            else:
                obj = json.loads(path.read_text())
                items = obj if isinstance(obj, list) else [obj]
                for it in items:
                    if not isinstance(it, dict):
                        continue
                    vals = [abs(float(v)) for k, v in it.items() if "rel" in k.lower()
                            and is_num(v)]
                    if vals:
                        rows.append({"case": it.get("case"), "max_rel_diff": max(vals),
                                     "quantity": str(it.get("quantity", "")),
                                     "source": path.name})
        except Exception as exc:  # noqa: BLE001
            problems.append(f"{path.name}: unreadable ({type(exc).__name__})")
    return pd.DataFrame(rows) if rows else None


# ---------------------------------------------------------------------------- bed

def _u_from_name(text: str) -> float | None:
    # "u1.5umf" (dpmval bed's label) or "u1.50" / "u_over_umf=1.5"; "U1.875" is in m/s
    m = re.search(r"(\d+(?:\.\d+)?)\s*_?umf", text, re.I) or re.search(
        r"u(?:_over_umf)?[_=\-]?(\d+(?:\.\d+)?)", text)
    return float(m.group(1)) if m else None


def _u_of_series(path: Path, base: Path) -> float | None:
    """U/Umf of a time-series file: its run's result.json, else its folder or file name."""
    meta = path.parent / "result.json"
    if meta.is_file():
        try:
            u = json.loads(meta.read_text()).get("parameters", {}).get("u_over_umf")
            if is_num(u):
                return float(u)
        except (OSError, ValueError, AttributeError):
            pass
    rel = path.relative_to(base) if path.is_relative_to(base) else Path(path.name)
    return _u_from_name("_".join([*rel.parts[:-1], path.stem]))


def load_bed(layout: paths.Layout) -> SectionData:
    sec = paths.SECTIONS["bed"]
    data = SectionData("bed", sec.command)
    data.table_path = layout.table("bed")
    data.images = layout.images("bed")
    data.series = layout.series("bed")
    heights, energies, counts = [], [], []
    for path in data.series:
        df = read_csv(path, data.problems)
        if df is None or df.empty:
            continue
        tcol = _time_col(df)
        if tcol is None:
            continue
        groups: list[tuple[Any, pd.DataFrame]] = [(None, df)]
        if "u_over_umf" in df.columns:
            groups = list(df.groupby("u_over_umf"))
        for u, g in groups:
            u = float(u[0] if isinstance(u, tuple) else u) if u is not None else \
                _u_of_series(path, layout.dir("bed"))
            t = pd.to_numeric(g[tcol], errors="coerce").to_numpy(float)
            hcols = [c for c in g.columns if "height" in c.lower() and "rms" not in c.lower()]
            hcols = [c for c in hcols if "mean" in c.lower()] or hcols
            ecols = [c for c in g.columns if re.match(r"E_", c) and not c.endswith("pct")]
            if hcols:
                heights.append({"u": u, "t": t, "h": pd.to_numeric(g[hcols[0]],
                                errors="coerce").to_numpy(float), "path": path})
            if ecols:
                energies.append({"u": u, "t": t, "path": path,
                                 "E": {c: pd.to_numeric(g[c], errors="coerce").to_numpy(float)
                                       for c in ecols}})
            ncol = next((c for c in g.columns if c.lower() in ("n_particles", "np_particles",
                                                                 "n_parcels")), None)
            if ncol:
                n = pd.to_numeric(g[ncol], errors="coerce").dropna()
                if len(n):
                    counts.append({"u": u, "first": int(n.iloc[0]), "min": int(n.min()),
                                   "path": path})
    data.extra.update(heights=heights, energies=energies, counts=counts)
    if data.table_path is None:
        return data
    df = read_csv(data.table_path, data.problems)
    data.freshness = freshness("bed", data.table_path, df)
    if df is None:
        return data
    df = numeric(df, ["u_over_umf", *TABLE4, *TABLE5, "wall_s", "simulated_s", "n_particles",
                      "np", "particles_lost", "n_particles_end", "n_particles_start"])
    data.df = df.reset_index(drop=True)
    if len(heights) == 0 and len(energies) == 0:
        data.problems.append("no bed time-series CSVs (columns t_s, mean height, E_*_J)")
    return data


def bed_comparison(data: SectionData, paper: dict[str, pd.DataFrame], table: str,
                   metrics: tuple[str, ...]) -> list[dict[str, Any]]:
    """Rows for the Table 4/5 analogues: paper sources, then this run, per velocity."""
    rows: list[dict[str, Any]] = []
    ptab = paper.get(table)
    raw = paper.get(f"{table}_raw")
    run = data.df if data.present else None
    us: list[float] = []
    if ptab is not None:
        us += [float(u) for u in ptab["u_over_umf"].unique()]
    if run is not None and "u_over_umf" in run:
        for u in run["u_over_umf"].dropna():
            if not any(abs(u - v) < 0.01 for v in us):
                us.append(float(u))
    for u in sorted(us):
        paper_foam = None
        if ptab is not None:
            for i, r in ptab[(ptab["u_over_umf"] - u).abs() < 0.01].iterrows():
                row = {"source": r["source"], "u": u, "kind": "paper"}
                row.update({m: r.get(m) for m in metrics})
                if raw is not None and len(raw) == len(ptab):
                    row["raw"] = {m: raw.at[i, m] for m in metrics if m in raw.columns}
                rows.append(row)
                if r["source"] == "DPMFoam":
                    paper_foam = r
        if run is not None and "u_over_umf" in run:
            for _, r in run[(run["u_over_umf"] - u).abs() < 0.01].iterrows():
                row = {"source": "this run", "u": u, "kind": "run",
                       "simulated_s": r.get("simulated_s"),
                       "profile": r.get("profile") if isinstance(r.get("profile"), str) else "",
                       "paper_setup": r.get("paper_setup")
                       if isinstance(r.get("paper_setup"), str) else ""}
                row.update({m: r.get(m) for m in metrics})
                if paper_foam is not None:
                    row["dev"] = {m: (float(r[m]) - float(paper_foam[m])) / float(paper_foam[m])
                                  * 100 if is_num(r.get(m)) and is_num(paper_foam.get(m))
                                  and float(paper_foam[m]) != 0 else None for m in metrics}
                rows.append(row)
    return rows


# ---------------------------------------------------------------------------- reference bed

def reference_dir(root: Path | None = None) -> Path:
    """The reference run's saved state (the package's, unless ``root`` is given)."""
    return (root or reference_root()) / REFERENCE_BED


def reference_window(t_last: float) -> tuple[float, float, bool]:
    """(start, end, decided): the last GOAL_WINDOW_S s after the start-up, and whether it
    is long enough (MIN_WINDOW_S) for the checks; a run still in its start-up averages
    its second half, shown but not checked."""
    if t_last - STARTUP_S >= 0.5:
        start = max(STARTUP_S, t_last - GOAL_WINDOW_S)
    else:
        start = t_last / 2
    return start, t_last, t_last - start >= MIN_WINDOW_S - 1e-9


def reference_paper_rows() -> dict[str, dict[str, str]]:
    """Table 4 and 5 rows at the reference run's 2.0 Umf by source (values as printed)."""
    out: dict[str, dict[str, str]] = {}
    for key in ("table4", "table5"):
        for r in paper_data.table(key):
            if abs(float(r["u_over_umf"]) - REFERENCE_U_OVER_UMF) < 1e-6:
                out.setdefault(r["source"], {}).update(r)
    return out


def load_reference(root: Path | None = None) -> dict[str, Any] | None:
    """Statistics, maps and provenance of the reference run (None when not shipped)."""
    sdir = reference_dir(root)
    if not (sdir / STATE_FILE).is_file():
        return None
    state = json.loads((sdir / STATE_FILE).read_text())
    params = dict(state["parameters"])
    series = read_series(sdir)
    if not len(series["time"]):
        return None
    t_last = float(series["time"][-1])
    w0, w1, decided = reference_window(t_last)
    stats = statistics_with_se(sdir, params, w0, w1)
    result, arrays = collect_bed(sdir, {**params, "average_start": w0})
    return {"dir": sdir, "state": state, "params": params, "stats": stats,
            "budget": reference_budget(sdir, params),
            "decided": decided, "t_last": t_last, "series": series, "arrays": arrays,
            "particles_lost": result.get("particles_lost"),
            "mass_error_rel": result.get("mass_error_rel"),
            "paper_rows": reference_paper_rows(), "min_window_s": MIN_WINDOW_S}


BUDGET_BATCH_S = 0.25  # a few bubble cycles (~3 Hz): the budget's batches


def reference_budget(sdir: Path, params: dict[str, Any]) -> dict[str, float] | None:
    """Where the reference run's Δp·A − (W + dP_z/dt) goes, from the budget its reducer
    kept at every snapshot (``reduced/coupling.csv``; recorded from 2.49 s on), over
    everything recorded after the start-up (None when nothing was)."""
    b = read_budget(sdir)
    sel = b["time"] > STARTUP_S
    t = b["time"][sel]
    pressure = read_pressure_blocks(sdir)  # time means, a live case's steps or a state's
    if len(t) < 2 or not pressure:
        return None
    t_mom, pz = momentum_series(sdir, params)
    area = params["width"] * params["depth"]
    dp_area = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"],
                               params["gas_density"]) * area
    return budget_split(t, b["drag_N"][sel], b["transmitted_N"][sel],
                        b["collision_fz_N"][sel], t_mom, pz, pressure["time"], dp_area,
                        bed_weight_pa(params) * area, gas_weight_n(params), float(t[0]),
                        float(t[-1]), BUDGET_BATCH_S)


# ---------------------------------------------------------------------------- quick bed

def quick_case(results: Path) -> Path | None:
    """The quick bed's case under ``results`` (``bed/u2umf/case``), once it reduced."""
    case = results / "bed" / "u2umf" / "case"
    return case if (case / "reduced" / "series.csv").is_file() else None


def balances(case: Path) -> dict[str, Any]:
    """The particle mass against the initial one at every snapshot, and Δp·A against the
    bed weight plus the particles' rate of momentum change between snapshots."""
    params = case_params(case)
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


def load_quick_bed(results: Path, ref_root: Path | None = None) -> dict[str, Any]:
    """What the quick bed's checks need: its case, the reference store and the round-off
    noise kept with it, the quick bed's deviations from the reference run at each shared
    time (None without a store or a noise) and its balances."""
    case = quick_case(results)
    ref = reference_dir(ref_root)
    out: dict[str, Any] = {"case": case, "ref": ref, "noise_file": NOISE_FILE,
                           "quantities": ALL_QUANTITIES, "noise": {}, "dev": None,
                           "members": noise_members(ref)}
    if case is None:
        return out
    noise = read_noise(ref)
    if (ref / "reduced" / "series.csv").is_file() and noise:
        t_max = float(read_series(case)["time"][-1])
        out.update(noise=noise, t_max=t_max, dev=deviations(case, ref, t_max),
                   not_round_off=not_round_off(case, ref, t_max))
    out["balances"] = balances(case)
    return out


# ---------------------------------------------------------------------------- ergun

def load_ergun(layout: paths.Layout) -> SectionData:
    sec = paths.SECTIONS["ergun"]
    data = SectionData("ergun", sec.command)
    data.table_path = layout.table("ergun")
    data.images = layout.images("ergun")
    if data.table_path is None:
        return data
    df = read_csv(data.table_path, data.problems)
    data.freshness = freshness("ergun", data.table_path, df)
    if df is None:
        return data
    df = numeric(df, ["u_m_s", "u_over_umf", "dp_Pa", "dp_std_Pa", "dp_ergun_Pa",
                      "dp_bed_weight_Pa", "voidage", "wall_s"])
    if "u_over_umf" in df.columns:
        df = df.sort_values("u_over_umf")
    df = df.reset_index(drop=True)
    df["dev_ergun_pct"] = _rel_pct(col(df, "dp_Pa"), col(df, "dp_ergun_Pa"))
    df["dev_weight_pct"] = _rel_pct(col(df, "dp_Pa"), col(df, "dp_bed_weight_Pa"))
    df["check"] = ergun_range(col(df, "u_over_umf"))
    data.df = df
    data.extra["ergun"] = load_ergun_extra(data.table_path)
    return data


def load_ergun_extra(table_path: Path | None) -> dict[str, Any]:
    """What ``dpmval ergun`` writes next to ``ergun.csv`` (paper Fig. 12 on the paper's
    bed): ``ergun.json`` (packing, Umf), the mesh study ``mesh_sensitivity.csv`` and the
    bed runs' fluidized windows ``fluidized.csv``; each left out when missing."""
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


# ---------------------------------------------------------------------------- bench

def flatten(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """A nested JSON object as (dotted key, value) rows; short lists joined."""
    out: list[tuple[str, Any]] = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, list):
        if len(obj) <= 8 and all(not isinstance(v, dict | list) for v in obj):
            out.append((prefix[:-1], ", ".join(str(v) for v in obj)))
        else:
            out.append((prefix[:-1], f"[{len(obj)} items]"))
    else:
        out.append((prefix[:-1], obj))
    return out


def load_bench(layout: paths.Layout) -> SectionData:
    sec = paths.SECTIONS["bench"]
    data = SectionData("bench", sec.command)
    files = layout.tables("bench")
    data.images = layout.images("bench")
    data.series = layout.series("bench")
    entries = []
    for path in files:
        try:
            obj = json.loads(path.read_text())
        except Exception as exc:  # noqa: BLE001
            data.problems.append(f"{path.name}: unreadable ({type(exc).__name__})")
            continue
        entries.append({"name": path.stem, "path": path, "items": flatten(obj), "obj": obj,
                        "mtime": path.stat().st_mtime})
    tables: list[dict[str, Any]] = []
    for path in data.series:
        df = read_csv(path, data.problems)
        if df is not None and not df.empty:
            tables.append({"name": path.stem, "path": path, "df": df})
    data.extra.update(entries=entries, tables=tables)
    if entries or tables:
        data.df = pd.DataFrame({"n": [len(entries) + len(tables)]})
        data.table_path = (files or [t["path"] for t in tables])[0]
        data.freshness = freshness("bench", data.table_path, None)
        newest = max([e["mtime"] for e in entries] + [t["path"].stat().st_mtime
                                                        for t in tables])
        data.freshness.written_at = newest
        if data.freshness.code_changed_at is not None:
            data.freshness.stale = data.freshness.code_changed_at > newest + 1.0
    return data


# ---------------------------------------------------------------------------- oblique

def load_oblique(results: Path, collisions: SectionData) -> dict[str, Any]:
    """What ``dpmval oblique`` writes (``oblique/oblique.csv``, ``oblique_summary.json``,
    two figures; ``present`` False when there are none) and Table 2's rows of the
    collision results with the continuous-time theory. An error computing the latter is
    kept (``error``): the checks and the section then say so."""
    root = Path(results) / "oblique"
    out: dict[str, Any] = {"present": False, "dir": root, "command": OBLIQUE_COMMAND,
                           "problems": [], "table2": None, "table2_params": {},
                           "error": None}
    try:
        out["table2"] = table2_rows(collisions)
        if out["table2"] is not None:
            cases = load_cases()
            out["table2_params"] = {int(c): dict(cases[int(c)].params)
                                    for c in out["table2"]["case"]}
    except Exception as exc:  # noqa: BLE001 - shown as the section's failure
        log.exception("oblique: Table 2 rows failed")
        out["error"] = exc
    table = root / "oblique.csv"
    if not table.is_file():
        return out
    try:
        df = pd.read_csv(table)
        out["summary"] = json.loads((root / "oblique_summary.json").read_text())
    except (OSError, ValueError, pd.errors.EmptyDataError) as exc:
        out["problems"].append(f"could not read {table}: {exc}")
        return out
    out.update(present=not df.empty, df=df, table=table,
               written=time.strftime("%Y-%m-%d %H:%M", time.localtime(table.stat().st_mtime)),
               images=[(root / name, cap) for name, cap in OBLIQUE_FIGURES
                       if (root / name).is_file()])
    return out


def table2_rows(collisions: SectionData) -> pd.DataFrame | None:
    """Table 2's rows of collisions.csv (main backend) with the continuous-time theory."""
    if not collisions.present or not {"jt_Ns", "table", "case"} <= set(collisions.frame.columns):
        return None
    df = collisions.frame
    main = collisions.extra.get("main_backend", "openfoam")
    rows = df[(df["table"] == 2) & (df["backend"] == main)].copy()
    if rows.empty:
        return None
    cases = load_cases()
    cont = []
    for _, r in rows.iterrows():
        p = cases[int(r["case"])].params
        measured = [to_float(r.get(k)) for k in ("vn_in_m_s", "slip_in_m_s")]
        # the run's own incidence (frame of the deepest sample), as its rigid-body theory
        cont.append(continuous_theory(p, *measured)["jt_Ns"]
                    if all(map(math.isfinite, measured)) else continuous_theory(p)["jt_Ns"])
    rows["jt_continuous_Ns"] = cont
    rows["jt_vs_continuous_pct"] = [100 * (a - b) / b if b else float("nan")
                                    for a, b in zip(rows["jt_Ns"], cont, strict=True)]
    return rows
