"""The dpmval source files a module runs through, for the cache keys of computed results.

A cached result must change key when any code it was computed with changes. A list of
files kept by hand goes stale (the settled packing's key once hashed ``refdem/*.py``
while its damping came from ``scenes/collision_params.py``), so the set is read from the
import statements instead: the module itself and, transitively, every dpmval module it
imports by name (at module level or inside a function). Parent packages count only
when imported by name: their ``__init__`` files compute nothing a result depends on.
"""

from __future__ import annotations

import ast
import hashlib
from collections.abc import Iterable
from pathlib import Path

#: the folder of the ``dpmval`` package; module names resolve below it
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def module_path(name: str, root: Path | None = None) -> Path | None:
    """The source file of dpmval module ``name`` (None when it is not a module)."""
    root = root or PACKAGE_ROOT
    parts = name.split(".")
    if parts[0] != "dpmval":
        return None
    base = root.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imported(tree: ast.AST, name: str, is_package: bool) -> Iterable[str]:
    """Every dpmval module name one source imports (``from a import b``: ``a.b`` when
    that is a module, else ``a``)."""
    package = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            yield mod
            yield from (f"{mod}.{a.name}" for a in node.names)


def module_sources(*roots: str, root: Path | None = None) -> list[Path]:
    """The source files of the modules ``roots`` and of every dpmval module they import,
    transitively, sorted."""
    seen: dict[str, Path] = {}
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = module_path(name, root)
        if path is None:
            continue  # a name imported from a module, not a module of its own
        seen[name] = path
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        todo.extend(m for m in _imported(tree, name, path.name == "__init__.py")
                    if m == "dpmval" or m.startswith("dpmval."))
    return sorted(set(seen.values()))


def sources_digest(paths: Iterable[Path], root: Path | None = None) -> str:
    """SHA-256 of the files' paths (relative to the package) and contents."""
    root = root or PACKAGE_ROOT
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()
