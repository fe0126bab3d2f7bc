"""The paper's numbers, shipped inside the package: the one loader for all of them.

Fernandes et al. (2018), Tables 1-5 (``table*.csv``, transcribed in the project's
``shared/paper/`` folder and copied here unchanged, with its ``README.md`` saying what was
inferred where the paper is unclear), the collision set-up inferred from the tables
(``inferred_setup.csv``) and every check's tolerance with where it comes from
(``tolerances.csv``). The collision suites, the reference DEM and the report all read them
here, through :mod:`importlib.resources`, so a bare clone or a wheel installed anywhere
has them; nothing looks for a folder beside the repository.
"""

from __future__ import annotations

import csv
import functools
import io
import sys
from importlib import resources
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # typing only (importlib.resources.abc is 3.11+)
    if sys.version_info >= (3, 11):
        from importlib.resources.abc import Traversable
    else:
        from importlib.abc import Traversable

#: short name -> file of the paper's tables
TABLES = {
    "table1": "table1_normal_collision.csv",
    "table2": "table2_tangential_collision.csv",
    "table3": "table3_bed_parameters.csv",
    "table4": "table4_bed_expansion.csv",
    "table5": "table5_bed_energy.csv",
}
#: every data file of the package (what the comparison with ``shared/paper`` covers)
TRANSCRIBED = (*TABLES.values(), "README.md")
HARNESS_FILES = ("inferred_setup.csv", "tolerances.csv")


def files() -> Traversable:
    """The packaged folder (a real folder in every install dpmval supports)."""
    return resources.files(__name__)


def location() -> str:
    """Where the tables are read from, for the report's provenance line."""
    return str(files())


def read_text(name: str) -> str:
    """One of the packaged files, as text (``name`` as in :data:`TABLES` values)."""
    return (files() / name).read_text(encoding="utf-8")


@functools.cache
def rows(name: str) -> tuple[dict[str, str], ...]:
    """A packaged CSV's rows as printed (read once; callers must not modify them)."""
    return tuple(csv.DictReader(io.StringIO(read_text(name))))


def table(key: str) -> list[dict[str, str]]:
    """A table's rows as printed (strings), ``key`` in :data:`TABLES` (``"table1"``...)."""
    return [dict(r) for r in rows(TABLES[key])]


def _values(name: str) -> dict[str, str]:
    return {r["name"]: r["value"] for r in rows(name)}


def setup(name: str) -> float:
    """A number of the inferred set-up (``inferred_setup.csv``: the collisions', the bed's
    statistics window)."""
    return float(_values("inferred_setup.csv")[name])


def setup_cases(name: str) -> tuple[int, ...]:
    """A list of case numbers of the inferred set-up (``8;9;10``)."""
    return tuple(int(v) for v in _values("inferred_setup.csv")[name].split(";"))


def tolerance(name: str) -> float:
    """A check's tolerance (``tolerances.csv``; its ``source`` column says why)."""
    return float(_values("tolerances.csv")[name])


def tolerance_source(name: str) -> str:
    """Where a tolerance comes from (the paper or physics), for the report."""
    return next(r["source"] for r in rows("tolerances.csv") if r["name"] == name)


def bed_parameters() -> dict[str, str]:
    """Table 3 (and the bed set-up of Sect. 4.2): name -> value as printed."""
    return {r["name"]: r["value"] for r in table("table3")}
