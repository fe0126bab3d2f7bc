"""What several subcommands share: the case options, how a result and a size are shown."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from dpmval.baseline import GATES


def add_case_options(p: argparse.ArgumentParser, *, default_np: int | None = None) -> None:
    """Options every case-running command shares."""
    p.add_argument("--set", dest="assignments", action="append", default=[],
                   metavar="NAME=VALUE", help="override a scene parameter (repeatable)")
    p.add_argument("--np", type=int, default=default_np,
                   help="MPI ranks (default: the profile's or 1)")
    p.add_argument("--force", action="store_true", help="rerun even if a cached result exists")
    p.add_argument("--timeout", type=float, default=None, help="seconds before the run is killed")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress output")
    p.add_argument("--strict", action="store_true",
                   help="refuse settings predicted unstable or inaccurate (dt against the "
                        "Hertz contact time, gas Courant number, ...) instead of warning")


def readable(result: dict[str, Any]) -> dict[str, Any]:
    """A result without its arrays and parameters: what a person wants to read."""
    return {k: v for k, v in result.items() if k not in ("arrays", "parameters")}


def size_text(n: float) -> str:
    """Bytes in decimal units: ``512 B``, ``1.5 MB``, ``2.0 TB``."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


def add_gate_args(p: argparse.ArgumentParser, default: str | None) -> None:
    """``--gate`` and ``--baseline`` (``dpmval report``, ``dpmval validate``)."""
    p.add_argument("--gate", choices=GATES, default=default,
                   help="exit 1 when a check fails against the paper/theory (paper), or only "
                   "on a new failure or a value outside its baseline band, in either "
                   "direction (baseline)" + (f"; default {default}" if default else
                                             "; default: exit 0 whenever the report was built"))
    p.add_argument("--baseline", type=Path, default=None, metavar="FILE",
                   help="the baseline to judge against (default $DPMVAL_BASELINE, else the "
                   "shipped one of DPMFoam v1912; `dpmval baseline update` writes one)")
