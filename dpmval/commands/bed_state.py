"""``dpmval bed-state``: save a long bed run's committable state, or show saved ones.

``save CASE --to DIR`` writes the restart folders (with collision records) and the folded
reduced store (see :mod:`dpmval.scenes.bed.state`); ``dpmval bed --resume`` on a machine
without the case restores it from there. ``show`` lists the states ``--resume`` finds.
``noise MEMBER...`` measures the round-off noise the quick bed's regression is held to,
from quick beds that differ from the reference run in round-off only, and keeps it with
the state (see :mod:`dpmval.scenes.bed.regression`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.regression import ROUND_OFF_PARAMS, measure_noise, write_noise
from dpmval.scenes.bed.state import (
    REFERENCE_BED,
    STATE_FILE,
    case_params,
    describe,
    reference_root,
    save_state,
    state_roots,
)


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
    n = verbs.add_parser("noise", help="measure the quick bed's round-off noise from member "
                         "runs and keep it with the state")
    n.add_argument("members", nargs="+", metavar="CASE[=LABEL]",
                   help="quick bed cases (…/u2umf/case) differing from the reference run "
                   f"only in {', '.join(ROUND_OFF_PARAMS)} or the machine; LABEL says how "
                   "(default: their ranks and decomposition)")
    n.add_argument("--state", type=Path, default=None,
                   help=f"the state folder (default: the package's {REFERENCE_BED})")


def run(args: argparse.Namespace) -> int:
    return {"save": run_save, "show": run_show, "noise": run_noise}[args.verb](args)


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


def _member(spec: str) -> tuple[Path, str]:
    path, _, label = spec.partition("=")
    case = Path(path)
    if not (case / "case.json").is_file() or not (case / "reduced" / "series.csv").is_file():
        raise ParameterError("members", spec, "a bed case folder with case.json and a "
                             "reduced store (reduced/series.csv)")
    if not label:
        p = case_params(case)
        label = f"{p['np']} rank(s), decompose '{p.get('decompose') or 'width'}'"
    return case, label


def run_noise(args: argparse.Namespace) -> int:
    state = args.state or reference_root() / REFERENCE_BED
    if not (state / STATE_FILE).is_file():
        raise ParameterError("--state", str(state), f"a saved state folder (with {STATE_FILE})")
    members = [_member(m) for m in args.members]
    t_max = min(float(read_series(c)["time"][-1]) for c, _ in members)
    noise = measure_noise([c for c, _ in members], state, t_max)
    how = f"dpmval bed-state noise, 0-{t_max:g} s"
    path = write_noise(state, noise, [lab for _, lab in members], how)
    for q, (t, v) in noise.items():
        print(f"{q}: {len(t)} times, RMS deviation up to {v.max():.3g} (at {t[v.argmax()]:g} s)")
    print(f"wrote {path}")
    return 0
