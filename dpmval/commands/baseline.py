"""``dpmval baseline show|update``: the baseline of DPMFoam v1912's known deviations.

``show`` prints the rows (value, band, cause) of the baseline the report judges against;
``update --results R [--member M ...] --out FILE`` re-measures one from results folders
(the band: the range over R and its members joined with the 99 % prediction interval for
one more realisation) with its provenance; ``extend --member M [--baseline FILE] --out
FILE`` takes members measured since (another machine's run of the same validations) into
a baseline's bands.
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
    ext = sub.add_parser("extend", help="take new members into a baseline's bands")
    ext.add_argument("--member", type=Path, action="append", required=True, metavar="DIR",
                     help="a results folder of the same validations on another machine, rank "
                     "count or perturbation (repeatable; its MEMBER file says which)")
    ext.add_argument("--baseline", type=Path, default=None, metavar="FILE",
                     help="the baseline to widen (default $DPMVAL_BASELINE, else the shipped)")
    ext.add_argument("--out", type=Path, required=True, metavar="FILE",
                     help="where to write it (may be --baseline itself)")


def band_changes(base: baseline_data.Baseline, rows: list[baseline_data.Row]) -> str:
    """"2 bands widened, 1 narrowed": what ``extend`` did to the bands it re-derived (one
    that neither holds nor lies inside the old one has "moved")."""
    wider = narrower = moved = 0
    for r in rows:
        old = base.rows.get((r.key, r.scope))
        if old is None or old.low is None or old.high is None or r.low is None \
                or r.high is None or (r.low, r.high) == (old.low, old.high):
            continue
        if r.low <= old.low and r.high >= old.high:
            wider += 1
        elif r.low >= old.low and r.high <= old.high:
            narrower += 1
        else:
            moved += 1
    text = f"{wider} band{'s' * (wider != 1)} widened"
    return text + (f", {narrower} narrowed" if narrower else "") + \
        (f", {moved} moved" if moved else "")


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
    print(f"wrote {args.out}: {len(rows)} rows, {band_changes(base, rows)}")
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
