"""The benchmark section: every ``bench/*.json`` flattened to rows, and its CSVs.
"""

from __future__ import annotations

import json
from typing import Any

import pandas as pd

from dpmval.report import paths
from dpmval.report.load.common import read_csv
from dpmval.report.model import SectionData
from dpmval.report.provenance import freshness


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
            obj = json.loads(path.read_text(encoding="utf-8"))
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
