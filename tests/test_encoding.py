"""Text I/O does not follow the process locale.

llvmlite sets ``LC_ALL`` to ``"C"`` around every LLVM module print
(``LLVMPY_PrintModuleToString``, seen with gdb on ``setlocale``), and the locale is the
process's: while numba compiled one case's reference DEM in one thread, another thread's
``Path.read_text()`` of ``scenes/collision/paper_cases.py`` decoded it as ASCII and failed
("'ascii' codec can't decode byte 0xe2 in position 16": the en dash of "cases 1–37"),
which failed a clean clone's first ``make validate``. Every text read and write now names
UTF-8 (ruff's PLW1514 in tests/test_lint.py, and the scan below for the receivers ruff
cannot type); this runs the read that failed under the C locale.
"""

from __future__ import annotations

import ast
import contextlib
import locale
from collections.abc import Iterator
from pathlib import Path

from dpmval.refdem.sources import module_sources, sources_digest

ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def c_locale() -> Iterator[None]:
    """The locale llvmlite switches to for a moment, for the whole block."""
    old = locale.setlocale(locale.LC_ALL)
    locale.setlocale(locale.LC_ALL, "C")
    try:
        yield
    finally:
        locale.setlocale(locale.LC_ALL, old)


def test_c_locale_encodes_ascii() -> None:
    """The premise: under "C" an unnamed encoding is ASCII (else the tests below would
    prove nothing)."""
    with c_locale():
        assert locale.getpreferredencoding(False).lower() in ("ansi_x3.4-1968", "ascii")


def test_cache_key_sources_read_under_c_locale() -> None:
    """The collision scene's key reads its sources, paper_cases.py among them (non-ASCII)."""
    paths = module_sources("dpmval.scenes.collision.scene")
    assert any(p.name == "paper_cases.py" and max(p.read_bytes()) > 127 for p in paths)
    with c_locale():
        inside = module_sources("dpmval.scenes.collision.scene")
    assert inside == paths
    assert sources_digest(inside) == sources_digest(paths)


def _unnamed_encodings(root: Path) -> list[str]:
    """Text opens, reads and writes under ``root`` that leave the encoding to the locale
    (ruff's PLW1514 sees only receivers it can type; this sees every ``.read_text()``)."""
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_bytes(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call) or any(k.arg == "encoding" for k in node.keywords):
                continue
            func = node.func
            if isinstance(func, ast.Name) and func.id == "open":
                mode = node.args[1] if len(node.args) > 1 else next(
                    (k.value for k in node.keywords if k.arg == "mode"), None)
                if isinstance(mode, ast.Constant) and "b" in str(mode.value):
                    continue
            elif not (isinstance(func, ast.Attribute)
                      and func.attr in ("read_text", "write_text")
                      # dpmval.paper.read_text: the packaged tables, read as UTF-8 inside
                      and not (isinstance(func.value, ast.Name)
                               and func.value.id in ("paper", "paper_data"))):
                continue
            found.append(f"{path.relative_to(root.parent)}:{node.lineno}")
    return found


def test_every_text_read_and_write_names_its_encoding() -> None:
    assert _unnamed_encodings(ROOT / "dpmval") == []
    assert _unnamed_encodings(ROOT / "tests") == []
