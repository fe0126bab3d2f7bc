"""``dpmval report [--results DIR] [--out reports/]``: HTML + PDF report of whatever exists."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.outdir import check_writable
from dpmval.report.build import build_report


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", type=Path, default=Path("results"),
                   help="results root (collisions/, bed/, ergun/, bench/ under it)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder")
    p.add_argument("--no-pdf", action="store_true", help="write only index.html")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when a check fails (default: 0 whenever the report was built)")


def run(args: argparse.Namespace) -> int:
    if not args.results.is_dir():  # a typo would give an all-"missing" report that looks valid
        raise ParameterError("--results", str(args.results),
                             "an existing results folder (this one does not exist)")
    check_writable(args.out)
    summary = build_report(args.results, args.out, pdf=not args.no_pdf)
    for c in summary["checks"]:
        tag = " (stale?)" if c.stale else ""
        print(f"  {c.status.upper():<8} {c.name} [{c.tolerance}] {c.measured}{tag}")
    n = summary["counts"]
    print(f"report: {summary['overall']} ({n['pass']} pass, {n['fail']} fail, "
          f"{n['missing']} missing, {n['n/a']} n/a)")
    print(f"  html: {summary['html']}")
    if summary["pdf"] is not None:
        print(f"  pdf : {summary['pdf']} [{summary['pdf_engine']}]")
    elif not args.no_pdf:
        print("  pdf : not written (see the warnings above)")
    return 1 if args.strict and n["fail"] else 0
