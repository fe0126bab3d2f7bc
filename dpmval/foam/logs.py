"""Parse a DPMFoam log into one row per time step (pandas).

Columns: ``time``, ``courant_mean``, ``courant_max``, ``cont_local``, ``cont_global``,
``cont_cumulative`` (last corrector of the step), ``subcycles`` (move-collide),
``n_parcels``, ``mass``, ``momentum_x/y/z``, ``momentum_mag``, ``ke_linear``,
``ke_rotational``, ``execution_s``, ``clock_s``, ``p_iters``.
"""

from __future__ import annotations

import re
from pathlib import Path

_NUM = r"([-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|nan|inf))"
_PATTERNS: list[tuple[re.Pattern[str], tuple[str, ...]]] = [
    (re.compile(rf"^Courant Number mean: {_NUM} max: {_NUM}"), ("courant_mean", "courant_max")),
    (re.compile(rf"^time step continuity errors : sum local = {_NUM}, global = {_NUM}, "
                rf"cumulative = {_NUM}"), ("cont_local", "cont_global", "cont_cumulative")),
    (re.compile(rf"^\s*{_NUM} move-collide subCycles"), ("subcycles",)),
    (re.compile(rf"^\s*Current number of parcels\s*=\s*{_NUM}"), ("n_parcels",)),
    (re.compile(rf"^\s*Current mass in system\s*=\s*{_NUM}"), ("mass",)),
    (re.compile(rf"^\s*Linear momentum\s*=\s*\({_NUM} {_NUM} {_NUM}\)"),
     ("momentum_x", "momentum_y", "momentum_z")),
    (re.compile(rf"^\s*\|Linear momentum\|\s*=\s*{_NUM}"), ("momentum_mag",)),
    (re.compile(rf"^\s*Linear kinetic energy\s*=\s*{_NUM}"), ("ke_linear",)),
    (re.compile(rf"^\s*Rotational kinetic energy\s*=\s*{_NUM}"), ("ke_rotational",)),
    (re.compile(rf"^ExecutionTime = {_NUM} s\s+ClockTime = {_NUM} s"),
     ("execution_s", "clock_s")),
]
_TIME_RE = re.compile(rf"^Time = {_NUM}\s*$")
_P_ITERS_RE = re.compile(r"Solving for p,.*No Iterations (\d+)")


def parse_log_lines(lines):
    """Yield one dict per time step from an iterable of log lines.

    The Courant line is printed just before its step's ``Time =`` line, so it is held
    back and attached to the step that follows.
    """
    row: dict[str, float] | None = None
    courant: tuple[float, float] | None = None
    courant_re = _PATTERNS[0][0]
    for line in lines:
        m = _TIME_RE.match(line)
        if m:
            if row is not None:
                yield row
            row = {"time": float(m.group(1))}
            if courant is not None:
                row["courant_mean"], row["courant_max"] = courant
                courant = None
            continue
        m = courant_re.match(line)
        if m:
            courant = (float(m.group(1)), float(m.group(2)))
            continue
        if row is None:
            continue
        for pattern, names in _PATTERNS[1:]:
            m = pattern.match(line)
            if m:
                for name, value in zip(names, m.groups(), strict=True):
                    row[name] = float(value)
                break
        else:
            m = _P_ITERS_RE.search(line)
            if m:
                row["p_iters"] = row.get("p_iters", 0) + int(m.group(1))
    if row is not None:
        yield row


def read_solver_log(path: Path | str):
    """Parse ``log.DPMFoam`` into a DataFrame, one row per time step."""
    import pandas as pd  # heavy (~0.6 s): only for callers that want the table

    with open(path, encoding="utf-8", errors="replace") as fh:
        return pd.DataFrame(list(parse_log_lines(fh)))
