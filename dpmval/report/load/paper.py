"""The paper's tables as the report reads them (the package's copy, :mod:`dpmval.paper`).
"""

from __future__ import annotations

import io

import pandas as pd

from dpmval import paper as paper_data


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
