"""Every check's second verdict: against the baseline of DPMFoam v1912's known behaviour.

The first verdict (pass/fail, :mod:`dpmval.report.checks`) is against the paper or
theory, and six checks fail it on every machine: v1912 resets its tangential spring when
a contact slides, and the quick bed's momentum balance misses by a measured 45 % of the
bed weight (docs/oblique.md, docs/bed.md). The second verdict is against what v1912 was
measured to give (:mod:`dpmval.baseline`):

* ``as known``: the value is inside its baseline band (a failure then is one of the
  known deviations, unchanged);
* ``better`` / ``worse``: outside the band, closer to / farther from the paper (|value|
  smaller or larger: every check's value is an error, a deviation, a ratio to a bound or
  a count). Both are news: an unchanged solver that suddenly does better is as
  suspicious as one that does worse;
* ``new failure``: fails against the paper where the baseline passed, or has no
  baseline row for its scope (a profile or case set never measured) and fails;
* ``new``: passes, but the baseline never measured this scope;
* ``no result``: the check is missing or not applicable.

Checks of the shipped reference run (anchor ``bed-reference``) are computed from
``dpmval/reference_runs/``, not from the results under test, so their baseline is that
state itself (``from_state``): known by construction, whatever its windows and columns.

:func:`gate` turns the verdicts into an exit code (``--gate paper|baseline``) and
:func:`sentence` into the one line the banner and ``dpmval validate`` end with; a baseline
is measured from results folders by :mod:`dpmval.report.baseline_update`.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpmval import baseline as baseline_data
from dpmval.baseline import GATES, Baseline, Row
from dpmval.report.model import Check

MOVED = ("better", "worse")
GATED = ("new failure", *MOVED)  # what --gate baseline exits 1 on
REFERENCE_ANCHOR = "bed-reference"
STATE_CAUSE = ("the shipped reference run's own statistics (dpmval/reference_runs/"
               "bed-u2umf), not the results under test; docs/bed.md")


@dataclass
class Verdict:
    """A check against its baseline row: ``kind`` (see the module docstring), a one-line
    ``text`` saying why, and the row (None: not in the baseline)."""

    kind: str
    text: str
    row: Row | None = None

    @property
    def cause(self) -> str:
        return self.row.cause if self.row is not None else ""


def slug(text: str) -> str:
    """A stable key from a check's section and name (checks that set none)."""
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def check_key(c: Check) -> str:
    return c.key or f"{c.section}.{slug(c.name)}"


def fmt_value(v: float | None, unit: str = "") -> str:
    if v is None or not math.isfinite(v):
        return "–"
    text = f"{v:.4g}"
    return f"{text} {unit}".strip()


def band_text(row: Row) -> str:
    """The band as a reader can tell its ends apart: 'exactly 0', '15.98 ± 2e-11' (a
    round-off band, far below the value's printed digits), or '2.9e-12 … 3.2e-12'."""
    if row.low is None or row.high is None:
        return "no band"
    if row.low == row.high:
        return f"exactly {fmt_value(row.low)}"
    if f"{row.low:.4g}" == f"{row.high:.4g}" and row.value is not None:
        half = max(row.high - row.value, row.value - row.low)
        return f"{fmt_value(row.value)} ± {half:.1g}"
    return f"{fmt_value(row.low)} … {fmt_value(row.high)}"


def verdict(c: Check, base: Baseline) -> Verdict:
    """One check against the baseline (see the module docstring)."""
    key = check_key(c)
    if c.status not in ("pass", "fail"):
        return Verdict("no result", f"{c.status}: nothing to compare")
    if c.anchor == REFERENCE_ANCHOR:
        row = base.row(key, c.scope) or next(iter(base.by_key(key)), None)
        state_row = Row(key, c.scope, c.name, c.status, c.value, c.value, c.value,
                        "the shipped state", row.cause if row and row.cause else
                        STATE_CAUSE, row.reference if row else "docs/bed.md",
                        from_state=True)
        return Verdict("as known", "the shipped reference run's own value: its baseline is "
                       "the state itself", state_row)
    if c.value is None or not math.isfinite(c.value):
        return Verdict("no result", "no value to compare")
    row = base.row(key, c.scope)
    if row is None:
        other = sorted(r.scope for r in base.by_key(key))
        where = (f"baseline measured it over {', '.join(other)} only" if other
                 else "not in the baseline")
        return (Verdict("new failure", f"fails; {where}") if c.status == "fail"
                else Verdict("new", where))
    if row.low is None or row.high is None:  # a value no member has measured a spread of
        if c.status == row.status:
            return Verdict("as known", f"{c.status}s as known; its band is not measured yet, "
                           "so only pass/fail is compared", row)
        return Verdict("new failure" if c.status == "fail" else "better",
                       f"{c.status}s now (the baseline: {row.status}); band not measured", row)
    if row.within(c.value):
        if c.status == row.status:
            return Verdict("as known", f"{fmt_value(c.value)} within {band_text(row)}", row)
        kind = "new failure" if c.status == "fail" else "better"
        return Verdict(kind, f"{fmt_value(c.value)} within {band_text(row)} but it "
                       f"{'fails' if c.status == 'fail' else 'passes'} now (the baseline: "
                       f"{row.status}): the tolerance changed", row)
    base_v = row.value if row.value is not None else math.nan
    moved = (f"{fmt_value(base_v)} → {fmt_value(c.value)} (band {band_text(row)})")
    if c.status == "fail" and row.status == "pass":
        return Verdict("new failure", moved, row)
    kind = "better" if abs(c.value) < abs(base_v) else "worse"
    return Verdict(kind, moved, row)


def compare(checks: list[Check], base: Baseline | None) -> None:
    """Set each check's ``baseline`` verdict (None without a baseline)."""
    for c in checks:
        c.baseline = verdict(c, base) if base is not None else None


def counts(checks: list[Check]) -> dict[str, int]:
    out = {s: sum(c.status == s for c in checks) for s in ("pass", "fail", "missing", "n/a")}
    for kind in ("as known", "better", "worse", "new failure", "new"):
        out[kind] = sum(c.baseline is not None and c.baseline.kind == kind for c in checks)
    return out


def _plural(n: int, word: str, many: str | None = None) -> str:
    return f"{n} {word if n == 1 else (many or word + 's')}"


def sentence(checks: list[Check], base: Baseline | None) -> str:
    """Both verdicts in one sentence: "16 pass, 6 fail against the paper — all 6 known
    deviations of DPMFoam v1912, unchanged"."""
    n = counts(checks)
    head = f"{n['pass']} pass, {n['fail']} fail"
    if n["missing"]:
        head += f", {n['missing']} missing"
    head += " against the paper"
    if base is None:
        return head + " (no baseline to compare with)"
    label = base.label
    fails = [c for c in checks if c.status == "fail"]
    known = [c for c in fails if c.baseline and c.baseline.kind == "as known"]
    new = [c for c in checks if c.baseline and c.baseline.kind == "new failure"]
    moved = [c for c in checks if c.baseline and c.baseline.kind in MOVED]
    if not new and not moved:
        if not fails:
            return f"{head} — as in the baseline of {label}"
        if len(fails) == 1:
            return f"{head} — the known deviation of {label}, unchanged"
        return f"{head} — all {len(fails)} known deviations of {label}, unchanged"
    parts = []
    if known:
        parts.append(_plural(len(known), "known deviation") + f" of {label}, unchanged")
    if new:
        parts.append(_plural(len(new), "new failure") + ": "
                     + "; ".join(c.name for c in new))
    if moved:
        parts.append(_plural(len(moved), "value") + " outside the baseline band: "
                     + "; ".join(f"{c.name} {c.baseline.kind}, {c.baseline.text}"
                                 for c in moved))
    return f"{head} — " + "; ".join(parts)


def gate(checks: list[Check], mode: str) -> list[Check]:
    """The checks that make ``--gate mode`` exit 1 (none: exit 0)."""
    if mode == "paper":
        return [c for c in checks if c.status == "fail"]
    if mode == "baseline":
        return [c for c in checks if c.baseline is not None and c.baseline.kind in GATED]
    raise ValueError(f"gate {mode!r}: one of {', '.join(GATES)}")


def gate_lines(checks: list[Check], mode: str) -> list[str]:
    """What a failed gate names, one line per check."""
    if mode == "paper":
        return [f"{c.name} [{c.scope}]: {c.measured} ({c.tolerance})" for c in gate(checks, mode)]
    return [f"{c.name} [{c.scope}]: {c.baseline.kind}, {c.baseline.text}"
            for c in gate(checks, mode)]


# ---------------------------------------------------------------------------- measuring

def member_note(folder: Path) -> str:
    """What a member is (the first line of ``FOLDER/MEMBER``, else the folder's name)."""
    try:
        line = (folder / "MEMBER").read_text(encoding="utf-8").strip().splitlines()[0]
        return f"{folder.name} ({line})"
    except (OSError, IndexError):
        return folder.name


def provenance(results: list[Path], members: dict[str, list[Check]], git: dict[str, str],
               foam: dict[str, Any], version: str) -> dict[str, Any]:
    """What the measured baseline came from (written into its file)."""
    return {"label": f"DPMFoam {foam.get('version', '?')}",
            "measured": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "commit": git.get("commit", "?"), "uncommitted_changes": git.get("dirty", "?"),
            "dpmval": version, "openfoam": foam.get("version", "?"),
            "openfoam_build": foam.get("build", "?"), "results": [str(r) for r in results],
            "members": list(members)}


def load_baseline(path: Path | str | None) -> Baseline:
    """The baseline at ``path`` (default: ``$DPMVAL_BASELINE`` or the shipped one)."""
    return baseline_data.load(path)
