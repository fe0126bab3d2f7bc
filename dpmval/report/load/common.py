"""What every loader shares: a CSV read that records its problem instead of
raising, numeric columns, and the names results files use for cases, backends and time.
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd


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


def case_number(text: str) -> int | None:
    m = re.search(r"case[_\- ]?0*(\d+)", text, re.I) or re.search(r"(?<![\d.])0*(\d+)(?![\d.])",
                                                                     text)
    return int(m.group(1)) if m else None


def backend_of(text: str, default: str = "openfoam") -> str:
    low = text.lower()
    if "refdem" in low or "reference" in low:
        return "refdem"
    if "openfoam" in low or "dpmfoam" in low:
        return "openfoam"
    return default


def time_col(df: pd.DataFrame) -> str | None:
    for c in df.columns:
        if re.fullmatch(r"(t|time)(_\w+)?", c, re.I):
            return c
    return None


def rel_pct(a: pd.Series, b: pd.Series) -> pd.Series:
    return (a - b) / b.where(b != 0) * 100
