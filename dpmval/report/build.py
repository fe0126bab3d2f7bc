"""Build ``reports/index.html`` (one self-contained file) and ``reports/validation.pdf``.

The report in three steps: load whatever results exist (:mod:`dpmval.report.load`),
evaluate every check against its tolerance (:mod:`dpmval.report.checks`), render tables,
figures, HTML and PDF (:mod:`dpmval.report.tables`, :mod:`~dpmval.report.figures`,
:mod:`~dpmval.report.html`, :mod:`~dpmval.report.pdf`). ``build_report(results, out)``
never raises because results are missing or partial: each section either shows its
tables and figures or says what is missing and which command produces it. Every table
shows where its numbers came from and when they were computed.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

from dpmval.baseline import Baseline
from dpmval.report.baseline import compare, counts, gate_lines
from dpmval.report.checks import evaluate
from dpmval.report.figures import FigureMaker
from dpmval.report.html import context, render_html
from dpmval.report.load import load_all
from dpmval.report.model import Check, Results
from dpmval.report.pdf import pdf_chromium, pdf_matplotlib

log = logging.getLogger(__name__)

VERDICT_FILE = "verdict.json"


def write_verdict(path: Path, ctx: dict[str, Any]) -> None:
    """Both verdicts for a pipeline: the sentence, the counts, what each gate would name,
    and every check's two verdicts (``dpmval validate`` reads the sentence from it)."""
    checks: list[Check] = ctx["checks"]
    data = {"sentence": ctx["sentence"], "overall": ctx["overall"], "counts": counts(checks),
            "baseline": ctx["baseline"]["path"] if ctx["baseline"] else None,
            "gates": {g: gate_lines(checks, g) for g in ("paper", "baseline")
                      if g == "paper" or ctx["baseline"]},
            "checks": [{"key": c.key, "scope": c.scope, "name": c.name, "paper": c.status,
                        "value": c.value, "measured": c.measured,
                        "baseline": c.baseline.kind if c.baseline else None,
                        "baseline_text": c.baseline.text if c.baseline else None}
                       for c in checks]}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, ensure_ascii=False, default=str), encoding="utf-8")
    os.replace(tmp, path)


def checks_of(results: Path | str, base: Baseline | None = None) -> tuple[Results,
                                                                          list[Check]]:
    """The loaded results and every check, each with its baseline verdict when ``base``
    is given (no figure, no HTML: ``dpmval baseline update`` and tests)."""
    res = load_all(Path(results))
    checks = evaluate(res)
    compare(checks, base)
    return res, checks


def collect(results: Path | str, *, figures: bool = True,
            base: Baseline | None = None) -> dict[str, Any]:
    """Everything the template needs, from whatever results exist under ``results``
    (``figures=False``: no figure drawn, for checks-only callers and tests), each check
    judged against the paper and against ``base``."""
    res, checks = checks_of(results, base)
    return context(res, checks, FigureMaker(enabled=figures), base)


def build_report(results: Path | str, out: Path | str, *, pdf: bool = True,
                 figures: bool = True, base: Baseline | None = None) -> dict[str, Any]:
    """Write ``out/index.html`` (and ``out/validation.pdf``) and ``out/verdict.json``;
    return a summary dict."""
    results, out = Path(results), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = collect(results, figures=figures, base=base)
    html_text = render_html(ctx)
    html_path = out / "index.html"
    tmp = html_path.with_suffix(".html.tmp")
    tmp.write_text(html_text, encoding="utf-8")
    os.replace(tmp, html_path)
    summary: dict[str, Any] = {"html": html_path, "pdf": None, "pdf_engine": None,
                               "overall": ctx["overall"], "counts": ctx["counts"],
                               "checks": ctx["checks"], "sentence": ctx["sentence"],
                               "verdict": out / VERDICT_FILE}
    write_verdict(out / VERDICT_FILE, ctx)
    if pdf:
        pdf_path = out / "validation.pdf"
        summary["pdf"] = pdf_path
        try:
            pdf_chromium(html_path, pdf_path)
            summary["pdf_engine"] = "chromium"
        except Exception as exc:  # noqa: BLE001
            log.warning("Chromium PDF failed (%s); writing the matplotlib fallback PDF", exc)
            try:
                pdf_matplotlib(ctx, pdf_path)
                summary["pdf_engine"] = "matplotlib (fallback)"
            except Exception as exc2:  # noqa: BLE001
                log.error("fallback PDF failed too: %s", exc2)
                summary["pdf"] = None
    return summary
