"""Render the report for real: headless Chromium screenshot and PDF pages via pdftoppm.

Needs Debian's ``chromium`` and ``poppler-utils`` (``make test`` installs them). Like the
solver tests these are never skipped: a missing browser is an error that says what to
install.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from dpmval.report.build import build_report
from dpmval.report.pdf import chromium, find_chromium, pdf_matplotlib
from tests.report_helpers import copy_fixtures


def _need(cmd: str, package: str) -> None:
    if cmd == "chromium" and find_chromium():
        return
    if shutil.which(cmd) is None:
        pytest.fail(f"{cmd} not found: as root run `apt-get install -y {package}` "
                    "(or `make test`, which installs it)")


def assert_not_blank(png: Path, min_ink: float = 0.002, min_std: float = 0.01) -> None:
    """Pixel variance and the share of non-white pixels: a blank page has neither."""
    img = mpimg.imread(png)
    grey = img[..., :3].mean(axis=2) if img.ndim == 3 else img
    ink = float((grey < 0.9).mean())
    assert grey.std() > min_std, f"{png.name}: blank (pixel std {grey.std():.4f})"
    assert ink > min_ink, f"{png.name}: almost nothing drawn ({ink:.2%} non-white)"


def pdf_pages(pdf: Path, out_dir: Path, dpi: int = 50) -> list[Path]:
    _need("pdftoppm", "poppler-utils")
    subprocess.run(["pdftoppm", "-r", str(dpi), "-png", str(pdf), str(out_dir / "page")],
                   check=True, capture_output=True, timeout=120)
    return sorted(out_dir.glob("page-*.png"))


def screenshot(html: Path, png: Path, width: int = 1280, height: int = 3000) -> None:
    proc = chromium([f"--window-size={width},{height}", f"--screenshot={png}",
                     html.resolve().as_uri()], timeout=180)
    assert png.is_file(), f"chromium wrote no screenshot: {proc.stderr[-500:]}"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    _need("chromium", "chromium")
    tmp = tmp_path_factory.mktemp("render")
    results = copy_fixtures(tmp / "results")
    summary = build_report(results, tmp / "reports", pdf=True)
    return tmp, summary


def test_screenshot_not_blank(rendered):
    tmp, summary = rendered
    png = tmp / "screen.png"
    screenshot(summary["html"], png)
    assert_not_blank(png, min_ink=0.05, min_std=0.05)


def test_pdf_by_chromium_has_readable_pages(rendered):
    tmp, summary = rendered
    assert summary["pdf_engine"] == "chromium"
    pdf = summary["pdf"]
    assert pdf.read_bytes()[:4] == b"%PDF"
    pages = pdf_pages(pdf, tmp)
    assert len(pages) >= 5  # summary + one page (or more) per section
    assert_not_blank(pages[0], min_ink=0.02, min_std=0.05)  # the summary page
    for page in pages:
        assert_not_blank(page)


def test_empty_report_renders(tmp_path):
    _need("chromium", "chromium")
    summary = build_report(tmp_path / "none", tmp_path / "reports", pdf=True)
    assert summary["pdf_engine"] == "chromium"
    pages = pdf_pages(summary["pdf"], tmp_path)
    assert pages
    assert_not_blank(pages[0])


def test_fallback_pdf(tmp_path):
    """Without Chromium, matplotlib's PdfPages still writes a checks + figures PDF."""
    from dpmval.report.build import collect

    results = copy_fixtures(tmp_path / "results")
    pdf = tmp_path / "fallback.pdf"
    pdf_matplotlib(collect(results), pdf)
    pages = pdf_pages(pdf, tmp_path)
    assert len(pages) >= 4
    for page in pages:
        assert_not_blank(page, min_ink=0.002)
    assert np.isfinite(mpimg.imread(pages[0])).all()


def test_missing_chromium_falls_back(tmp_path, monkeypatch):
    monkeypatch.setenv("DPMVAL_CHROMIUM", str(tmp_path / "no-such-browser"))
    summary = build_report(tmp_path / "none", tmp_path / "reports", pdf=True, figures=False)
    assert summary["pdf_engine"] == "matplotlib (fallback)"
    assert summary["pdf"].read_bytes()[:4] == b"%PDF"


# what a reader at a 1280 px window sees: the document's width against the window's, and
# every element that sticks out on the right (named in the failure)
MEASURE = """<script>addEventListener("load", () => {
  const w = innerWidth, out = [];
  for (const e of document.body.querySelectorAll("*")) {
    const r = e.getBoundingClientRect();
    if (r.right > w + 1 && !e.closest(".scroll")) out.push(e.tagName.toLowerCase() +
      (e.id ? "#" + e.id : "") + (e.className ? "." + e.className : "") + ":" +
      Math.round(r.right));
  }
  document.body.setAttribute("data-measure", JSON.stringify(
    {scroll: document.documentElement.scrollWidth, window: w, out: out.slice(0, 12)}));
});</script>"""


def page_width(html: Path, tmp: Path, width: int = 1280) -> dict:
    """The document's scroll width and the window's, in headless Chromium at ``width``
    (a copy of the page with a measuring script; the page itself has none)."""
    probe = tmp / f"probe-{width}.html"
    probe.write_text(html.read_text(encoding="utf-8").replace("</body>", MEASURE + "</body>"),
                     encoding="utf-8")
    proc = chromium([f"--window-size={width},900", "--virtual-time-budget=5000", "--dump-dom",
                     probe.resolve().as_uri()], timeout=180)
    m = re.search(r'data-measure="([^"]*)"', proc.stdout)
    assert m, f"no measurement in Chromium's DOM: {proc.stderr[-500:]}"
    return json.loads(m.group(1).replace("&quot;", '"'))


def pdf_text(pdf: Path, first: int, last: int) -> str:
    """``pdftotext`` of pages first..last, whitespace collapsed (a cell may wrap)."""
    _need("pdftotext", "poppler-utils")
    out = subprocess.run(["pdftotext", "-f", str(first), "-l", str(last), str(pdf), "-"],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    return " ".join(out.split())


def assert_summary_fits(summary: dict, tmp: Path) -> None:
    """No horizontal scrolling at a 1280 px window; every summary value (and the verdict
    sentence) in the text of PDF pages 1-2."""
    m = page_width(summary["html"], tmp)
    assert m["scroll"] <= m["window"] == 1280, f"page {m['scroll']} px wide: {m['out']}"
    text = pdf_text(summary["pdf"], 1, 2)
    assert " ".join(summary["sentence"].split()) in text
    for c in summary["checks"]:
        value = " ".join((c.short or "–").split())
        assert value in text, f"{c.name}: {value!r} not on PDF pages 1-2"


def test_summary_fits_the_window_and_the_page(rendered):
    tmp, summary = rendered
    assert_summary_fits(summary, tmp)


def test_a_long_value_gets_a_short_form_and_still_fits(tmp_path, monkeypatch):
    """A check whose value is a paragraph (the quick bed's regression over four
    quantities, say): the summary shows its short form, the section its full text, and
    the page still fits."""
    from dpmval.report import build
    from dpmval.report.fmt import short_form

    long_value = "; ".join(f"quantity_{i} 0.{i}3 of the bound at 0.0{i} s (max |dev| "
                           f"{i}.2e-03)" for i in range(1, 5))
    original = build.evaluate

    def with_a_long_value(res):
        checks = original(res)
        checks[0].measured, checks[0].short = long_value, short_form(long_value)
        return checks

    results = copy_fixtures(tmp_path / "results")
    monkeypatch.setattr(build, "evaluate", with_a_long_value)
    # no figures: the summary's fit does not depend on them, and they are most of the cost
    summary = build_report(results, tmp_path / "reports", pdf=True, figures=False)
    c = summary["checks"][0]
    assert len(c.short) <= 30 and c.short.endswith("…")
    html = summary["html"].read_text(encoding="utf-8")
    assert long_value in html  # its full text, in its section
    assert_summary_fits(summary, tmp_path)
