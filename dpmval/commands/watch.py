"""``dpmval watch DIR``: the live page (or a terminal table) of a bed case; runs no solver."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.live.watch import watch
from dpmval.outdir import check_parent_writable


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("case", type=Path, metavar="DIR",
                   help="the case folder (or a bed output folder holding one case)")
    p.add_argument("--out", type=Path, default=None,
                   help="where the page goes (default: DIR/live.html)")
    p.add_argument("--terminal", action="store_true",
                   help="print the numbers as a table that updates, instead of the page")
    p.add_argument("--once", action="store_true", help="one refresh, then exit")
    p.add_argument("--interval", type=float, default=None, metavar="S",
                   help="seconds between refreshes (terminal: default 10; the page is "
                   "written once unless --interval is given)")


def run(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_parent_writable(args.out)
    return watch(args.case, out=args.out, terminal=args.terminal, once=args.once,
                 interval=args.interval)
