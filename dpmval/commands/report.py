"""``dpmval report [--results DIR] [--out reports/] [--gate paper|baseline]``: HTML + PDF
report of whatever exists, each check judged against the paper and against the baseline
of DPMFoam v1912's known deviations."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from dpmval.baseline import Baseline
from dpmval.commands.common import add_gate_args
from dpmval.errors import DpmvalError, ParameterError
from dpmval.outdir import check_writable
from dpmval.report.baseline import gate_lines, load_baseline
from dpmval.report.build import build_report

log = logging.getLogger(__name__)


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", type=Path, default=Path("results"),
                   help="results root (collisions/, bed/, ergun/, bench/ under it)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder")
    p.add_argument("--no-pdf", action="store_true", help="write only index.html")
    p.add_argument("--strict", action="store_true", help="the same as --gate paper")
    add_gate_args(p, None)


def baseline_for(args: argparse.Namespace, gate: str | None) -> Baseline | None:
    """The baseline to judge against: required for ``--gate baseline`` or a named file
    (exit 2 when unreadable); otherwise one that cannot be read only costs the verdict."""
    if gate == "baseline" or args.baseline is not None:
        return load_baseline(args.baseline)
    try:
        return load_baseline(None)
    except DpmvalError as exc:
        log.warning("no baseline verdicts: %s", exc)
        return None


def run(args: argparse.Namespace) -> int:
    if not args.results.is_dir():  # a typo would give an all-"missing" report that looks valid
        raise ParameterError("--results", str(args.results),
                             "an existing results folder (this one does not exist)")
    gate = "paper" if args.strict and args.gate is None else args.gate
    base = baseline_for(args, gate)
    check_writable(args.out)
    summary = build_report(args.results, args.out, pdf=not args.no_pdf, base=base)
    for c in summary["checks"]:
        tag = " (stale?)" if c.stale else ""
        vs = f"  [{c.baseline.kind}]" if c.baseline is not None else ""
        print(f"  {c.status.upper():<8} {c.name} [{c.tolerance}] {c.short}{tag}{vs}")
    print(f"  html: {summary['html']}")
    if summary["pdf"] is not None:
        print(f"  pdf : {summary['pdf']} [{summary['pdf_engine']}]")
    elif not args.no_pdf:
        print("  pdf : not written (see the warnings above)")
    failed = gate_lines(summary["checks"], gate) if gate else []
    for line in failed:
        print(f"  gate {gate}: {line}")
    print(f"report: {summary['sentence']}")  # both verdicts, the last line
    return 1 if failed else 0
