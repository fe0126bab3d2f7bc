"""A verdict for every column of Tables 4-5 at every velocity, against the paper's DPMFoam.

One rule per column, every number of it in ``dpmval/paper/tolerances.csv`` with its
source: a run's window statistic (mean ± SE over its :mod:`stationary window
<dpmval.metrics.stationarity>`) is within

    tolerance = max(bed_reference_pct,                     5 %: the paper's own "< 5 %"
                    bed_model_spread · spread of the paper's three models at that velocity,
                    bed_reference_se · SE)                 2 SE: what the window can resolve

of the paper's DPMFoam value, all relative to that value. The spread is max - min over
Goldschmidt's DPM, the paper's DPMFoam and TFM (two of them for E_rot: TFM has none): the
paper calls them alike, so a re-run of DPMFoam that lands among them agrees as well as
they do. A column is n/a until the window is decided (stationary and at least
``bed_min_window_s`` long), or when its value or SE is missing; a miss says by how much.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from dpmval import paper

TOL_FLOOR_PCT = paper.tolerance("bed_reference_pct")
TOL_SPREAD = paper.tolerance("bed_model_spread")
TOL_SE = paper.tolerance("bed_reference_se")
MODELS = ("DPM", "DPMFoam", "TFM")
REFERENCE = "DPMFoam"
VELOCITIES = (1.25, 1.5, 2.0)


@dataclass(frozen=True)
class Column:
    key: str        # the statistic's name (bed_summary.csv, statistics_with_se)
    se_key: str
    label: str
    unit: str
    table: str      # table4 | table5


COLUMNS = (
    Column("mean_bed_height_m", "mean_bed_height_se_m", "⟨h_p⟩_t", "m", "table4"),
    Column("rms_bed_height_m", "rms_bed_height_se_m", "RMS⟨h_p⟩", "m", "table4"),
    Column("expansion_frequency_Hz", "expansion_frequency_se_Hz", "expansion frequency",
           "Hz", "table4"),
    Column("E_tot_J", "E_tot_se_J", "E_tot", "J", "table5"),
    Column("E_pot_pct", "E_pot_se_pct", "E_pot/E_tot", "%", "table5"),
    Column("E_gran_pct", "E_gran_se_pct", "E_gran/E_tot", "%", "table5"),
    Column("E_conv_pct", "E_conv_se_pct", "E_conv/E_tot", "%", "table5"),
    Column("E_rot_pct", "E_rot_se_pct", "E_rot/E_tot", "%", "table5"),
)
BY_KEY = {c.key: c for c in COLUMNS}


def u_label(u: float) -> str:
    """A velocity as the paper prints it: 1.25, 1.5, 2.0."""
    return f"{u:.1f}" if abs(round(u, 1) - u) < 1e-9 else f"{u:g}"


def _close(a: float, b: float) -> bool:
    return abs(a - b) < 1e-6


def paper_rows(u_over_umf: float) -> dict[str, dict[str, float]]:
    """Tables 4-5 at one velocity: source -> {column: value} (blank cells left out)."""
    out: dict[str, dict[str, float]] = {}
    for key in ("table4", "table5"):
        for r in paper.table(key):
            if not _close(float(r["u_over_umf"]), u_over_umf):
                continue
            row = out.setdefault(r["source"], {})
            for c in COLUMNS:
                if c.table == key and (r.get(c.key) or "").strip():
                    row[c.key] = float(r[c.key])
    return out


def model_spread_pct(key: str, u_over_umf: float) -> float:
    """(max - min) over the paper's models at this velocity, % of its DPMFoam value."""
    rows = paper_rows(u_over_umf)
    vals = [rows[m][key] for m in MODELS if key in rows.get(m, {})]
    ref = rows.get(REFERENCE, {}).get(key)
    if ref is None or len(vals) < 2 or ref == 0:
        return math.nan
    return 100.0 * (max(vals) - min(vals)) / abs(ref)


def tolerance_pct(key: str, u_over_umf: float, se: float, ref: float
                  ) -> tuple[float, str]:
    """The column's tolerance in % of ``ref`` and which part of the rule sets it."""
    parts = {f"{TOL_FLOOR_PCT:g} % floor": TOL_FLOOR_PCT}
    spread = model_spread_pct(key, u_over_umf)
    if math.isfinite(spread):
        parts["the paper's model spread"] = TOL_SPREAD * spread
    if math.isfinite(se) and ref:
        parts[f"{TOL_SE:g} SE"] = TOL_SE * 100.0 * se / abs(ref)
    basis = max(parts, key=lambda k: parts[k])
    return parts[basis], basis


@dataclass(frozen=True)
class Verdict:
    key: str
    label: str
    unit: str
    u_over_umf: float
    value: float
    se: float
    paper: float         # the paper's DPMFoam value
    dev_pct: float       # (value - paper) / paper
    tol_pct: float
    basis: str           # which part of the rule set the tolerance
    status: str          # pass | fail | n/a
    miss_pct: float      # |dev| - tol when it fails (how far outside), else NaN
    detail: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and math.isfinite(float(v))


def column_verdict(key: str, u_over_umf: float, value: float, se: float,
                   decided: bool, why_not: str = "") -> Verdict:
    """One column at one velocity (``decided``: the window's; ``why_not`` when it is not)."""
    col = BY_KEY[key]
    ref = paper_rows(u_over_umf).get(REFERENCE, {}).get(key, math.nan)
    nan = math.nan
    have = _finite(value) and _finite(ref) and ref != 0
    dev = 100.0 * (value - ref) / abs(ref) if have else nan
    tol, basis = (tolerance_pct(key, u_over_umf, se, ref) if _finite(ref)
                  else (nan, ""))
    if not _finite(ref):
        status, detail = "n/a", "the paper has no DPMFoam value here"
    elif not decided:
        status, detail = "n/a", why_not or "the window is not decided"
    elif not _finite(value):
        status, detail = "n/a", "no value over the window"
    elif not _finite(se):
        status, detail = "n/a", "no standard error over the window"
    elif abs(dev) <= tol:
        status, detail = "pass", f"{dev:+.1f} % within ±{tol:.1f} % ({basis})"
    else:
        status = "fail"
        detail = (f"{dev:+.1f} % misses ±{tol:.1f} % ({basis}) by "
                  f"{abs(dev) - tol:.1f} points")
    miss = abs(dev) - tol if status == "fail" else nan
    return Verdict(key, col.label, col.unit, u_over_umf, float(value) if _finite(value)
                   else nan, float(se) if _finite(se) else nan, float(ref), dev, tol, basis,
                   status, miss, detail)


def verdicts(stats: Mapping[str, Any] | None, u_over_umf: float, decided: bool,
             why_not: str = "") -> list[Verdict]:
    """Every column of Tables 4-5 at one velocity (``stats``: ``statistics_with_se``'s
    keys; None: the velocity was not run)."""
    s = stats or {}
    return [column_verdict(c.key, u_over_umf, s.get(c.key, math.nan),
                           s.get(c.se_key, math.nan), decided and stats is not None,
                           why_not if stats is not None else "not run yet")
            for c in COLUMNS]


TREND_KEYS = ("mean_bed_height_m", "E_tot_J")


def trend_check(by_u: Mapping[float, Mapping[str, Any] | None],
                decided: Mapping[float, bool], key: str,
                velocities: Sequence[float] = VELOCITIES) -> dict[str, Any]:
    """Does ``key`` grow from each velocity to the next, as in every model of the paper?

    Each step's difference with its SE (the two windows' SEs in quadrature); pass when
    every step grows, fail when one falls by more than 2 SE (``bed_reference_se``), n/a
    while a velocity is missing or undecided - or when a step is within 2 SE of flat,
    which a finite window cannot order.
    """
    missing = [u for u in velocities if not by_u.get(u) or not decided.get(u)]
    steps = []
    for a, b in zip(velocities[:-1], velocities[1:], strict=True):
        sa, sb = by_u.get(a) or {}, by_u.get(b) or {}
        va, vb = sa.get(key, math.nan), sb.get(key, math.nan)
        se_key = BY_KEY[key].se_key
        se = math.hypot(sa.get(se_key, math.nan), sb.get(se_key, math.nan))
        steps.append({"from": a, "to": b, "diff": vb - va, "se": se})
    if missing:
        return {"key": key, "status": "n/a", "steps": steps,
                "detail": "not decided at " + ", ".join(f"{u_label(u)} Umf" for u in missing)}
    falls = [s for s in steps if s["diff"] < -TOL_SE * s["se"]]
    flat = [s for s in steps if abs(s["diff"]) <= TOL_SE * s["se"]]
    status = "fail" if falls else ("n/a" if flat else "pass")
    text = "; ".join(f"{u_label(s['from'])}→{u_label(s['to'])} Umf {s['diff']:+.3g} ± "
                     f"{s['se']:.2g}"
                     for s in steps)
    return {"key": key, "status": status, "steps": steps, "detail": text}
