"""Two bed runs against each other, column by column of Tables 4-5, within their SEs.

Two runs of one model (DPMFoam against refdem on the same case, issue 30 item 3; or
DPMFoam at two settings, issue 25 item 6) are two realisations of one stationary bed:
their window means differ by the noise of two finite windows unless the code or the
setting moves the statistic. So the test is the difference against its own noise:

    |a - b| <= bed_codes_se · sqrt(SE_a² + SE_b²)       (2 combined SE, ~95 % two-sided)

each side over its own stationary window (:mod:`dpmval.metrics.stationarity`: after its
last switch, from MSER-5's cut, ≥ 3 s). A column is n/a while either window is not
decided, or either value or SE is missing; the number is kept beside the n/a, so a reader
sees where it is heading. Pure: statistics in, verdicts out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from dpmval import paper
from dpmval.metrics.tables45 import COLUMNS

TOL_CODES_SE = paper.tolerance("bed_codes_se")


@dataclass(frozen=True)
class ColumnComparison:
    key: str
    label: str
    unit: str
    a: float
    a_se: float
    b: float
    b_se: float
    diff: float          # a - b
    combined_se: float   # sqrt(SE_a² + SE_b²)
    z: float             # diff / combined_se (nan without an SE)
    status: str          # pass | fail | n/a
    detail: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _num(stats: Mapping[str, Any] | None, key: str) -> float:
    v = (stats or {}).get(key)
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.nan


def compare_column(key: str, se_key: str, label: str, unit: str,
                   a: Mapping[str, Any] | None, b: Mapping[str, Any] | None,
                   decided: tuple[bool, bool], why_not: str = "") -> ColumnComparison:
    """One column (module docstring); ``why_not`` says why a window is not decided."""
    va, sa, vb, sb = _num(a, key), _num(a, se_key), _num(b, key), _num(b, se_key)
    diff = va - vb
    comb = math.hypot(sa, sb)
    z = diff / comb if comb > 0 else math.nan
    if not all(decided):
        status, detail = "n/a", why_not or "a window is not decided"
    elif not all(math.isfinite(v) for v in (va, sa, vb, sb)):
        status, detail = "n/a", "a value or its SE is missing"
    elif comb == 0.0:
        status = "pass" if diff == 0.0 else "fail"
        detail = "both SEs are zero"
    else:
        status = "pass" if abs(diff) <= TOL_CODES_SE * comb else "fail"
        detail = f"{abs(z):.2f} combined SE (bound {TOL_CODES_SE:g})"
    return ColumnComparison(key, label, unit, va, sa, vb, sb, diff, comb, z, status, detail)


def compare_tables45(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None,
                     decided: tuple[bool, bool], why_not: str = ""
                     ) -> list[ColumnComparison]:
    """Every column of Tables 4-5 (:data:`dpmval.metrics.tables45.COLUMNS`)."""
    return [compare_column(c.key, c.se_key, c.label, c.unit, a, b, decided, why_not)
            for c in COLUMNS]


def overall(columns: Sequence[ColumnComparison]) -> str:
    """fail if any column fails, pass if every judged one passes, n/a if none is judged."""
    states = {c.status for c in columns}
    return "fail" if "fail" in states else ("pass" if "pass" in states else "n/a")
