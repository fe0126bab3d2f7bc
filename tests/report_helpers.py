"""Shared helpers of the report tests: parse the generated HTML's tables with html.parser."""

from __future__ import annotations

import shutil
from html.parser import HTMLParser
from pathlib import Path

FIXTURES = Path(__file__).resolve().parent / "data" / "report_fixtures" / "results"


class TableParser(HTMLParser):
    """Collects every <table id=...>: its header rows and body rows as cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, dict[str, list]] = {}
        self.images: list[str] = []
        self.ids: set[str] = set()
        self._table: str | None = None
        self._section = ""
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "table":
            self._table = a.get("id", f"anon{len(self.tables)}")
            self.tables[self._table] = {"head": [], "body": []}
        elif tag in ("thead", "tbody"):
            self._section = "head" if tag == "thead" else "body"
        elif tag == "tr" and self._table:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(a.get("src", ""))

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "tr" and self._row is not None and self._table:
            self.tables[self._table][self._section or "body"].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None
            self._section = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(html: str) -> TableParser:
    p = TableParser()
    p.feed(html)
    return p


def copy_fixtures(dest: Path) -> Path:
    """Copy the fixtures with fresh file times (so they are newer than the code)."""
    shutil.copytree(FIXTURES, dest, copy_function=shutil.copy)
    return dest


def as_float(text: str) -> float:
    return float(text.replace("−", "-").replace("%", "").replace("+", "").strip())
