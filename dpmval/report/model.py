"""The plain data the report passes from loading to checks to rendering.

The loaders (:mod:`dpmval.report.load`) fill these, the rules (:mod:`dpmval.report.checks`)
read them and return :class:`Check` rows, the renderers (:mod:`dpmval.report.tables`,
:mod:`dpmval.report.html`) draw both. Keeping them in a module of their own is what lets
each of those three import it without importing one another.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd


def col(df: pd.DataFrame, name: str) -> pd.Series:
    """The column as numbers, or all-NaN if the table does not have it."""
    if name in df.columns:
        return pd.to_numeric(df[name], errors="coerce")
    return pd.Series(np.nan, index=df.index)


@dataclass
class Check:
    """One line of the summary table: a rule, its tolerance and what the results gave."""

    section: str
    name: str
    tolerance: str
    status: str  # pass | fail | missing | n/a
    measured: str = ""
    detail: str = ""
    anchor: str = ""
    stale: bool = False  # the results behind it may be older than the code producing them
    computed: str = ""  # when the results behind it were written
    # the baseline's handle on it (:mod:`dpmval.report.baseline`): a stable id, what the
    # value was measured over (a profile, a case set: a band holds for one scope only)
    # and the number the verdict is about (|value| smaller is better: every value is an
    # error, a deviation, a ratio to a bound or a count)
    key: str = ""
    scope: str = ""
    value: float | None = None
    short: str = ""  # the summary table's form of ``measured`` when that is long
    baseline: Any = None  # the verdict against the baseline (report.baseline.Verdict)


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
    """One force-time curve of a collision case and backend."""

    case: int | None
    backend: str
    t: np.ndarray
    f: np.ndarray
    path: Path
    label: str = ""


@dataclass
class SectionData:
    """What one section's results hold: its table, files, problems and extras."""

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

    @property
    def frame(self) -> pd.DataFrame:
        """The results table of a section that is :attr:`present` (an error without one)."""
        if self.df is None:
            raise ValueError(f"section {self.name!r} has no results table")
        return self.df


@dataclass
class Results:
    """Everything loaded from one results root (and the packaged reference run)."""

    root: Path
    paper: dict[str, pd.DataFrame]
    sections: dict[str, SectionData]
    oblique: dict[str, Any]
    reference: dict[str, Any] | None  # the reference bed run (None: not shipped / broken)
    quick_bed: dict[str, Any]  # the quick bed against the reference run (see load_quick_bed)
    problems: list[str] = field(default_factory=list)
    # the reference runs per velocity and their trend (load.reference.load_references)
    references: dict[str, Any] | None = None
