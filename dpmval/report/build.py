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

import logging
import os
from pathlib import Path
from typing import Any

from dpmval.report.checks import evaluate
from dpmval.report.figures import FigureMaker
from dpmval.report.html import context, render_html
from dpmval.report.load import load_all
from dpmval.report.pdf import pdf_chromium, pdf_matplotlib

log = logging.getLogger(__name__)


def collect(results: Path | str, *, figures: bool = True) -> dict[str, Any]:
    """Everything the template needs, from whatever results exist under ``results``
    (``figures=False``: no figure drawn, for checks-only callers and tests)."""
    res = load_all(Path(results))
    return context(res, evaluate(res), FigureMaker(enabled=figures))


def build_report(results: Path | str, out: Path | str, *, pdf: bool = True,
                 figures: bool = True) -> dict[str, Any]:
    """Write ``out/index.html`` (and ``out/validation.pdf``); return a summary dict."""
    results, out = Path(results), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = collect(results, figures=figures)
    html_text = render_html(ctx)
    html_path = out / "index.html"
    tmp = html_path.with_suffix(".html.tmp")
    tmp.write_text(html_text, encoding="utf-8")
    os.replace(tmp, html_path)
    summary: dict[str, Any] = {"html": html_path, "pdf": None, "pdf_engine": None,
                               "overall": ctx["overall"], "counts": ctx["counts"],
                               "checks": ctx["checks"]}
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
