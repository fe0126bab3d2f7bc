"""The cell every table draws: a :class:`Table` of cells the template renders alike,
and the cell builders (a number, a signed deviation coloured by its tolerance, a
paper value as printed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dpmval.report.fmt import (
    is_num,
    pct,
    sig,
)


@dataclass
class Table:
    """A rendered table: the template draws every Table the same way (tests parse it)."""

    id: str
    caption: str
    columns: list[str]
    rows: list[list[dict[str, Any]]] = field(default_factory=list)
    note: str = ""
    groups: list[tuple[str, int]] = field(default_factory=list)  # header row above columns

    def add(self, cells: list[Any], cls: str = "") -> None:
        row = [c if isinstance(c, dict) else {"text": c} for c in cells]
        if cls:
            for c in row:
                c["cls"] = (c.get("cls", "") + " " + cls).strip()
        self.rows.append(row)


def cell(text: Any, cls: str = "", title: str = "") -> dict[str, Any]:
    return {"text": "–" if text is None else str(text), "cls": cls, "title": title}


def dev_cell(value: Any, tol: float | None, decimals: int = 2) -> dict[str, Any]:
    """A signed percentage, red when outside ``tol`` (if given)."""
    if not is_num(value):
        return cell("–")
    cls = "num"
    if tol is not None:
        cls += " bad" if abs(float(value)) > tol else " good"
    return cell(pct(value, decimals), cls)


def num(value: Any, n: int = 4) -> dict[str, Any]:
    return cell(sig(value, n), "num")




def pnum(r: dict[str, Any], m: str, n: int) -> dict[str, Any]:
    """A paper value as the paper prints it, or this run's value to ``n`` figures."""
    text = (r.get("raw") or {}).get(m)
    if text not in (None, ""):
        return cell(text, "num")
    return num(r.get(m), n)
