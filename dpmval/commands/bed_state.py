"""``dpmval bed-state``: save a long bed run's committable state, or show saved ones.

``save CASE --to DIR`` writes the restart folders (with collision records) and the folded
reduced store (see :mod:`dpmval.scenes.bed_state`); ``dpmval bed --resume`` on a machine
without the case restores it from there. ``show`` lists the states ``--resume`` finds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.scenes.bed_state import describe, reference_root, save_state, state_roots


def add_args(p: argparse.ArgumentParser) -> None:
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    s = verbs.add_parser("save", help="write CASE's restart and folded reduced store")
    s.add_argument("case", type=Path, help="a bed case folder (…/<label>/case)")
    s.add_argument("--to", type=Path, default=None,
                   help="state folder (default: the package's reference_runs/<label>)")
    s.add_argument("--approximate", action="store_true",
                   help="leave the collision records out (for measuring what they change)")
    s.add_argument("--note", default="", help="a line kept in the state's session log")
    w = verbs.add_parser("show", help="the saved states --resume would find")
    w.add_argument("dirs", nargs="*", type=Path, help="state folders (default: all found)")


def run(args: argparse.Namespace) -> int:
    return {"save": run_save, "show": run_show}[args.verb](args)


def run_save(args: argparse.Namespace) -> int:
    case = args.case
    if not (case / "case.json").is_file() or not (case / "reduced" / "series.csv").is_file():
        raise ParameterError("case", str(case), "a bed case folder with case.json and a "
                             "reduced store (reduced/series.csv)")
    dest = args.to or reference_root() / f"bed-{case.resolve().parent.name}"
    save_state(case, dest, exact=not args.approximate, note=args.note)
    print(describe(dest))
    return 0


def run_show(args: argparse.Namespace) -> int:
    dirs = args.dirs or [d for root in state_roots() if root.is_dir()
                         for d in sorted(root.iterdir()) if (d / "state.json").is_file()]
    for d in dirs:
        if not (d / "state.json").is_file():
            raise ParameterError("dirs", str(d), "a saved state folder (with state.json)")
        print(describe(d))
    if not dirs:
        print("no saved bed states")
    return 0
