"""Stand-alone: the wheel carries everything dpmval reads at run time, the repository holds
no path of one machine, and an output folder that cannot be written is bad input."""

from __future__ import annotations

import argparse
import csv
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

from dpmval.cli import build_parser, main

REPO = Path(__file__).resolve().parents[1]
# what a build of the package needs from the repository (setup.py maps case_templates/)
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "dpmval", "case_templates")


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float = 600
         ) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def _venv_with_wheel(tmp: Path, env: dict[str, str]) -> Path:
    """Build the wheel from a copy of the sources, install it into a new virtual
    environment; returns that environment's ``bin``.

    The wheel is built with this environment's setuptools (a dev dependency) and no
    build isolation, so nothing is downloaded. The new environment sees this one's
    third-party packages through a ``.pth`` line (the ``--system-site-packages`` idea,
    for a venv) instead of downloading them again; dpmval itself comes only from the
    wheel, which the test checks.
    """
    src = tmp / "src"
    src.mkdir()
    for name in BUILD_INPUTS:
        item = REPO / name
        if item.is_dir():
            shutil.copytree(item, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(item, src / name)
    build = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                  "--no-index", "-q", "-w", str(tmp / "wheels"), str(src)], tmp, env)
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = (tmp / "wheels").glob("dpmval-*.whl")
    venv = tmp / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    assert made.returncode == 0, made.stderr
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     tmp, env).stdout.strip())
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "dpmval-test-dependencies.pth").write_text("\n".join(sorted(here)) + "\n",
                                                       encoding="utf-8")
    inst = _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                 "--no-index", "-q", str(wheel)], tmp, env)
    assert inst.returncode == 0, inst.stderr[-3000:]
    return venv / "bin"


@pytest.mark.solver
def test_wheel_runs_collisions_and_renders_the_bed_from_an_empty_folder(tmp_path, foam):
    """A wheel installed into a new environment, run from an empty folder with nothing
    of the repository reachable: the paper cases 1 and 14 on DPMFoam and the bed case."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    t0 = time.monotonic()
    bin_dir = _venv_with_wheel(tmp_path, env)
    t_install = time.monotonic() - t0
    work = tmp_path / "empty"
    work.mkdir()
    where = _run([str(bin_dir / "python"), "-c",
                  "import dpmval, dpmval.paper as p, dpmval.scenes.base as b; "
                  "print(dpmval.__file__); print(p.location()); print(b.TEMPLATE_ROOT)"],
                 work, env)
    assert where.returncode == 0, where.stderr
    for line in where.stdout.split():  # package, paper data and templates: all the wheel's
        assert Path(line).is_relative_to(tmp_path / "venv"), line
    # the settled packings and the reference run's store that make validate reads
    shipped = _run([str(bin_dir / "python"), "-c",
                    "import dpmval.refdem.packing_store as s, dpmval.report.load.reference as l; "
                    "print(len(list(s.shipped_dir().glob('*.npz')))); "
                    "print((l.reference_dir() / 'reduced' / 'series.csv').is_file())"],
                   work, env)
    assert shipped.returncode == 0, shipped.stderr
    n_packings, has_store = shipped.stdout.split()
    assert int(n_packings) >= 1 and has_store == "True"
    t1 = time.monotonic()
    coll = _run([str(bin_dir / "dpmval"), "collisions", "--cases", "1,14"], work, env)
    t_coll = time.monotonic() - t1
    assert coll.returncode == 0, coll.stdout[-2000:] + coll.stderr[-3000:]
    table = work / "results" / "collisions" / "collisions.csv"
    with open(table, encoding="utf-8", newline="") as fh:
        rows = {int(r["case"]): r for r in csv.DictReader(fh)}
    assert sorted(rows) == [1, 14]
    for case, r in rows.items():
        assert r["backend"] == "openfoam" and r["checks_passed"] == "True", (case, r)
        # the paper's values came with the wheel: 4.0479e-5 (case 1), 4.0481e-5 (case 14)
        assert float(r["paper_impulse_Ns"]) == {1: 4.0479e-5, 14: 4.0481e-5}[case]
        assert abs(float(r["impulse_vs_paper_pct"])) <= 1.0, case
    rep = _run([str(bin_dir / "dpmval"), "report", "--no-pdf"], work, env)
    assert rep.returncode == 0, rep.stderr[-3000:]
    html = (work / "reports" / "index.html").read_text(encoding="utf-8")
    assert "not found" not in html and "not found" not in rep.stdout + rep.stderr
    for name in ("Impulse vs theory", "Impulse vs paper", "Max interpenetration vs paper"):
        line = next(ln for ln in rep.stdout.splitlines() if name in ln)
        assert line.split()[0] == "PASS", line
    assert f"<th>paper tables</th><td><code>{where.stdout.split()[1]}</code>" in html
    bed = _run([str(bin_dir / "dpmval"), "run", "bed", "--render-only"], work, env)
    assert bed.returncode == 0, bed.stderr[-3000:]
    case = work / "runs" / "bed-custom"
    for rel in ("Allrun", "case.json", "system/controlDict", "system/blockMeshDict",
                "constant/kinematicCloudProperties", "0/U.air", "0/p"):
        assert (case / rel).is_file(), rel
    assert "DPMFoam" in (case / "Allrun").read_text(encoding="utf-8")
    assert "24750" in (case / "case.json").read_text(encoding="utf-8")
    print(f"wheel build + new venv + install {t_install:.1f} s; collisions 1,14 "
          f"{t_coll:.1f} s")


# ---------------------------------------------------------------------------- machine paths

# an absolute path of one machine: a home folder, the workspace, a scratch or fixed
# temporary folder; a placeholder user ($USER, ${USER}, <user>) is an example, not a machine
ROOTS = ("root", "home", "Users", "work", "scratch", "tmp")
MACHINE_PATH = re.compile(r"(?<![\w.~/$-])/(?:" + "|".join(ROOTS) + r")/"
                          r"(?!\$USER|\$\{USER\}|<user>)[\w.-]+")


def _repository_files() -> list[Path]:
    """Every file of the repository: git's (tracked and new, not ignored), else the tree."""
    git = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                          "--exclude-standard"], cwd=REPO, capture_output=True)
    if git.returncode == 0:
        return [REPO / n for n in git.stdout.decode().split("\0") if n]
    skip = {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", ".dpmval-cache",
            "results", "reports", "runs"}
    return [p for p in REPO.rglob("*") if p.is_file()
            and not skip & set(p.relative_to(REPO).parts)]


def test_no_file_holds_a_path_of_one_machine():
    files = _repository_files()
    assert any(p.name == "pyproject.toml" for p in files)
    found = []
    for path in files:
        if not path.is_file():  # listed by git but deleted in the working tree
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary data (stored traces, figures, archives)
        text = data.decode("utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            found += [f"{path.relative_to(REPO)}:{n}: {m.group(0)}"
                      for m in MACHINE_PATH.finditer(line)]
    assert not found, "\n".join(found)


def test_machine_path_pattern():
    """The rule itself: what it flags and what it lets through."""
    bad = ["/" + "root/dpmval-runs", "x=/" + "home/alice/x", "/" + "work/shared/paper",
           "'/" + "tmp/case1'"]
    ok = ["/scratch/$USER/dpmval-cache", "/home/<user>/dpmval", "/usr/share/openfoam",
          "../shared/paper", "~/work/x", "https://example.org/home/page", "/proc/x",
          "tmp_path / 'work/x'"]
    assert all(MACHINE_PATH.search(s) for s in bad)
    assert not any(MACHINE_PATH.search(s) for s in ok)


# ---------------------------------------------------------------------------- bad outputs

# what a command needs besides --out to get past argument parsing
POSITIONAL = {"baseline update": ["--results", "."], "baseline extend": ["--member", "."],
              "bench": ["readers"], "export": [".", "--vtk"], "run": ["bed", "--render-only"],
              "slurm submit": ["collision"], "stress": ["collision"], "tune": ["collision"],
              "watch": ["."]}


def _commands_with_out() -> list[str]:
    """Every leaf command (``"refdem pour"``) that has an ``--out`` option."""

    def leaves(parser: argparse.ArgumentParser, prefix: str) -> dict[str, object]:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            return {prefix.strip(): parser}
        return {k: v for a in subs for n, sub in a.choices.items()
                for k, v in leaves(sub, f"{prefix} {n}").items()}

    return sorted(name for name, parser in leaves(build_parser(), "").items()
                  if any("--out" in a.option_strings for a in parser._actions))


def test_every_command_with_out_is_covered():
    """The list below is every command with --out (a new one must refuse /proc/x too)."""
    assert {"collision", "collisions", "run", "bed", "report"} <= set(_commands_with_out())


@pytest.mark.parametrize("command", _commands_with_out())
def test_unwritable_output_is_bad_input(command, tmp_path, capsys, monkeypatch):
    """One line naming the folder, exit 2, before anything is rendered or run."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()  # `report` reads it
    argv = [*command.split(), *POSITIONAL.get(command, []), "--out", "/proc/x"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "/proc/x" in err and "--out" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # nothing written


def test_validate_refuses_unwritable_results(tmp_path, capsys):
    assert main(["validate", "--results", "/proc/x", "--reports", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--results" in err and "/proc/x" in err


def test_report_on_a_missing_results_folder_is_bad_input(tmp_path, capsys):
    missing = tmp_path / "no" / "such" / "folder"
    assert main(["report", "--results", str(missing), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(missing) in err and "does not exist" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("bad", ["abc", "1.5,x", ","])
def test_bed_velocity_that_is_not_a_number_is_bad_input(bad, tmp_path, capsys):
    """``dpmval bed --u-umf abc``: one line naming the option and the word, exit 2, nothing
    written (it was a ValueError traceback, exit 1)."""
    assert main(["bed", "--u-umf", bad, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--u-umf" in err and "Traceback" not in err, err
    assert not (tmp_path / "b").exists()
