"""The report as PDF: headless Chromium's print of the HTML, or a matplotlib fallback.

Why headless Chromium: the PDF is then the very same document as index.html (one
template, one stylesheet with @media print), it renders the embedded base64 figures
exactly as a browser does, and it is a single Debian package (`chromium`) that the tests
need anyway for the screenshot. WeasyPrint would add pango/cairo and a fast-moving API;
LaTeX is far heavier. If no Chromium is available or it fails, a matplotlib PdfPages
fallback (no extra dependency) still writes a figure+summary PDF, so `make report`
never fails for want of a browser.
"""

from __future__ import annotations

import base64
import io
import os
import shutil
import subprocess
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display: the fallback PDF is drawn off screen
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
                  "--disable-extensions", "--hide-scrollbars", "--mute-audio")


def find_chromium() -> str | None:
    env = os.environ.get("DPMVAL_CHROMIUM")
    if env:
        return env if shutil.which(env) or Path(env).is_file() else None
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium(args: list[str], timeout: float = 180) -> subprocess.CompletedProcess:
    """Run headless Chromium with a throw-away profile."""
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="dpmval-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, encoding="utf-8", timeout=timeout,
                              stdin=subprocess.DEVNULL, env={**os.environ, "HOME": profile})


def pdf_chromium(html_path: Path, pdf_path: Path) -> None:
    tmp = pdf_path.with_suffix(".pdf.tmp")
    tmp.unlink(missing_ok=True)
    proc = chromium(["--no-pdf-header-footer", "--print-to-pdf-no-header",
                     "--run-all-compositor-stages-before-draw", "--virtual-time-budget=10000",
                     f"--print-to-pdf={tmp}", html_path.resolve().as_uri()])
    if not tmp.is_file() or tmp.stat().st_size < 1000 or tmp.read_bytes()[:4] != b"%PDF":
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"chromium wrote no PDF (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-400:]}")
    os.replace(tmp, pdf_path)


def pdf_matplotlib(ctx: dict[str, Any], pdf_path: Path) -> None:
    """Fallback PDF: a summary page with the checks, then every figure on its own page."""
    with PdfPages(pdf_path) as pdf:
        fig = plt.figure(figsize=(8.27, 11.69))
        fig.text(0.07, 0.95, "DPMFoam validation report (Fernandes et al. 2018)",
                 fontsize=15, weight="bold")
        fig.text(0.07, 0.925, f"generated {ctx['generated']} · dpmval {ctx['version']} · "
                 f"commit {ctx['git']['commit'][:12]} · OpenFOAM {ctx['foam'].get('version')}",
                 fontsize=8)
        for k, part in enumerate(textwrap.wrap(ctx.get("sentence", ""), 95)[:3]):
            fig.text(0.07, 0.9 - k * 0.018, part, fontsize=10, weight="bold")
        y = 0.83
        for c in ctx["checks"]:
            colour = {"pass": "#1e7b34", "fail": "#b3261e"}.get(c.status, "#8a6d00")
            fig.text(0.07, y, c.status.upper(), fontsize=9, color=colour, weight="bold")
            vs = f"  [baseline: {c.baseline.kind}]" if c.baseline is not None else ""
            line = f"{c.name}  [{c.tolerance}]  {c.short or c.measured}{vs}"
            for k, part in enumerate(textwrap.wrap(line, 105)[:2]):
                fig.text(0.17, y - k * 0.016, part, fontsize=8)
            y -= 0.034
        fig.text(0.07, 0.04, "Fallback PDF (Chromium unavailable): tables are in index.html.",
                 fontsize=8, style="italic")
        pdf.savefig(fig)
        plt.close(fig)
        for sec in ctx["sections"].values():
            for f in (sec.get("figures", []) + sec.get("series_figures", [])
                      + ([sec["overlay"]] if sec.get("overlay") else [])):
                if not f.uri.startswith("data:image/png"):
                    continue
                img = mpimg.imread(io.BytesIO(base64.b64decode(f.uri.split(",", 1)[1])))
                fig = plt.figure(figsize=(8.27, 11.69))
                ax = fig.add_axes((0.05, 0.3, 0.9, 0.62))
                ax.imshow(img)
                ax.axis("off")
                fig.text(0.07, 0.26, "\n".join(textwrap.wrap(f.caption, 100)), fontsize=9,
                         va="top")
                pdf.savefig(fig)
                plt.close(fig)
