"""The Ergun section: ``ergun.csv`` against Eq. 41 and the bed weight, with what
``dpmval ergun`` writes beside it (packing, Umf, mesh study, fluidized windows).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import pandas as pd

from dpmval.report import paths
from dpmval.report.checks import ergun_range
from dpmval.report.load.common import numeric, read_csv, rel_pct
from dpmval.report.model import SectionData, col
from dpmval.report.provenance import freshness

log = logging.getLogger(__name__)


def load_ergun(layout: paths.Layout) -> SectionData:
    sec = paths.SECTIONS["ergun"]
    data = SectionData("ergun", sec.command)
    data.table_path = layout.table("ergun")
    data.images = layout.images("ergun")
    if data.table_path is None:
        return data
    df = read_csv(data.table_path, data.problems)
    data.freshness = freshness("ergun", data.table_path, df)
    if df is None:
        return data
    df = numeric(df, ["u_m_s", "u_over_umf", "dp_Pa", "dp_std_Pa", "dp_ergun_Pa",
                      "dp_bed_weight_Pa", "voidage", "wall_s"])
    if "u_over_umf" in df.columns:
        df = df.sort_values("u_over_umf")
    df = df.reset_index(drop=True)
    df["dev_ergun_pct"] = rel_pct(col(df, "dp_Pa"), col(df, "dp_ergun_Pa"))
    df["dev_weight_pct"] = rel_pct(col(df, "dp_Pa"), col(df, "dp_bed_weight_Pa"))
    df["check"] = ergun_range(col(df, "u_over_umf"))
    data.df = df
    data.extra["ergun"] = load_ergun_extra(data.table_path)
    return data


def load_ergun_extra(table_path: Path | None) -> dict[str, Any]:
    """What ``dpmval ergun`` writes next to ``ergun.csv`` (paper Fig. 12 on the paper's
    bed): ``ergun.json`` (packing, Umf), the mesh study ``mesh_sensitivity.csv`` and the
    bed runs' fluidized windows ``fluidized.csv``; each left out when missing."""
    out: dict[str, Any] = {}
    if table_path is None:
        return out
    root = Path(table_path).parent
    try:
        out["summary"] = json.loads((root / "ergun.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        log.info("ergun report: no ergun.json (%s)", exc)
    for key, name in (("mesh", "mesh_sensitivity.csv"), ("fluidized", "fluidized.csv")):
        try:
            out[key] = pd.read_csv(root / name)
        except (OSError, ValueError, pd.errors.EmptyDataError):
            pass
    return out
