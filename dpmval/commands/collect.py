"""``dpmval collect RECORD``: the results of a SLURM submission, from the result cache."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dpmval.commands.common import readable
from dpmval.execution.jobs import Pending
from dpmval.execution.slurm import collect


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", type=Path, help="job record folder (or its record.json)")
    p.add_argument("--no-wait", dest="wait", action="store_false",
                   help="do not wait: exit 4 if some case is still queued or running")
    p.add_argument("--timeout", type=float, default=None, help="stop waiting after S s")
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    p.add_argument("--no-progress", dest="progress", action="store_false")


def run(args: argparse.Namespace) -> int:
    try:
        results = collect(args.record, wait=args.wait, progress=args.progress,
                          timeout=args.timeout)
    except Pending as exc:
        print(str(exc), file=sys.stderr)
        return 4
    shown = [readable(r) for r in results]
    if args.json:
        args.json.write_text(json.dumps(shown, indent=2, default=str) + "\n", encoding="utf-8")
    print(json.dumps(shown, indent=2, default=str))
    return 0
