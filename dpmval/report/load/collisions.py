"""The collision section: ``collisions.csv`` joined with the paper's Tables 1-2, the
force-time curves, the scene's per-case checks and the reference DEM's agreement.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpmval import paper as paper_data
from dpmval.report import paths
from dpmval.report.fmt import is_num
from dpmval.report.load.common import backend_of, case_number, numeric, read_csv, rel_pct, time_col
from dpmval.report.model import Curve, SectionData, col
from dpmval.report.provenance import freshness

# Paper constants (Sect. 4.1) used only when a results table does not carry them
THEORY_IMPULSE_NORMAL = paper_data.setup("impulse_theory_normal")
THEORY_IMPULSE_TANGENTIAL = paper_data.setup("impulse_theory_tangential")
TANGENTIAL_CASES = range(26, 38)

BACKEND_MAIN = ("openfoam", "dpmfoam")
COLLISION_METRICS = ("impulse_Ns", "interp_max_m", "e_estimated", "t_collision_s",
                     "peak_force_N")


def read_curves(files: list[Path], problems: list[str]) -> list[Curve]:
    curves: list[Curve] = []
    for path in files:
        df = read_csv(path, problems)
        if df is None or df.empty:
            continue
        tcol = time_col(df)
        fcols = [c for c in df.columns if "force" in c.lower()]
        if tcol is None or not fcols:
            continue
        exact = [c for c in fcols if c.lower() in ("force_n", "force", "f_n")]
        named = [c for c in fcols if backend_of(c, "") in ("refdem", "openfoam")]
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
                case_number(path.stem)
            for fc in fcols:
                backend = gmap.get("backend") or backend_of(fc, backend_of(path.stem))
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
    data.extra["inferences"] = note.read_text(encoding="utf-8") if note else None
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
    out["dev_impulse_pct"] = rel_pct(col(out, "impulse_Ns"), out["paper_impulse_Ns"])
    out["dev_interp_pct"] = rel_pct(col(out, "interp_max_m"), out["paper_interp_max_m"])
    out["dev_e"] = col(out, "e_estimated") - out["paper_e_estimated"]
    out["dev_t_pct"] = rel_pct(col(out, "t_collision_s"), out["paper_t_collision_s"])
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
                obj = json.loads(path.read_text(encoding="utf-8"))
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
