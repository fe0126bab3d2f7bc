"""``dpmval baseline update``: re-measure the baseline from results folders.

The value of each check comes from the main results folder, its band from its values on
that folder and every *member*: the same validations rerun on another rank count, another
machine or with a round-off perturbation (``--approach-speed`` × (1 + 1e-12), ``dpmval
oblique --perturb 1e-12``, ``dpmval bed --np 1``). The band is their range joined with the
99 % prediction interval for one more realisation (:mod:`dpmval.metrics.bands`: the range
alone is left by the next machine with probability 2/(n + 1)); the values are kept in the
row (``samples``), so a later member re-derives it. A member's folder may hold a one-line
``MEMBER`` file saying what it is; it is quoted in each row's band source. The file is
written with its provenance (commit, OpenFOAM build, date, the folders measured), so a
user with another solver build can keep their own baseline.

``dpmval baseline extend`` adds members to a baseline whose own folders are gone (another
machine's run of the same validations, say): each row keeps its value; its samples take in
every new member's value of the same check and scope and its band is re-derived from them
by the same rule (it may narrow: more realisations bound the next one more tightly, but
never below their range). A row written before samples were kept (no ``samples``) widens
its range to take the member in, as it did then. A member that fails a check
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
from dpmval.metrics.bands import band_rule, prediction_band
from dpmval.outdir import write_atomic
from dpmval.report.baseline import REFERENCE_ANCHOR, STATE_CAUSE, check_key, member_note, provenance
from dpmval.report.build import checks_of
from dpmval.report.model import Check
from dpmval.report.provenance import foam_info, git_info


def measure(main: list[Check], members: dict[str, list[Check]],
            previous: Baseline | None) -> list[Row]:
    """Baseline rows from the checks of the main results and of each member (name →
    checks): the value is the main results', the band made from the values of all of them
    (:func:`~dpmval.metrics.bands.prediction_band`), which are kept as its samples.

    A check no member measured keeps the previous baseline's band width around its new
    value (saying so), or gets no band (then only its pass/fail is compared). Causes and
    references are carried over from the previous baseline (knowledge, not measurement)."""
    rows = []
    for c in main:
        if c.status not in ("pass", "fail"):
            continue
        if c.anchor != REFERENCE_ANCHOR and (c.value is None or not math.isfinite(c.value)):
            continue
        key = check_key(c)
        prev = previous.row(key, c.scope) if previous else None
        known = prev or (next(iter(previous.by_key(key)), None) if previous else None)
        cause, ref = (known.cause, known.reference) if known else ("", "")
        if c.anchor == REFERENCE_ANCHOR:
            rows.append(Row(key, c.scope, c.name, c.status, c.value, c.value, c.value,
                            "the shipped state (recomputed from it on every report)",
                            cause or STATE_CAUSE, ref or "docs/bed.md", from_state=True))
            continue
        value = float(c.value)  # type: ignore[arg-type]  # finite: checked above
        vals, who = [value], []
        for name, checks in members.items():
            v = next((x.value for x in checks if check_key(x) == key and x.scope == c.scope
                      and x.status in ("pass", "fail") and x.value is not None
                      and math.isfinite(x.value)), None)
            if v is not None:
                vals.append(float(v))
                who.append(name)
        low: float | None
        high: float | None
        samples: tuple[float, ...] = ()
        if who:
            low, high = prediction_band(vals)
            samples = tuple(vals)
            source = f"{band_rule(len(vals))}: the main results and " + ", ".join(who)
        elif prev is not None and prev.low is not None and prev.high is not None \
                and prev.value is not None:
            low, high = value + prev.low - prev.value, value + prev.high - prev.value
            source = prev.band_source + " (width kept from the previous baseline)"
        else:  # a band from one realisation would be a guess: pass/fail only, until one is
            low = high = None
            source = "not measured: one realisation, no member (only pass/fail is compared)"
        rows.append(Row(key, c.scope, c.name, c.status, value, low, high, source, cause, ref,
                        samples=samples))
    return rows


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
    """Take ``members`` into ``base``'s bands (module docstring) and write it to ``out``
    (atomically); the rows written and the lines saying what was left out."""
    member_checks = {member_note(Path(m)): checks_of(m)[1] for m in members}
    rows, skipped = [], []
    for (key, scope), row in sorted(base.rows.items()):
        if row.from_state or row.low is None or row.high is None:
            rows.append(row)
            continue
        new, who = [], []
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
            new.append(float(c.value))  # type: ignore[arg-type]  # finite: checked above
            who.append(name)
        rows.append(_extended(row, new, who) if who else row)
    prov = dict(base.provenance)
    prov["members"] = [*prov.get("members", []),
                       *(f"{note}: {Path(m).name}" for note, m in
                         zip(member_checks, members, strict=True))]
    prov["extended"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    write_atomic(out, baseline_data.dumps(rows, prov))
    return rows, skipped


def _extended(row: Row, new: list[float], who: list[str]) -> Row:
    """``row`` with the members ``who``'s values ``new`` taken in (module docstring)."""
    if row.samples:
        samples = (*row.samples, *new)
        low, high = prediction_band(samples)
        who_before = row.band_source.removeprefix(band_rule(len(row.samples)) + ": ")
        return replace(row, low=low, high=high, samples=samples,
                       band_source=f"{band_rule(len(samples))}: {who_before}, "
                       + ", ".join(who))
    assert row.low is not None and row.high is not None  # rows without a band: skipped
    low, high = min(row.low, *new), max(row.high, *new)
    if (low, high) == (row.low, row.high):   # every member inside the band
        return row
    return replace(row, low=low, high=high,
                   band_source=f"{row.band_source}; widened by " + ", ".join(who))
