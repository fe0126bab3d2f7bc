"""Where the report's numbers came from and when: freshness, cache entries, git, OpenFOAM.

Every table of the report says when its results were written and whether the code that
produces them changed since (a possibly stale result is flagged, not hidden); the
provenance section lists each case's key, run time and wall time. None of it raises: a
missing cache entry, git or OpenFOAM is shown as unknown.
"""

from __future__ import annotations

import json
import math
import subprocess
from datetime import datetime
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.cache import ResultCache
from dpmval.foam.env import find_foam, usable_cores
from dpmval.report import paths
from dpmval.report.fmt import is_num, sig
from dpmval.report.model import Freshness, SectionData


def parse_time(value: Any) -> float | None:
    """Epoch seconds from a number or an ISO-like time stamp (None: not a time)."""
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
        meta = ResultCache().path(key) / "result.json"
        if meta.is_file():
            return json.loads(meta.read_text(encoding="utf-8"))
    except Exception:  # noqa: BLE001
        return None
    return None


def freshness(section: str, table: Path | None, df: pd.DataFrame | None,
              repo_root: Path = paths.REPO_ROOT) -> Freshness:
    """When ``table`` was written, when its runs were, and whether its producers changed."""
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


def git_info(repo_root: Path = paths.REPO_ROOT) -> dict[str, str]:
    def run(*args: str) -> str:
        try:
            out = subprocess.run(["git", *args], cwd=repo_root, capture_output=True,
                                 text=True, encoding="utf-8", timeout=10)
            return out.stdout.strip() if out.returncode == 0 else ""
        except (OSError, subprocess.TimeoutExpired):
            return ""
    commit = run("rev-parse", "HEAD")
    dirty = bool(run("status", "--porcelain", "--untracked-files=no"))
    return {"commit": commit or "unknown (not a git checkout)", "dirty": "yes" if dirty else
            "no", "describe": run("log", "-1", "--format=%h %cs %s")}


def foam_info() -> dict[str, Any]:
    try:
        return find_foam().describe()
    except Exception as exc:  # noqa: BLE001 - the report still builds without OpenFOAM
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
            meta = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        u = (meta.get("parameters") or {}).get("u_over_umf")
        if isinstance(label, str) or (u is not None and is_num(u)
                                      and is_num(row.get("u_over_umf"))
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
        df = data.extra.get("all_rows", data.frame)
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
