"""Where the report looks for things: the ONE place that knows the results layout.

Every producer writes under a results root (``results/`` by default, ``--results DIR``)::

    results/collisions/collisions.csv        dpmval collisions (one row per case and backend)
    results/collisions/force_time.csv        force-time curves (case, backend, t_s, force_N)
    results/collisions/*.png                 Fig. 5 analogues
    results/bed/bed_summary.csv              dpmval bed --profile quick (one row per velocity)
    results/bed/<label>/series.csv           time series (time, mean_height_m, E_*_J, ...)
    results/bed/<label>/*.png                height/energy plots, solid-fraction maps
    results/ergun/ergun.csv                  dpmval ergun --profile quick
    results/ergun/*.png                      Fig. 12
    results/bench/<name>.json                dpmval bench (one summary per benchmark)
    results/bench/<name>/*.csv, *.png        run time vs error grids, Pareto fronts

Solver case folders live in the same trees (``<label>/case``, ``cases/``); globs are at most
one folder deep and never descend into them (see ``EXCLUDED_DIRS``).
Layouts of the producers may still shift, so each item is a list of candidate globs tried
in order; the first that matches wins. Change them here and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import dpmval

REPO_ROOT = Path(dpmval.__file__).resolve().parents[1]


@dataclass(frozen=True)
class Section:
    """One kind of result: where it lives, what makes it, and which code it depends on."""

    name: str
    subdir: str
    command: str  # the command that produces the results (shown when they are missing)
    table: tuple[str, ...] = ()  # candidate globs (relative to subdir) for the main table
    series: tuple[str, ...] = ()  # candidate globs for auxiliary CSVs (curves, time series)
    images: tuple[str, ...] = ("*.png", "*.svg", "*/*.png", "*/*.svg")
    extra: tuple[str, ...] = ()  # anything else (JSON, notes)
    # code whose change makes existing results possibly stale (globs relative to repo root)
    producers: tuple[str, ...] = field(default_factory=tuple)


SECTIONS: dict[str, Section] = {
    "collisions": Section(
        name="collisions", subdir="collisions", command="dpmval collisions",
        table=("collisions.csv", "*/collisions.csv"),
        series=("force_time.csv", "*force*.csv", "*curve*.csv", "curves/*.csv"),
        extra=("*refdem*.csv", "*refdem*.json", "*agreement*.csv", "*agreement*.json"),
        producers=("dpmval/commands/collisions.py", "dpmval/suites/collisions.py",
                   "dpmval/scenes/collision*.py",
                   "dpmval/refdem/**/*.py", "dpmval/execution/refdem.py",
                   "dpmval/physics/**/*.py", "case_templates/collision*/**/*"),
    ),
    "bed": Section(
        name="bed", subdir="bed", command="dpmval bed --profile quick",
        table=("bed_summary.csv", "*/bed_summary.csv"),
        series=("*/series.csv", "*series*.csv", "*/*timeseries*.csv"),
        producers=("dpmval/commands/bed.py", "dpmval/suites/bed.py", "dpmval/scenes/bed*.py",
                   "dpmval/metrics/**/*.py", "dpmval/physics/**/*.py",
                   "case_templates/bed*/**/*"),
    ),
    "ergun": Section(
        name="ergun", subdir="ergun", command="dpmval ergun --profile quick",
        table=("ergun.csv", "*/ergun.csv"),
        producers=("dpmval/commands/ergun.py", "dpmval/suites/ergun*.py",
                   "dpmval/scenes/ergun*.py",
                   "dpmval/scenes/bed*.py", "case_templates/bed*/**/*",
                   "case_templates/ergun*/**/*"),
    ),
    "bench": Section(
        name="bench", subdir="bench", command="dpmval bench all",
        table=("*.json", "*/*.json"), series=("*.csv", "*/*.csv"),
        producers=("dpmval/bench/**/*.py", "dpmval/commands/bench.py"),
    ),
}

# Notes written by other scenes that the report quotes verbatim (relative to the repo root).
NOTES = {
    "collision_inferences": "dpmval/scenes/collision/inferences.md",
}


# Folders the report never looks into: solver cases and their output.
EXCLUDED_DIRS = {"case", "cases", "runs", "cache", "constant", "system", "postProcessing",
                 "reduced", "dynamicCode", "0"}


def _excluded(rel: Path) -> bool:
    return any(part in EXCLUDED_DIRS or part.startswith("processor") for part in rel.parts[:-1])


class Layout:
    """Resolve the well-known paths under one results root; missing things give None/[]."""

    def __init__(self, root: Path | str):
        self.root = Path(root)

    def dir(self, section: str) -> Path:
        return self.root / SECTIONS[section].subdir

    def _glob(self, section: str, patterns: tuple[str, ...], first: bool) -> list[Path]:
        base = self.dir(section)
        if not base.is_dir():
            return []
        found: list[Path] = []
        for pattern in patterns:
            hits = sorted(p for p in base.glob(pattern)
                          if p.is_file() and not _excluded(p.relative_to(base)))
            if first and hits:
                return hits[:1]
            found.extend(h for h in hits if h not in found)
        return found

    def table(self, section: str) -> Path | None:
        hits = self._glob(section, SECTIONS[section].table, first=True)
        return hits[0] if hits else None

    def tables(self, section: str) -> list[Path]:
        return self._glob(section, SECTIONS[section].table, first=False)

    def series(self, section: str) -> list[Path]:
        main = self.table(section)
        return [p for p in self._glob(section, SECTIONS[section].series, first=False)
                if p != main]

    def images(self, section: str) -> list[Path]:
        return self._glob(section, SECTIONS[section].images, first=False)

    def extra(self, section: str) -> list[Path]:
        return self._glob(section, SECTIONS[section].extra, first=False)


def producer_files(section: str, repo_root: Path = REPO_ROOT) -> list[Path]:
    files: list[Path] = []
    for pattern in SECTIONS[section].producers:
        files.extend(p for p in repo_root.glob(pattern) if p.is_file()
                     and "__pycache__" not in p.parts)
    return sorted(set(files))


def note(name: str, repo_root: Path = REPO_ROOT) -> Path | None:
    path = repo_root / NOTES[name]
    return path if path.is_file() else None
