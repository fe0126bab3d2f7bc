"""The bed section: ``bed_summary.csv``, the runs' time series and the Table 4/5
analogue rows (the paper's sources, then this run, per velocity).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.report import paths
from dpmval.report.fmt import is_num
from dpmval.report.load.common import numeric, read_csv, time_col
from dpmval.report.model import SectionData
from dpmval.report.provenance import freshness
from dpmval.scenes.bed.outputs import TABLE4, TABLE5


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
            u = json.loads(meta.read_text(encoding="utf-8")).get("parameters", {}).get("u_over_umf")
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
        tcol = time_col(df)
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
                code = r.get("backend") if isinstance(r.get("backend"), str) else ""
                code = "" if code in ("", "openfoam") else code
                row = {"source": f"this run ({code})" if code else "this run", "code": code,
                       "u": u, "kind": "run",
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
