"""Number formatting for the report: significant figures, compact exponents, dashes for gaps."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any


def is_num(x: Any) -> bool:
    try:
        return x is not None and not isinstance(x, bool) and math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def to_float(x: Any) -> float:
    """``x`` as a float, NaN when it is not a finite number."""
    return float(x) if is_num(x) else float("nan")


def sig(x: Any, n: int = 4) -> str:
    """``x`` to ``n`` significant figures; exponents written compactly (4.048e-5)."""
    if x is None:
        return "–"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if v == 0:
        return "0"
    text = f"{v:.{n}g}"
    if "e" in text:
        mant, exp = text.split("e")
        text = f"{mant}e{int(exp)}"
    return text


def pct(x: Any, decimals: int = 2) -> str:
    """A percentage deviation with a sign: +0.69 %."""
    if not is_num(x):
        return "–"
    return f"{float(x):+.{decimals}f} %"


def fixed(x: Any, decimals: int = 2) -> str:
    if not is_num(x):
        return "–"
    return f"{float(x):.{decimals}f}"


def seconds(x: Any) -> str:
    """Wall time: 0.42 s, 12.3 s, 4 min 05 s, 2 h 03 min."""
    if not is_num(x):
        return "–"
    s = float(x)
    if s < 10:
        return f"{s:.2f} s"
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


def when(epoch: float | None) -> str:
    if epoch is None or not is_num(epoch):
        return "unknown"
    return time.strftime("%Y-%m-%d %H:%M", time.localtime(float(epoch)))


def case_range(cases: tuple[int, ...]) -> str:
    """Consecutive case numbers as printed: (8, 9, 10) -> '8–10'."""
    return f"{cases[0]}–{cases[-1]}" if len(cases) > 1 else str(cases[0])


def short_key(key: Any) -> str:
    if key is None or (isinstance(key, float) and math.isnan(key)) or str(key) == "":
        return "–"
    return str(key)[:12]


def run_name(case: Any) -> str:
    """A bed run's short name from its case path: ``results/bed/u2umf/case`` → ``u2umf``,
    a saved state ``.../reference_runs/bed-u2umf`` → ``bed-u2umf``."""
    path = Path(str(case))
    return (path.parent.name if path.name == "case" else path.name) or str(case)


SHORT_MAX = 28  # characters of a value in the summary table (its full text: the section)


def short_form(text: str, limit: int = SHORT_MAX) -> str:
    """A value's summary-table form: itself when short, else its first clause (up to a
    ';', ',' or '(' within ``limit``), else cut at a word, ending in '…'."""
    text = text.strip()
    if len(text) <= limit:
        return text
    head = text[:limit]
    cut = max(head.rfind(sep) for sep in (";", ",", " ("))
    if cut < limit // 3:
        cut = head.rfind(" ")
    return (head[:cut] if cut > 0 else head).rstrip(" ,;(") + " …"
