"""The oblique-impact section: what ``dpmval oblique`` writes, and Table 2's rows of
the collision results against the continuous-time theory.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.report.fmt import to_float
from dpmval.report.model import SectionData
from dpmval.scenes.collision.paper_cases import load_cases
from dpmval.suites.oblique import continuous_theory

log = logging.getLogger(__name__)

OBLIQUE_COMMAND = "dpmval oblique --profile quick"
OBLIQUE_FIGURES = (
    ("fig_oblique_psi.png", "ψ2 against ψ1 (Maw, Barber & Fawcett's normalised "
     "rebound and incidence angles) per material and target: the continuous-time "
     "theory (spring kept at the Coulomb limit, dt → 0), the gross-sliding line, and "
     "each backend at the coarsest and finest contact resolution."),
    ("fig_oblique_convergence.png", "dt-convergence: tangential impulse error against "
     "the continuous-time theory vs contact resolution N (Hertz contact time over the "
     "collision sub-step), one line per incidence, material and target; gross "
     "sliding left, sticking right."))


def load_oblique(results: Path, collisions: SectionData) -> dict[str, Any]:
    """What ``dpmval oblique`` writes (``oblique/oblique.csv``, ``oblique_summary.json``,
    two figures; ``present`` False when there are none) and Table 2's rows of the
    collision results with the continuous-time theory. An error computing the latter is
    kept (``error``): the checks and the section then say so."""
    root = Path(results) / "oblique"
    out: dict[str, Any] = {"present": False, "dir": root, "command": OBLIQUE_COMMAND,
                           "problems": [], "table2": None, "table2_params": {},
                           "error": None}
    try:
        out["table2"] = table2_rows(collisions)
        if out["table2"] is not None:
            cases = load_cases()
            out["table2_params"] = {int(c): dict(cases[int(c)].params)
                                    for c in out["table2"]["case"]}
    except Exception as exc:  # noqa: BLE001 - shown as the section's failure
        log.exception("oblique: Table 2 rows failed")
        out["error"] = exc
    table = root / "oblique.csv"
    if not table.is_file():
        return out
    try:
        df = pd.read_csv(table)
        out["summary"] = json.loads((root / "oblique_summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, pd.errors.EmptyDataError) as exc:
        out["problems"].append(f"could not read {table}: {exc}")
        return out
    out.update(present=not df.empty, df=df, table=table,
               written=time.strftime("%Y-%m-%d %H:%M", time.localtime(table.stat().st_mtime)),
               images=[(root / name, cap) for name, cap in OBLIQUE_FIGURES
                       if (root / name).is_file()])
    return out


def table2_rows(collisions: SectionData) -> pd.DataFrame | None:
    """Table 2's rows of collisions.csv (main backend) with the continuous-time theory."""
    if not collisions.present or not {"jt_Ns", "table", "case"} <= set(collisions.frame.columns):
        return None
    df = collisions.frame
    main = collisions.extra.get("main_backend", "openfoam")
    rows = df[(df["table"] == 2) & (df["backend"] == main)].copy()
    if rows.empty:
        return None
    cases = load_cases()
    cont = []
    for _, r in rows.iterrows():
        p = cases[int(r["case"])].params
        measured = [to_float(r.get(k)) for k in ("vn_in_m_s", "slip_in_m_s")]
        # the run's own incidence (frame of the deepest sample), as its rigid-body theory
        cont.append(continuous_theory(p, *measured)["jt_Ns"]
                    if all(map(math.isfinite, measured)) else continuous_theory(p)["jt_Ns"])
    rows["jt_continuous_Ns"] = cont
    rows["jt_vs_continuous_pct"] = [100 * (a - b) / b if b else float("nan")
                                    for a, b in zip(rows["jt_Ns"], cont, strict=True)]
    return rows
