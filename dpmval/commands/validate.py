"""``dpmval validate --profile quick|paper [--gate baseline|paper]``: every validation,
then the report.

Each step is the same CLI command a user would type, run in-process; a failing step does
not stop the others (the report shows what is missing). The exit code is the gate's
(``--gate``, default ``baseline``): with ``baseline`` a check that fails against the
paper exactly as DPMFoam v1912 is known to is not a failure of the validation (the
report's verdict against the shipped baseline decides: a new failure or a value outside
its band exits 1), with ``paper`` every failure against the paper/theory exits 1. A step
that could not run (bad input, a broken solver: exit 2, 3) fails either way. The last
line says both verdicts in one sentence.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from dpmval.commands.common import add_gate_args
from dpmval.execution import add_executor_options, executor_argv
from dpmval.outdir import check_writable
from dpmval.scenes.bed.state import REFERENCE_BED, reference_root

log = logging.getLogger(__name__)


def steps(profile: str, results: Path, reports: Path, executor: list[str] | None = None,
          gate: list[str] | None = None) -> list[tuple[str, list[str]]]:
    """The validation steps of a profile, as CLI argument lists; ``executor`` (flags such
    as ``--executor slurm --partition P``) goes to every step that runs cases, ``gate``
    (``--gate G [--baseline FILE]``) to the report."""
    ex = list(executor or [])
    # the fluidized half of Fig. 12: the bed step's runs and the shipped reference run
    ref = reference_root() / REFERENCE_BED
    fluidized = [str(results / "bed")] + ([str(ref)] if (ref / "case.json").is_file() else [])
    out = [
        # both backends: the report's DPMFoam-vs-reference-DEM check needs the refdem rows
        ("collisions", ["collisions", "--backend", "both", "--out",
                        str(results / "collisions"), *ex]),
        ("bed", ["bed", "--profile", profile, "--out", str(results / "bed"), *ex]),
        # the paper-bed sub-Umf points; above Umf: the bed step's runs, read back
        ("ergun", ["ergun", "--profile", profile, "--out", str(results / "ergun"),
                   *(a for f in fluidized for a in ("--fluidized", f)), *ex]),
        # friction in oblique impacts, DPMFoam vs theory and the reset-vs-kept A/B
        ("oblique", ["oblique", "--profile", profile, "--out", str(results / "oblique"),
                     *ex]),
    ]
    out.append(("report", ["report", "--results", str(results), "--out", str(reports),
                           *(gate or [])]))
    return out


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", choices=("smoke", "quick", "paper"), default="quick")
    p.add_argument("--results", type=Path, default=Path("results"))
    p.add_argument("--reports", type=Path, default=Path("reports"))
    p.add_argument("--only", action="append", default=[],
                   help="run only these steps (collisions, bed, ergun, oblique, report)")
    add_gate_args(p, "baseline")
    add_executor_options(p)


def run(args: argparse.Namespace) -> int:
    """Each step through ``args.main``: the CLI's own entry point, handed down by
    :func:`dpmval.cli.build_parser` (a step's exit code and interrupt are then exactly the
    typed command's, and no command imports the CLI above it)."""
    check_writable(args.results, "--results")
    check_writable(args.reports, "--reports")
    gate = ["--gate", args.gate, *(["--baseline", str(args.baseline)] if args.baseline
                                   else [])]
    worst = 0
    summary = []
    report_started = 0.0
    for name, argv in steps(args.profile, args.results, args.reports, executor_argv(args),
                            gate):
        if args.only and name not in args.only:
            continue
        log.info("validate: %s (%s)", name, " ".join(argv))
        t0 = time.monotonic()
        if name == "report":
            report_started = time.time()
        code = args.main(argv)
        summary.append((name, code, time.monotonic() - t0))
        # a step's own failed check (1) is the report's to judge under --gate baseline
        if not (code == 1 and args.gate == "baseline" and name != "report"):
            worst = max(worst, code)
    print("\nvalidation summary")
    for name, code, wall in summary:
        failed = ("CHECK FAILED" if args.gate == "paper" or name == "report" else
                  "fails vs paper")  # a known deviation or not: the report's gate says
        status = {0: "ok", 1: failed, 2: "USAGE ERROR"}.get(code, "HARNESS ERROR")
        print(f"  {name:<11} {status:<14} {wall:8.1f} s")
    verdict = last_verdict(args.reports, report_started) if report_started else None
    broke = [f"{name} exited {code}" for name, code, _ in summary
             if code not in (0, 1)]
    gated = verdict["gates"].get(args.gate, []) if verdict else []
    for line in gated:
        print(f"  gate {args.gate}: {line}")
    # the last line: both verdicts in one sentence, then what the exit code follows
    head = f"validate: {verdict['sentence']}" if verdict else "validate: no report written"
    gate_text = (f"gate {args.gate}: {'fails' if gated else 'passes'}" if verdict
                 else f"gate {args.gate}: not judged")
    print(f"{head} ({gate_text}" + (f"; {', '.join(broke)}" if broke else "") + ")")
    return worst


def last_verdict(reports: Path, since: float) -> dict | None:
    """The verdict.json the report step wrote (None when it wrote none after ``since``:
    an older one is another run's)."""
    path = reports / "verdict.json"
    try:
        if path.stat().st_mtime < since - 1:
            return None
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
