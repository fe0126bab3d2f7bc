"""DPMFoam v1912's known behaviour, shipped inside the package: the report's second verdict.

The paper's tables (:mod:`dpmval.paper`) say what DPMFoam *should* give; this baseline
says what DPMFoam v1912 *does* give, check by check, as measured by this project: the
value, its noise band and, where v1912 misses the paper or theory, the cause with its
reference (docs/oblique.md, docs/bed.md). Six checks fail against the paper on every
machine; without a baseline ``make validate`` could never tell a regression from that
known state.

One JSON file per baseline (``dpmfoam-v1912.json``, written by ``dpmval baseline
update``): ``provenance`` (commit, OpenFOAM build, date, the results folders measured)
and ``rows``, one per (check key, scope):

* ``value``: the number the check's verdict is about, measured on the main results;
* ``low``/``high``: the noise band, made from that number's values on the main results
  and the *members* (the same validations rerun on another rank count, another machine or
  with a round-off perturbation); a count or an exact quantity has ``low == high``; both
  null where no spread has been measured yet (then only pass/fail is compared: a band
  from one realisation would be a guess);
* ``samples``: every realisation's value, the main results' first (empty in a file
  written before they were kept): the band is made from them
  (:func:`dpmval.metrics.bands.prediction_band`: the range joined with the 99 % prediction
  interval for one more realisation, so a fresh machine's chaotic bed leaves it about 1 time
  in 100 per row instead of 1 in 2);
* ``band_source``: which members the band was measured over, and how;
* ``status``: pass or fail against the paper/theory when measured;
* ``cause``, ``reference``: why v1912 gives it (kept over updates: knowledge, not a
  measurement);
* ``from_state``: the row is the shipped reference run's own (its checks are computed
  from ``dpmval/reference_runs/``, not from the results under test), so its value
  follows the state and its code instead of being stored.

A user with another solver build keeps their own (``dpmval baseline update --out FILE``,
then ``--baseline FILE`` or ``DPMVAL_BASELINE=FILE``). Nothing here compares: the
verdicts are :mod:`dpmval.report.baseline`'s.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from dpmval.errors import ParameterError

SHIPPED = "dpmfoam-v1912.json"
GATES = ("paper", "baseline")  # what ``--gate`` judges against
ENV = "DPMVAL_BASELINE"
FORMAT = 1


@dataclass(frozen=True)
class Row:
    """One check's known value and band (see the module docstring)."""

    key: str
    scope: str
    name: str
    status: str
    value: float | None
    low: float | None
    high: float | None
    band_source: str = ""
    cause: str = ""
    reference: str = ""
    unit: str = ""
    from_state: bool = False
    samples: tuple[float, ...] = ()

    def within(self, value: float) -> bool:
        """Inside the band (its ends included)."""
        return (self.low is not None and self.high is not None
                and self.low <= value <= self.high)


@dataclass
class Baseline:
    """A baseline file's rows by (key, scope), its provenance and where it was read."""

    rows: dict[tuple[str, str], Row]
    provenance: dict[str, Any] = field(default_factory=dict)
    path: str = ""

    @property
    def label(self) -> str:
        """What the baseline is of ("DPMFoam v1912"), for the verdict sentence."""
        return str(self.provenance.get("label") or "the baseline")

    def row(self, key: str, scope: str) -> Row | None:
        return self.rows.get((key, scope))

    def by_key(self, key: str) -> list[Row]:
        return [r for (k, _), r in self.rows.items() if k == key]


def shipped_path() -> Path:
    """The package's own baseline file."""
    return Path(str(resources.files(__name__) / SHIPPED))


def default_path() -> Path:
    """``$DPMVAL_BASELINE`` when set, else the shipped file."""
    env = os.environ.get(ENV)
    return Path(env) if env else shipped_path()


def load(path: Path | str | None = None) -> Baseline:
    """The baseline at ``path`` (default :func:`default_path`).

    :class:`~dpmval.errors.ParameterError` when the file is missing or not a baseline: a
    gate against nothing must not pass silently.
    """
    p = Path(path) if path is not None else default_path()
    what = "--baseline" if path is not None else (ENV if os.environ.get(ENV) else "baseline")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        rows = [Row(**{**r, "samples": tuple(float(v) for v in r.get("samples", ()))})
                for r in data["rows"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParameterError(what, str(p), f"a baseline file written by `dpmval baseline "
                             f"update` ({type(exc).__name__}: {exc})") from None
    return Baseline({(r.key, r.scope): r for r in rows}, dict(data.get("provenance", {})),
                    str(p))


def dumps(rows: list[Row], provenance: dict[str, Any]) -> str:
    """The file's text: provenance, then one row per line (diffs read row by row)."""
    body = ",\n".join("  " + json.dumps(asdict(r), ensure_ascii=False)
                      for r in sorted(rows, key=lambda r: (r.key, r.scope)))
    head = json.dumps({"format": FORMAT, "provenance": provenance}, indent=1,
                      ensure_ascii=False)[:-2]
    return f'{head},\n "rows": [\n{body}\n ]\n}}\n'
