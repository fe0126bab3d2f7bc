"""Start-up: a command imports what it runs and nothing else (issue 27).

The CLI lists every command from its own table without importing one; a command imports
its module on demand, and the heavy libraries (pandas, matplotlib, numba, scipy) only
where they are used. What each command costs is measured by ``dpmval bench overhead``
(ratios, not timed assertions); here: which modules a fresh interpreter has loaded.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dpmval import cli
from dpmval.scenes.bed.state import REFERENCE_BED, reference_root

HEAVY = ("pandas", "matplotlib", "numba", "scipy", "llvmlite", "PyFoam", "meshio")


def loaded_after(argv: list[str]) -> set[str]:
    """The top-level packages a fresh interpreter holds after ``dpmval ARGV`` ran."""
    code = ("import sys, json\nfrom dpmval.cli import main\n"
            "try:\n    main(json.loads(sys.argv[1]))\nexcept SystemExit:\n    pass\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code, json.dumps(argv)], capture_output=True,
                         text=True, timeout=300, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_help_imports_no_command_and_no_numpy():
    loaded = loaded_after(["--help"])
    assert not loaded & {*HEAVY, "numpy", "jinja2"}, loaded & {*HEAVY, "numpy", "jinja2"}
    code = ("import sys\nfrom dpmval.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('dpmval.commands.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)
    assert out.stdout.strip().splitlines()[-1] == "['dpmval.commands.common']"


@pytest.mark.parametrize("argv", [
    ["doctor"], ["cache", "info"], ["bed-state", "show"],
    ["watch", str(reference_root() / REFERENCE_BED), "--once", "--terminal"],
])
def test_light_commands_import_no_heavy_library(argv, foam):
    """The start-up commands of the issue: numpy where they read arrays, nothing heavier."""
    loaded = loaded_after(argv)
    assert not loaded & set(HEAVY), f"{argv}: {sorted(loaded & set(HEAVY))}"


@pytest.mark.parametrize("argv", [["doctor"], ["cache", "info"]])
def test_commands_that_read_no_array_import_no_numpy(argv, foam):
    """The result cache's module loads numpy only where an entry's arrays are read or
    written: `doctor` and `cache info` list files and JSON."""
    assert "numpy" not in loaded_after(argv)


def test_help_lists_every_command_with_its_help(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = capsys.readouterr().out
    for name, _, help_text in cli.COMMANDS:
        assert name in text
        assert help_text.split()[0] in text


def test_the_named_command_is_built_alone_and_help_lists_every_one():
    parser = cli.build_parser("doctor")
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert list(sub.choices) == ["doctor"]
    assert sub.choices["doctor"].get_default("func") is not None
    names = cli.build_parser(None)  # `dpmval -h`, or a command that is none
    sub = next(a for a in names._actions if a.__class__.__name__ == "_SubParsersAction")
    assert list(sub.choices) == [name for name, _, _ in cli.COMMANDS]
    assert all(p.get_default("func") is None for p in sub.choices.values())
    full = cli.build_parser()  # every command's arguments (what the tests walk)
    sub = next(a for a in full._actions if a.__class__.__name__ == "_SubParsersAction")
    assert all(p.get_default("func") is not None for p in sub.choices.values())
    assert sub.choices["validate"].get_default("main") is cli.main


@pytest.mark.parametrize("argv, expect", [
    (["-v", "cache", "info"], "cache"), (["--help"], None), (["nonsense", "x"], None),
    (["bed-state", "show"], "bed-state"), ([], None),
])
def test_the_command_is_the_first_word(argv, expect):
    assert cli.requested(argv) == expect


def test_an_unknown_command_is_bad_input(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["no-such-command"])
    assert exc.value.code == 2
    assert "no-such-command" in capsys.readouterr().err
