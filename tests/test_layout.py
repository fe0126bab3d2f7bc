"""The package's shape: the import graph of ``dpmval`` has no cycle and no backward edge.

The layering is stated once, in the README's "Where things are" section (the line in
backticks of arrows); this test reads it from there, so the README cannot drift from the
code. Every import counts, including those inside functions and under TYPE_CHECKING: a
lower layer that needs a higher one, even lazily, is a design error, not a style one.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "dpmval"
# the package facade: __init__ re-exports entry points lazily, __main__ calls the CLI
FACADE = {"dpmval", "dpmval.__main__"}


def layering() -> list[set[str]]:
    """The README's arrow line, as groups from the top layer down."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Where things are", 1)[1]
    line = next(m.group(1) for m in re.finditer(r"`([^`]*→[^`]*)`", section))
    return [{name.strip() for name in group.split("·")} for group in line.split("→")]


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        if "__pycache__" in path.parts:
            continue
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imported(tree: ast.AST, name: str, is_package: bool, known: dict[str, Path]) -> set[str]:
    """The dpmval modules one module's imports name (``from a import b`` names ``a.b`` when
    that is a module, else ``a``)."""
    base = name.split(".") if is_package else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                anchor = base[:len(base) - node.level + 1]
                mod = ".".join(anchor + ([mod] if mod else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imported(ast.parse(path.read_text(encoding="utf-8")), name,
                           path.name == "__init__.py", known)
            for name, path in known.items()}


def layer_of(module: str, groups: list[set[str]]) -> int:
    """The index of the group (0 = top) holding ``dpmval.<part>``'s first part."""
    part = module.split(".")[1]
    part = part[:-3] if part.endswith(".py") else part
    for i, group in enumerate(groups):
        if part in group:
            return i
    raise AssertionError(f"{module}: dpmval.{part} is in no layer of the README's line")


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    for root in g:
        if root in index:
            continue
        work = [(root, iter(sorted(g[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        x = stack.pop()
                        on.discard(x)
                        comp.append(x)
                        if x == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
            elif w not in index:
                index[w] = low[w] = len(index)
                stack.append(w)
                on.add(w)
                work.append((w, iter(sorted(g.get(w, ())))))
            elif w in on:
                low[v] = min(low[v], index[w])
    return out


def test_every_package_has_a_layer():
    groups = layering()
    named = set().union(*groups)
    present = {n.split(".")[1] for n in modules() if n not in FACADE}
    assert present <= named, f"not in the README's layering line: {sorted(present - named)}"
    assert not named - present, f"named but absent: {sorted(named - present)}"


def test_no_import_cycle():
    found = cycles({k: v for k, v in graph().items()})
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_backward_import():
    groups = layering()
    bad = [f"{a} -> {b}" for a, deps in sorted(graph().items()) if a not in FACADE
           for b in sorted(deps) if b not in FACADE
           and layer_of(b, groups) < layer_of(a, groups)]
    assert not bad, "a lower layer imports a higher one:\n" + "\n".join(bad)


def test_function_level_imports_say_why():
    """Imports belong at module top; one inside a function is for an optional, heavy
    dependency and says so in a comment on its line."""
    bad = []
    for path in sorted(modules().values()):
        lines = path.read_text(encoding="utf-8").splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for n in ast.walk(node):
                    if isinstance(n, (ast.Import, ast.ImportFrom)) \
                            and "#" not in lines[n.lineno - 1]:
                        bad.append(f"{path.relative_to(ROOT)}:{n.lineno}")
    assert not bad, "function-level imports without a reason:\n" + "\n".join(sorted(set(bad)))


@pytest.mark.parametrize("edge, expect", [
    ({"a": {"b"}, "b": {"a"}}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
])
def test_the_cycle_finder_finds_cycles(edge, expect):
    """The checker itself: a test that could never fail would prove nothing."""
    assert cycles(edge) == expect


def test_the_layering_catches_a_backward_edge():
    groups = layering()
    assert layer_of("dpmval.metrics.bed", groups) > layer_of("dpmval.scenes.bed.scene", groups)
    assert layer_of("dpmval.errors", groups) == len(groups) - 1


SCENE_PACKAGES = ("bed", "collision", "ergun")


def test_scene_modules_live_in_their_scene_package():
    """A scene's modules are a package (``scenes/bed/state.py``), never a prefix in the
    flat ``scenes/`` folder (``scenes/bed_state.py``): a newcomer looking for the bed opens
    one folder."""
    flat = sorted(p.name for p in (PACKAGE / "scenes").glob("*.py")
                  if any(p.stem == s or p.stem.startswith(s + "_") for s in SCENE_PACKAGES))
    assert not flat, f"scene modules outside their package: {flat}"
    for s in SCENE_PACKAGES:
        assert (PACKAGE / "scenes" / s / "__init__.py").is_file(), f"scenes/{s}/ is no package"


MAX_MODULE_LINES = 600


def test_no_module_over_600_lines():
    """A module is one concept; past 600 lines it is several (split by concept, not by
    line count)."""
    long = sorted(f"{p.relative_to(ROOT)}: {n}" for p in modules().values()
                  if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES)
    assert not long, "modules over 600 lines:\n" + "\n".join(long)
