"""``dpmval baseline update``: re-measure the baseline from results folders.

The value of each check comes from the main results folder, its band from the range over
that folder and every *member*: the same validations rerun on another rank count, another
machine or with a round-off perturbation (``--approach-speed`` × (1 + 1e-12), ``dpmval
oblique --perturb 1e-12``, ``dpmval bed --np 1``). A member's folder may hold a one-line
``MEMBER`` file saying what it is; it is quoted in each row's band source. The file is
written with its provenance (commit, OpenFOAM build, date, the folders measured), so a
user with another solver build can keep their own baseline.

``dpmval baseline extend`` adds members to a baseline whose own folders are gone (another
machine's run of the same validations, say): each row keeps its value, and its band grows to
take in every new member's value of the same check and scope. A member that fails a check
the baseline passes (or passes one it fails) is not a realisation of that behaviour: its
value is left out, and listed.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import dpmval
from dpmval import baseline as baseline_data
from dpmval.baseline import Baseline, Row
from dpmval.errors import ParameterError
from dpmval.outdir import write_atomic
from dpmval.report.baseline import check_key, measure, member_note, provenance
from dpmval.report.build import checks_of
from dpmval.report.provenance import foam_info, git_info


def update(results: list[Path], members: list[Path], out: Path,
           previous: Baseline | None) -> list[Row]:
    """Measure and write the baseline ``out`` (atomically) from the main results folders
    (the first holding a check's scope gives its value) and the members; the rows
    written."""
    main, seen = [], set()
    for folder in results:
        for c in checks_of(folder)[1]:
            if c.status in ("pass", "fail") and (c.key, c.scope) not in seen:
                seen.add((c.key, c.scope))
                main.append(c)
    member_checks = {member_note(Path(m)): checks_of(m)[1] for m in members}
    rows = measure(main, member_checks, previous)
    if not rows:
        raise ParameterError("--results", ", ".join(map(str, results)), "results folders "
                             "with at least one check that passed or failed (these have none)")
    prov = provenance([Path(r) for r in results], member_checks, git_info(),
                      foam_info(), dpmval.__version__)
    # folder names, not paths: a shipped baseline must not hold one machine's paths
    prov["results"] = [Path(r).name for r in results]
    prov["members"] = [f"{note}: {Path(m).name}" for note, m in
                       zip(member_checks, members, strict=True)]
    write_atomic(out, baseline_data.dumps(rows, prov))
    return rows


def extend(base: Baseline, members: list[Path], out: Path) -> tuple[list[Row], list[str]]:
    """Widen ``base``'s bands by ``members`` (module docstring) and write it to ``out``
    (atomically); the rows written and the lines saying what was left out."""
    member_checks = {member_note(Path(m)): checks_of(m)[1] for m in members}
    rows, skipped = [], []
    for (key, scope), row in sorted(base.rows.items()):
        if row.from_state or row.low is None or row.high is None:
            rows.append(row)
            continue
        low, high, who = row.low, row.high, []
        for name, checks in member_checks.items():
            c = next((x for x in checks if check_key(x) == key and x.scope == scope
                      and x.value is not None and math.isfinite(x.value)), None)
            if c is None or c.status not in ("pass", "fail"):
                continue
            if c.status != row.status:
                verb = {"pass": "passes", "fail": "fails"}
                skipped.append(f"{key} [{scope}]: {name} {verb[c.status]} where the baseline "
                               f"{verb.get(row.status, row.status)} (left out)")
                continue
            v = float(c.value)  # type: ignore[arg-type]  # finite: checked above
            low, high = min(low, v), max(high, v)
            who.append(name)
        if who and (low, high) != (row.low, row.high):   # a member outside the band
            row = replace(row, low=low, high=high,
                          band_source=f"{row.band_source}; widened by " + ", ".join(who))
        rows.append(row)
    prov = dict(base.provenance)
    prov["members"] = [*prov.get("members", []),
                       *(f"{note}: {Path(m).name}" for note, m in
                         zip(member_checks, members, strict=True))]
    prov["extended"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    write_atomic(out, baseline_data.dumps(rows, prov))
    return rows, skipped
