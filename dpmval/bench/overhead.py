"""What dpmval adds where a user waits, against the raw floor (``dpmval bench overhead``).

Three rows, each a ratio of two things timed alternately in the same run (A B A B ...,
medians), so a load that comes and goes during the bench moves both sides alike:

1. **start-up**: ``dpmval --help``, ``doctor``, ``cache info``, ``watch REF --once
   --terminal`` and ``bed-state show`` against a bare ``python -c "import numpy"``
   (wall, CPU and peak memory, the last from GNU ``time`` where it is installed;
   goal <= 3x);
2. **one collision**: ``dpmval collision --force`` against the very case it rendered,
   run by hand with ``./Allrun`` (goal <= 2.5x, overhead <= 0.15 s);
3. **the suite**: ``dpmval collisions --force`` (37 cases) against the same 37 rendered
   cases' ``./Allrun``, as many at a time as the suite runs (the usable cores) and in
   the suite's own order (goal <= 1.3x).

Every command is the real CLI in a fresh interpreter (``python -m dpmval``), with its own
result cache under OUT (warmed by one untimed run, as a user's is: the solver's build
line and the compiled templates are kept there) and with bytecode files allowed
(``PYTHONDONTWRITEBYTECODE`` removed: an installed package has its ``.pyc``, as numpy's
site-packages has). Wall and CPU come from each child's own ``wait4`` (CPU is the
child's and its reaped children's: the solvers), so nothing else this process does is
counted. On a loaded machine CPU ratios are the steadier ones; the goals are wall.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError
from dpmval.foam.env import usable_cores
from dpmval.scenes.bed.state import REFERENCE_BED, reference_root
from dpmval.scenes.collision.paper_cases import load_cases
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.suites.collisions import start_order

#: goals of issue 27's rows 1-3 (wall ratios) and the one-collision overhead (s)
GOALS = {"startup": 3.0, "collision": 2.5, "collision_overhead_s": 0.15, "suite": 1.3}
NUMPY = ("-c", "import numpy")


@dataclass(frozen=True)
class Run:
    """One child process: its wall time, CPU (its own and its reaped children's) and
    peak resident memory."""

    wall_s: float
    cpu_s: float
    rss_mib: float


#: GNU time, for the peak memory: ``wait4``'s own figure counts the memory of the bench's
#: interpreter the child was forked from (Linux keeps the larger across the exec)
GNU_TIME = shutil.which("time")


def timed(argv: Sequence[str], cwd: Path | None = None, env: dict[str, str] | None = None
          ) -> Run:
    """Run ``argv`` to its end, output discarded; its :class:`Run` (HarnessError with the
    command if it failed: a ratio of a failed run would mean nothing)."""
    rss_file = None
    cmd = list(argv)
    if GNU_TIME:
        fd, rss_file = tempfile.mkstemp(prefix="dpmval-rss-")
        os.close(fd)
        cmd = [GNU_TIME, "-f", "%M", "-o", rss_file, *cmd]
    t0 = time.perf_counter()
    # its own process group, ended whole on an interrupt: killing GNU time alone would
    # leave the command it runs (a suite and its solvers) orphaned and running
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        assert proc.stderr is not None
        err = proc.stderr.read()  # drained while it runs: a full pipe would block it
        _, status, ru = os.wait4(proc.pid, 0)
    except BaseException:
        stop_group(proc)
        raise
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stderr.close()
    rss = float("nan")
    if rss_file:
        text = Path(rss_file).read_text(encoding="utf-8").split()
        Path(rss_file).unlink()
        rss = float(text[-1]) / 1024 if text and text[-1].isdigit() else rss
    if proc.returncode != 0:
        tail = err.decode(errors="replace").strip().splitlines()[-3:]
        raise HarnessError(f"bench overhead: `{' '.join(map(str, argv))}` exited "
                           f"{proc.returncode}: {' | '.join(tail)}")
    return Run(wall, ru.ru_utime + ru.ru_stime, rss)


def stop_group(proc: subprocess.Popen[bytes], grace_s: float = 30.0) -> None:
    """End ``proc``'s process group: SIGINT first (a dpmval child stops its solvers and
    keeps what it finished; GNU time passes it on), SIGKILL after ``grace_s``."""
    for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGKILL, None)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def child_env(cache: Path) -> dict[str, str]:
    """This environment with the bench's own result cache and bytecode files allowed."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["DPMVAL_CACHE"] = str(cache)
    return env


def dpmval_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "dpmval", *args]


def medians(runs: Sequence[Run]) -> dict[str, float]:
    return {"wall_s": statistics.median(r.wall_s for r in runs),
            "cpu_s": statistics.median(r.cpu_s for r in runs),
            "rss_mib": max(r.rss_mib for r in runs)}


def pair_ratios(ours: Sequence[Run], raw: Sequence[Run]) -> list[float]:
    """Each alternated pair's own wall ratio: their spread says how far this machine's
    speed moved during the bench (the floor itself, identical work, moved by 40 % within
    ten minutes on one machine: docs/overhead.md), which one median hides."""
    return [a.wall_s / b.wall_s for a, b in zip(ours, raw, strict=True)]


def alternate(a: Any, b: Any, repeat: int) -> tuple[list[Run], list[Run]]:
    """``a()`` and ``b()`` (each returning a :class:`Run`) alternately, ``repeat`` pairs."""
    ra, rb = [], []
    for _ in range(repeat):
        ra.append(a())
        rb.append(b())
    return ra, rb


def startup_row(env: dict[str, str], repeat: int) -> dict[str, Any]:
    """Row 1: each command against the numpy import, in interleaved rounds."""
    ref = reference_root() / REFERENCE_BED
    commands = {"--help": ["--help"], "doctor": ["doctor"], "cache info": ["cache", "info"],
                "watch --once --terminal": ["watch", str(ref), "--once", "--terminal"],
                "bed-state show": ["bed-state", "show"]}
    argvs = {"numpy": [sys.executable, *NUMPY],
             **{k: dpmval_argv(*v) for k, v in commands.items()}}
    for argv in argvs.values():  # warm-up: bytecode written, the memos made
        timed(argv, env=env)
    runs: dict[str, list[Run]] = {k: [] for k in argvs}
    for _ in range(repeat):
        for name, argv in argvs.items():
            runs[name].append(timed(argv, env=env))
    base = medians(runs["numpy"])
    rows = {}
    for name in commands:
        m = medians(runs[name])
        rows[name] = {**m, "ratio": m["wall_s"] / base["wall_s"],
                      "cpu_ratio": m["cpu_s"] / base["cpu_s"]}
    worst = max(rows, key=lambda k: rows[k]["ratio"])
    return {"numpy": base, "commands": rows, "worst": worst,
            "ratio": rows[worst]["ratio"], "goal": GOALS["startup"]}


def collision_row(work: Path, env: dict[str, str], repeat: int) -> dict[str, Any]:
    """Row 2: one impact through the CLI against its rendered case's ``./Allrun``."""
    out = work / "collision"
    argv = dpmval_argv("collision", "--force", "--out", str(out))
    timed(argv, env=env)  # warm-up, and the case ./Allrun then runs
    case = out / "openfoam"
    ours, raw = alternate(lambda: timed(argv, env=env),
                          lambda: timed(["./Allrun"], cwd=case, env=env), repeat)
    a, b = medians(ours), medians(raw)
    return {"dpmval": a, "allrun": b, "ratio": a["wall_s"] / b["wall_s"],
            "cpu_ratio": a["cpu_s"] / b["cpu_s"], "overhead_s": a["wall_s"] - b["wall_s"],
            "pair_ratios": pair_ratios(ours, raw),
            "goal": GOALS["collision"], "goal_overhead_s": GOALS["collision_overhead_s"]}


def suite_order(cases: Path) -> list[Path]:
    """The rendered cases in the order the suite starts them
    (:func:`dpmval.suites.collisions.start_order`: the cases its figures plot first,
    each group longest first)."""
    scene = CollisionScene()
    tables = {n: c.table for n, c in load_cases().items()}
    found = sorted(cases.glob("case*-openfoam"))
    order = start_order(
        [tables[int(c.name[4:6])] for c in found],
        [scene.n_steps(json.loads((c / "case.json").read_text(encoding="utf-8"))["parameters"])
         for c in found])
    return [found[i] for i in order]


def floor(cases: Sequence[Path], env: dict[str, str], width: int) -> Run:
    """Every case's ``./Allrun``, ``width`` at a time in the order given: the wall of
    the whole, the CPU of all of them."""
    todo = list(cases)
    lock = threading.Lock()
    done: list[Run] = []
    failed: list[BaseException] = []

    def worker() -> None:
        while True:
            with lock:
                if not todo or failed:
                    return
                case = todo.pop(0)
            try:
                run = timed(["./Allrun"], cwd=case, env=env)
            except BaseException as exc:  # noqa: B036 - handed to the caller's thread
                failed.append(exc)
                return
            with lock:
                done.append(run)

    t0 = time.perf_counter()
    threads = [threading.Thread(target=worker, daemon=True) for _ in range(width)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if failed:
        raise failed[0]
    return Run(time.perf_counter() - t0, sum(r.cpu_s for r in done),
               max(r.rss_mib for r in done))  # the largest case's, not a sum


def suite_row(work: Path, env: dict[str, str], repeat: int) -> dict[str, Any]:
    """Row 3: the 37-case suite through the CLI against its cases' Allrun."""
    out = work / "collisions"
    argv = dpmval_argv("collisions", "--force", "--out", str(out))
    timed(argv, env=env)  # warm-up: renders the cases the floor runs
    cases = suite_order(out / "cases")
    width = usable_cores()
    ours, raw = alternate(lambda: timed(argv, env=env), lambda: floor(cases, env, width),
                          repeat)
    a, b = medians(ours), medians(raw)
    return {"dpmval": a, "floor": b, "cases": len(cases), "at_a_time": width,
            "ratio": a["wall_s"] / b["wall_s"], "cpu_ratio": a["cpu_s"] / b["cpu_s"],
            "pair_ratios": pair_ratios(ours, raw), "goal": GOALS["suite"]}


def table(summary: dict[str, Any]) -> list[str]:
    """The three rows as text: what, ours, the floor, the ratios, the goal."""
    s, c, u = summary["startup"], summary["collision"], summary["suite"]
    n = s["numpy"]
    lines = [f"{'row':<40} {'dpmval':>16} {'raw / floor':>16} {'wall x':>7} {'CPU x':>6} "
             f"{'goal':>6}"]

    def row(what: str, a: dict[str, float], b: dict[str, float], ratio: float,
            cpu: float, goal: str) -> None:
        lines.append(f"{what:<40} {a['wall_s']:7.3f} s {a['rss_mib']:4.0f} MiB "
                     f"{b['wall_s']:7.3f} s {b['rss_mib']:4.0f} MiB {ratio:7.2f} {cpu:6.2f} "
                     f"{goal:>6}")

    for name, m in s["commands"].items():
        row(f"1 start-up: dpmval {name}", m, n, m["ratio"], m["cpu_ratio"],
            f"<= {s['goal']:g}")
    def spread(r: dict[str, Any]) -> None:
        pairs = r.get("pair_ratios") or []
        if len(pairs) > 1:
            lines.append(f"{'  each pair (wall x)':<40} {min(pairs):.2f} to {max(pairs):.2f} "
                         f"over {len(pairs)} pairs")

    row("2 one collision vs its ./Allrun", c["dpmval"], c["allrun"], c["ratio"],
        c["cpu_ratio"], f"<= {c['goal']:g}")
    lines.append(f"{'  overhead':<40} {c['overhead_s']:7.3f} s{'':>35} "
                 f"<= {c['goal_overhead_s']:g} s")
    spread(c)
    row(f"3 suite ({u['cases']} cases) vs Allrun {u['at_a_time']} at a time",
        u["dpmval"], u["floor"], u["ratio"], u["cpu_ratio"], f"<= {u['goal']:g}")
    spread(u)
    return lines


def bench_overhead(out_dir: Path, repeat: int = 3) -> dict[str, Any]:
    """Rows 1-3 (see the module's docstring) in ``out_dir/overhead``; ``lines``: the
    table."""
    work = Path(out_dir) / "overhead"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    env = child_env(work / "cache")
    load = os.getloadavg()[0]
    summary: dict[str, Any] = {
        "repeat": repeat, "load_average_before": load,
        "startup": startup_row(env, repeat),
        "collision": collision_row(work, env, repeat),
        "suite": suite_row(work, env, repeat),
        "load_average_after": os.getloadavg()[0]}
    summary["lines"] = table(summary)  # kept in overhead.json; the command prints them
    return summary
