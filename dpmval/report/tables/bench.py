"""The benchmark section's tables: each bench JSON and any small CSV.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from dpmval.report.fmt import (
    is_num,
    sig,
    when,
)
from dpmval.report.load.bench import flatten
from dpmval.report.model import SectionData
from dpmval.report.tables.cells import Table, cell, num


def bench_tables(sec: SectionData) -> list[Table]:
    tables = []
    for i, e in enumerate(sec.extra.get("entries", [])):
        obj = e.get("obj")
        nested = {}
        items = e["items"]
        if isinstance(obj, dict):
            # a dict of uniform dicts (e.g. one entry per backend/stiffness) -> its own table
            nested = {k: v for k, v in obj.items() if isinstance(v, dict) and v
                      and all(isinstance(x, dict) for x in v.values())
                      and len({tuple(x) for x in v.values()}) == 1}
            items = flatten({k: v for k, v in obj.items() if k not in nested})
        t = Table(f"table-bench-{i}", f"Benchmark {e['name']} ({e['path'].name}, "
                  f"{when(e['mtime'])})", ["quantity", "value"])
        for k, v in items:
            t.add([cell(k), cell(sig(v, 4) if is_num(v) else v, "num" if is_num(v) else "")])
        tables.append(t)
        for j, (name, sub) in enumerate(nested.items()):
            inner = list(next(iter(sub.values())))
            st = Table(f"table-bench-{i}-{j}", f"{e['name']}: {name}", [""] + inner)
            for rk, rv in sub.items():
                st.add([cell(rk)] + [num(rv.get(c), 4) if is_num(rv.get(c)) else
                                     cell(rv.get(c)) for c in inner])
            tables.append(st)
    return tables


def csv_table(tid: str, caption: str, df: pd.DataFrame, max_cols: int = 14) -> Table:
    """Any small CSV as a table (numbers to 4 significant figures)."""
    cols = list(df.columns[:max_cols])
    t = Table(tid, caption, cols)
    for _, r in df.iterrows():
        t.add([num(r[c], 4) if is_num(r[c]) and not isinstance(r[c], np.bool_)
               else cell("" if pd.isna(r[c]) else r[c])
               for c in cols])
    if len(df.columns) > max_cols:
        t.note = f"{len(df.columns) - max_cols} more column(s) in the CSV."
    return t
