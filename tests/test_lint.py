"""The style and type checks (``make lint``) as part of ``make test``, so CI gates them.

ruff carries rules the product depends on, not only style: PLW1514 (every text read and
write names its encoding, see tests/test_encoding.py). mypy checks ``dpmval`` (it ships
``py.typed``) with the settings in pyproject.toml.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(cmd: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, encoding="utf-8", timeout=600,
                          check=False)


def test_ruff() -> None:
    out = _run([str(BIN / "ruff"), "check", "--no-cache", "dpmval", "tests"])
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def test_mypy() -> None:
    out = _run([sys.executable, "-m", "mypy"])
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "Success: no issues found" in out.stdout
