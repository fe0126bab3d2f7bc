"""``dpmval baseline show|update``: the baseline of DPMFoam v1912's known deviations.

``show`` prints the rows (value, band, cause) of the baseline the report judges against;
``update --results R [--member M ...] --out FILE`` re-measures one from results folders
(the band: the range over R and its members) with its provenance; ``extend --member M
[--baseline FILE] --out FILE`` widens a baseline's bands by members measured since (another
machine's run of the same validations).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval import baseline as baseline_data
from dpmval.errors import DpmvalError, ParameterError
from dpmval.outdir import check_parent_writable


def add_args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="baseline_cmd", required=True)
    show = sub.add_parser("show", help="print the baseline's rows and provenance")
    show.add_argument("--baseline", type=Path, default=None, metavar="FILE",
                      help="default $DPMVAL_BASELINE, else the shipped one")
    up = sub.add_parser("update", help="re-measure a baseline from results folders")
    up.add_argument("--results", type=Path, action="append", required=True, metavar="DIR",
                    help="a main results folder: its values are the baseline's (repeatable: "
                    "one per profile, e.g. the smoke and the quick validations; the first "
                    "holding a check's scope gives its value)")
    up.add_argument("--member", type=Path, action="append", default=[], metavar="DIR",
                    help="a results folder of the same validations rerun on another rank "
                    "count, machine or with a round-off perturbation: the band is the range "
                    "over --results and every member (repeatable)")
    up.add_argument("--out", type=Path, required=True, metavar="FILE",
                    help="where to write it (the shipped one: dpmval/baseline/"
                    f"{baseline_data.SHIPPED})")
    up.add_argument("--previous", type=Path, default=None, metavar="FILE",
                    help="the baseline whose causes (and, for checks no member measured, "
                    "band widths) to keep (default: --out if it exists, else the shipped one)")
    ext = sub.add_parser("extend", help="widen a baseline's bands by new members")
    ext.add_argument("--member", type=Path, action="append", required=True, metavar="DIR",
                     help="a results folder of the same validations on another machine, rank "
                     "count or perturbation (repeatable; its MEMBER file says which)")
    ext.add_argument("--baseline", type=Path, default=None, metavar="FILE",
                     help="the baseline to widen (default $DPMVAL_BASELINE, else the shipped)")
    ext.add_argument("--out", type=Path, required=True, metavar="FILE",
                     help="where to write it (may be --baseline itself)")


def run_extend(args: argparse.Namespace) -> int:
    check_parent_writable(args.out)
    for folder in args.member:
        if not folder.is_dir():
            raise ParameterError("--member", str(folder), "an existing results folder (this "
                                 "one does not exist)")
    base = baseline_data.load(args.baseline)
    from dpmval.report.baseline_update import extend  # heavy (the report): `extend` only

    rows, skipped = extend(base, args.member, args.out)
    for line in skipped:
        print(f"left out: {line}")
    widened = sum(r != base.rows.get((r.key, r.scope)) for r in rows)
    print(f"wrote {args.out}: {len(rows)} rows, {widened} band{'s' * (widened != 1)} widened")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.baseline_cmd == "extend":
        return run_extend(args)
    if args.baseline_cmd == "show":
        base = baseline_data.load(args.baseline)
        print(f"baseline {base.path}")
        for k, v in base.provenance.items():
            print(f"  {k}: {v}")
        for (key, scope), r in sorted(base.rows.items()):
            band = ("from the shipped state" if r.from_state else "not measured"
                    if r.low is None or r.high is None else f"{r.low:.9g} … {r.high:.9g}")
            value = "–" if r.value is None else f"{r.value:.9g}"
            print(f"{r.status.upper():<5} {key} [{scope}] value {value}, band {band}"
                  f" ({r.band_source})" + (f"; cause: {r.cause} ({r.reference})"
                                           if r.cause else ""))
        return 0
    check_parent_writable(args.out)
    for option, folders in (("--results", args.results), ("--member", args.member)):
        for folder in folders:
            if not folder.is_dir():
                raise ParameterError(option, str(folder), "an existing results folder (this "
                                     "one does not exist)")
    from dpmval.report.baseline_update import update  # heavy (the report): `update` only

    prev_path = args.previous or (args.out if args.out.is_file() else None)
    try:
        previous = baseline_data.load(prev_path)
    except DpmvalError:
        if args.previous is not None:
            raise
        previous = None
    rows = update(args.results, args.member, args.out, previous)
    print(f"wrote {args.out}: {len(rows)} rows, {sum(r.status == 'fail' for r in rows)} "
          "failing against the paper")
    return 0
