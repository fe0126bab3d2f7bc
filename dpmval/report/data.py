"""Load whatever results exist, join them with the paper's tables and evaluate the checks.

Nothing here raises on missing or malformed results: a loader returns ``None`` (or an
empty list) and records why in ``problems``, so the report can say so.
"""

from __future__ import annotations

import io
import json
import logging
import math
import re
import subprocess
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpmval import paper as paper_data
from dpmval.report import ergun as report_ergun
from dpmval.report import paths
from dpmval.report.fmt import is_num, pct, sig

log = logging.getLogger(__name__)

# Paper constants (Sect. 4.1) used only when a results table does not carry them, and the
# checks' tolerances (shown next to every pass/fail line): all from the packaged paper data
THEORY_IMPULSE_NORMAL = paper_data.setup("impulse_theory_normal")
THEORY_IMPULSE_TANGENTIAL = paper_data.setup("impulse_theory_tangential")
NORMAL_CASES = range(1, 26)
TANGENTIAL_CASES = range(26, 38)
IMPULSE_EXEMPT = paper_data.setup_cases("large_error_cases")  # impulse inaccurate: high E, large dt
TOL_IMPULSE_THEORY_PCT = paper_data.tolerance("impulse_vs_theory_pct")
TOL_IMPULSE_PAPER_PCT = paper_data.tolerance("impulse_vs_paper_pct")
TOL_INTERP_PAPER_PCT = paper_data.tolerance("interp_vs_paper_pct")
TOL_REFDEM_REL = paper_data.tolerance("refdem_vs_dpmfoam_rel")
TOL_ERGUN_PCT = paper_data.tolerance("ergun_pct")
ERGUN_BELOW_UMF = paper_data.tolerance("ergun_below_umf")
TOL_BED_WEIGHT_PCT = paper_data.tolerance("bed_weight_pct")
BED_WEIGHT_ABOVE_UMF = paper_data.tolerance("bed_weight_above_umf")

BACKEND_MAIN = ("openfoam", "dpmfoam")
COLLISION_METRICS = ("impulse_Ns", "interp_max_m", "e_estimated", "t_collision_s",
                     "peak_force_N")


@dataclass
class Check:
    section: str
    name: str
    tolerance: str
    status: str  # pass | fail | missing | n/a
    measured: str = ""
    detail: str = ""
    anchor: str = ""
    stale: bool = False  # the results behind it may be older than the code producing them
    computed: str = ""  # when the results behind it were written


@dataclass
class Freshness:
    """When a section's results were computed and whether code changed since."""

    written_at: float | None = None  # results table mtime (or newest stored_at)
    run_at: tuple[float, float] | None = None  # oldest/newest solver run (stored_at)
    code_changed_at: float | None = None
    code_file: str = ""
    stale: bool = False
    source: str = ""


@dataclass
class Curve:
    case: int | None
    backend: str
    t: np.ndarray
    f: np.ndarray
    path: Path
    label: str = ""


@dataclass
class SectionData:
    name: str
    command: str
    table_path: Path | None = None
    df: pd.DataFrame | None = None
    images: list[Path] = field(default_factory=list)
    series: list[Path] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    freshness: Freshness = field(default_factory=Freshness)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def present(self) -> bool:
        return self.df is not None and len(self.df) > 0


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


def col(df: pd.DataFrame, name: str) -> pd.Series:
    """The column, or all-NaN if the table does not have it."""
    if name in df.columns:
        return pd.to_numeric(df[name], errors="coerce")
    return pd.Series(np.nan, index=df.index)


def parse_time(value: Any) -> float | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if is_num(value):
        v = float(value)
        return v if v > 1e8 else None  # epoch seconds only
    text = str(value).strip()
    for fmt in ("%Y-%m-%dT%H:%M:%S%z", "%Y-%m-%dT%H:%M:%S", "%Y-%m-%d %H:%M:%S",
                "%Y-%m-%dT%H:%M:%S.%f%z", "%Y-%m-%dT%H:%M:%S.%f"):
        try:
            return datetime.strptime(text, fmt).timestamp()
        except ValueError:
            continue
    try:
        return datetime.fromisoformat(text).timestamp()
    except ValueError:
        return None


def cache_entry(key: Any) -> dict[str, Any] | None:
    """The cached result.json of a case key (stored_at, parameters), if the cache has it."""
    if not isinstance(key, str) or len(key) < 8:
        return None
    try:
        from dpmval.cache import ResultCache

        meta = ResultCache().path(key) / "result.json"
        if meta.is_file():
            return json.loads(meta.read_text())
    except Exception:  # noqa: BLE001
        return None
    return None


def freshness(section: str, table: Path | None, df: pd.DataFrame | None,
              repo_root: Path = paths.REPO_ROOT) -> Freshness:
    fr = Freshness()
    if table is None:
        return fr
    fr.written_at = table.stat().st_mtime
    fr.source = "file time of " + table.name
    stamps: list[float] = []
    if df is not None:
        for name in ("stored_at", "computed_at"):
            if name in df.columns:
                stamps = [t for t in (parse_time(v) for v in df[name]) if t is not None]
                if stamps:
                    break
        if not stamps and "key" in df.columns:
            for key in df["key"].dropna().unique()[:500]:
                entry = cache_entry(key)
                t = parse_time(entry.get("stored_at")) if entry else None
                if t is not None:
                    stamps.append(t)
    if stamps:
        fr.run_at = (min(stamps), max(stamps))
    newest = None
    for p in paths.producer_files(section, repo_root):
        m = p.stat().st_mtime
        if newest is None or m > newest[0]:
            newest = (m, p)
    if newest is not None:
        fr.code_changed_at = newest[0]
        fr.code_file = str(newest[1].relative_to(repo_root))
        fr.stale = newest[0] > fr.written_at + 1.0
    return fr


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
            case = int(case) if is_num(case) else _case_number(path.stem)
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


def _rel_pct(a: pd.Series, b: pd.Series) -> pd.Series:
    return (a - b) / b.where(b != 0) * 100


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


def collision_checks(data: SectionData) -> list[Check]:
    # Cases 8-10 (E = 5e10 at dt = 1e-5: ~1 step per contact) are exempt from all three
    # per-case checks: the paper itself calls their impulse inaccurate, and an unresolved
    # contact's numbers depend on where the few samples fall, so they need not match it.
    ex = "; cases 8–10 exempt"
    names = [
        ("Impulse vs theory m·Δv", f"|error| ≤ {TOL_IMPULSE_THEORY_PCT:g} %{ex}"),
        ("Impulse vs paper's DPMFoam", f"|deviation| ≤ {TOL_IMPULSE_PAPER_PCT:g} %{ex}"),
        ("Max interpenetration vs paper", f"|deviation| ≤ {TOL_INTERP_PAPER_PCT:g} %{ex}"),
        ("Reference DEM vs DPMFoam", f"relative difference ≤ {TOL_REFDEM_REL:g}"),
    ]
    if not data.present:
        return [Check("collisions", n, t, "missing", detail=f"run `{data.command}`",
                      anchor="collisions") for n, t in names]
    df = data.df
    out = []
    sel = df[~df["case"].isin(IMPULSE_EXEMPT)]
    out.append(_worst_check("collisions", *names[0], sel, "impulse_error_pct",
                            TOL_IMPULSE_THEORY_PCT, "impulse error"))
    out.append(_worst_check("collisions", *names[1], sel, "dev_impulse_pct",
                            TOL_IMPULSE_PAPER_PCT, "impulse deviation"))
    out.append(_worst_check("collisions", *names[2], sel, "dev_interp_pct",
                            TOL_INTERP_PAPER_PCT, "interpenetration deviation"))
    agree = data.extra.get("agreement")
    if agree is None or agree.empty:
        out.append(Check("collisions", *names[3], "missing",
                         detail="no reference-DEM rows (backend=refdem) or agreement file "
                         f"in the collision results; run `{data.command}` with the reference "
                         "DEM", anchor="collisions-refdem"))
    else:
        i = agree["max_rel_diff"].astype(float).idxmax()
        worst = float(agree.at[i, "max_rel_diff"])
        case = agree.at[i, "case"]
        status = "pass" if worst <= TOL_REFDEM_REL else "fail"
        n_bad = int((agree["max_rel_diff"].astype(float) > TOL_REFDEM_REL).sum())
        out.append(Check("collisions", *names[3], status, measured=sig(worst, 2),
                         detail=f"worst: case {case} ({agree.at[i, 'quantity']}); "
                         f"{len(agree)} case(s) compared, {n_bad} outside",
                         anchor="collisions-refdem"))
    return out


def _worst_check(section: str, name: str, tol_text: str, df: pd.DataFrame, column: str,
                 tol: float, what: str) -> Check:
    vals = col(df, column)
    ok = vals.notna()
    if not ok.any():
        return Check(section, name, tol_text, "n/a", detail=f"no {what} values",
                     anchor=section)
    absval = vals[ok].abs()
    i = absval.idxmax()
    worst = vals[i]
    n_bad = int((absval > tol).sum())
    status = "pass" if n_bad == 0 else "fail"
    bad_cases = df.loc[absval[absval > tol].index, "case"].tolist() if "case" in df else []
    detail = f"worst: case {int(df.at[i, 'case'])}; {int(ok.sum())} case(s) checked"
    if n_bad:
        detail += f", {n_bad} outside (cases {', '.join(str(c) for c in bad_cases[:12])}"
        detail += "…)" if len(bad_cases) > 12 else ")"
    return Check(section, name, tol_text, status, measured=pct(worst), detail=detail,
                 anchor=section)


# ---------------------------------------------------------------------------- bed

BED_METRICS = ("mean_bed_height_m", "rms_bed_height_m", "expansion_frequency_Hz", "E_tot_J",
               "E_pot_pct", "E_gran_pct", "E_conv_pct", "E_rot_pct")


# the expansion frequency needs >= 2 periods above the spectrum's main lobe (2 / T):
# a shorter averaging window leaves it undefined (NaN), which is not a failure
FREQ_WINDOW_S = 2.0


def _window_s(row: pd.Series) -> float | None:
    """Length of a run's averaging window: window columns, else the simulated time."""
    if is_num(row.get("window_start_s")) and is_num(row.get("window_end_s")):
        return float(row["window_end_s"]) - float(row["window_start_s"])
    return float(row["simulated_s"]) if is_num(row.get("simulated_s")) else None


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
        groups = [(None, df)]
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
    df = numeric(df, ["u_over_umf", *BED_METRICS, "wall_s", "simulated_s", "n_particles",
                      "np", "particles_lost", "n_particles_end", "n_particles_start"])
    data.df = df.reset_index(drop=True)
    if len(heights) == 0 and len(energies) == 0:
        data.problems.append("no bed time-series CSVs (columns t_s, mean height, E_*_J)")
    return data


def bed_checks(data: SectionData) -> list[Check]:
    n1 = ("Bed metrics finite", "every metric of bed_summary.csv is a finite number")
    n2 = ("No particle lost", "particle count at the end = at the start (0 lost)")
    if not data.present:
        return [Check("bed", *n, "missing", detail=f"run `{data.command}`", anchor="bed")
                for n in (n1, n2)]
    df = data.df
    have = [c for c in BED_METRICS if c in df.columns]
    missing_cols = [c for c in BED_METRICS if c not in df.columns]
    bad, unresolved = [], []
    for c in have:
        for i, v in df[c].items():
            if is_num(v):
                continue
            where = (f"{c} at u/Umf={sig(df.at[i, 'u_over_umf'], 3)}"
                     if "u_over_umf" in df else c)
            span = _window_s(df.loc[i])
            if c == "expansion_frequency_Hz" and span is not None and span < FREQ_WINDOW_S:
                unresolved.append(f"{where} ({sig(span, 2)} s window)")
            else:
                bad.append(where)
    status = "fail" if bad else "pass"
    if not have:
        status = "n/a"
    detail = f"{len(have)} metric(s) × {len(df)} run(s)"
    if bad:
        detail += "; not finite: " + ", ".join(bad[:6])
    if unresolved:
        detail += (f"; no frequency resolvable (windows < {FREQ_WINDOW_S:g} s cannot hold "
                   "2 periods of the paper's 1.4-2.6 Hz): " + ", ".join(unresolved[:6]))
    if missing_cols:
        detail += "; columns absent: " + ", ".join(missing_cols)
    checks = [Check("bed", *n1, status, measured=f"{len(bad)} non-finite", detail=detail,
                    anchor="bed")]
    lost = None
    how = ""
    if "particles_lost" in df.columns:
        lost = df["particles_lost"]
        how = "particles_lost column"
    elif "n_particles_start" in df.columns and "n_particles_end" in df.columns:
        lost = df["n_particles_start"] - df["n_particles_end"]
        how = "n_particles_start − n_particles_end"
    elif "n_particles_end" in df.columns and "n_particles" in df.columns:
        lost = df["n_particles"] - df["n_particles_end"]
        how = "n_particles − n_particles_end"
    counts = data.extra.get("counts") or []
    if lost is not None and lost.notna().any():
        total = int(lost.fillna(0).clip(lower=0).sum())
        checks.append(Check("bed", *n2, "pass" if total == 0 and lost.notna().all()
                            else "fail", measured=f"{total} lost",
                            detail=f"from {how}, {len(df)} run(s)", anchor="bed"))
    elif counts:
        total = sum(max(c["first"] - c["min"], 0) for c in counts)
        checks.append(Check("bed", *n2, "pass" if total == 0 else "fail",
                            measured=f"{total} lost",
                            detail=f"particle count over time in {len(counts)} series",
                            anchor="bed"))
    else:
        checks.append(Check("bed", *n2, "n/a",
                            detail="results carry no particle count at start and end "
                            "(particles_lost or n_particles_start/n_particles_end)",
                            anchor="bed"))
    return checks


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
    u = col(df, "u_over_umf")
    df["check"] = np.where(u < ERGUN_BELOW_UMF, "ergun",
                           np.where(u > BED_WEIGHT_ABOVE_UMF, "weight", ""))
    data.df = df
    data.extra["ergun"] = report_ergun.load_extra(data.table_path)
    return data


def ergun_checks(data: SectionData) -> list[Check]:
    n1 = (f"Δp vs Ergun below {ERGUN_BELOW_UMF:g} Umf", f"|deviation| ≤ {TOL_ERGUN_PCT:g} %")
    n2 = (f"Δp vs bed weight above {BED_WEIGHT_ABOVE_UMF:g} Umf",
          f"|deviation| ≤ {TOL_BED_WEIGHT_PCT:g} %")
    if not data.present:
        return [Check("ergun", *n, "missing", detail=f"run `{data.command}`", anchor="ergun")
                for n in (n1, n2)]
    df = data.df.copy()
    df["case"] = range(1, len(df) + 1)
    out = []
    for (name, tol_text), sel, column, tol in (
            (n1, df["check"] == "ergun", "dev_ergun_pct", TOL_ERGUN_PCT),
            (n2, df["check"] == "weight", "dev_weight_pct", TOL_BED_WEIGHT_PCT)):
        sub = df[sel]
        vals = col(sub, column).dropna()
        if vals.empty:
            out.append(Check("ergun", name, tol_text, "n/a",
                             detail="no velocity in this range", anchor="ergun"))
            continue
        i = vals.abs().idxmax()
        n_bad = int((vals.abs() > tol).sum())
        out.append(Check("ergun", name, tol_text, "pass" if n_bad == 0 else "fail",
                         measured=pct(vals[i]),
                         detail=f"worst at u/Umf = {sig(sub.at[i, 'u_over_umf'], 3)}; "
                         f"{len(vals)} point(s), {n_bad} outside", anchor="ergun"))
    out.extend(report_ergun.fluidized_checks(data, Check, TOL_BED_WEIGHT_PCT))
    return out


# ---------------------------------------------------------------------------- bench

def _flatten(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_flatten(v, f"{prefix}{k}."))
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
        entries.append({"name": path.stem, "path": path, "items": _flatten(obj), "obj": obj,
                        "mtime": path.stat().st_mtime})
    tables = []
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


# ---------------------------------------------------------------------------- provenance

def git_info(repo_root: Path = paths.REPO_ROOT) -> dict[str, str]:
    def run(*args: str) -> str:
        try:
            out = subprocess.run(["git", *args], cwd=repo_root, capture_output=True,
                                 text=True, timeout=10)
            return out.stdout.strip() if out.returncode == 0 else ""
        except (OSError, subprocess.TimeoutExpired):
            return ""
    commit = run("rev-parse", "HEAD")
    dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    return {"commit": commit or "unknown (not a git checkout)", "dirty": "yes" if dirty else
            "no", "describe": run("log", "-1", "--format=%h %cs %s")}


def foam_info() -> dict[str, Any]:
    try:
        from dpmval.foam.env import find_foam

        return find_foam().describe()
    except Exception as exc:  # noqa: BLE001 - the report still builds without OpenFOAM
        from dpmval.foam.env import usable_cores

        return {"version": "not found", "build": f"{type(exc).__name__}",
                "cores": usable_cores(), "solver_path": "–", "mpirun": "–"}


def sidecar(data: SectionData, row: pd.Series) -> dict[str, Any] | None:
    """A run's own result.json beside the table (``bed/<label>/result.json``), if any."""
    if data.table_path is None:
        return None
    base = data.table_path.parent
    label = row.get("label")
    candidates = [base / label / "result.json"] if isinstance(label, str) else []
    if not candidates:
        candidates = sorted(base.glob("*/result.json"))
    for path in candidates:
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        u = (meta.get("parameters") or {}).get("u_over_umf")
        if isinstance(label, str) or (is_num(u) and is_num(row.get("u_over_umf"))
                                      and abs(float(u) - float(row["u_over_umf"])) < 1e-6):
            return meta
    return None


def provenance_rows(sections: dict[str, SectionData]) -> list[dict[str, Any]]:
    """One row per case/run: section, case, key, computed at, wall time, backend, np."""
    rows = []
    for name in ("collisions", "bed", "ergun"):
        data = sections.get(name)
        if data is None or not data.present:
            continue
        df = data.extra.get("all_rows", data.df)
        for _, r in df.iterrows():
            if name == "collisions":
                label = f"case {int(r['case'])}"
            elif "u_over_umf" in r and is_num(r["u_over_umf"]):
                label = f"u/Umf = {sig(r['u_over_umf'], 3)}"
            else:
                label = "–"
            key = r.get("key") if isinstance(r.get("key"), str) else None
            side = sidecar(data, r) if key is None else None
            if side:
                key = side.get("key") if isinstance(side.get("key"), str) else None
            entry = cache_entry(key) if key else None
            run_at = parse_time(r.get("stored_at")) or (parse_time(entry.get("stored_at"))
                                                        if entry else None)
            if run_at is None and side:
                run_at = parse_time(side.get("stored_at"))
            rows.append({"section": name, "case": label, "key": key, "run_at": run_at,
                         "written_at": data.freshness.written_at,
                         "stale": data.freshness.stale,
                         "wall_s": r.get("wall_s"), "backend": r.get("backend", "openfoam"),
                         "np": int(r["np"]) if is_num(r.get("np")) else "",
                         "in_cache": entry is not None})
    return rows


def now() -> float:
    return time.time()
