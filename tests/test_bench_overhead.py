"""``dpmval bench overhead``'s pieces (the bench itself runs the 37-case suite 2 x repeat
+ 1 times: run by hand, its ratios in docs/overhead.md): a child's CPU includes the solvers
it reaps, a failed child is an error rather than a ratio, and the table shows every row
against its goal."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from dpmval.bench import overhead as ov
from dpmval.errors import HarnessError


def test_a_childs_cpu_counts_the_children_it_reaped():
    """What the one-collision row times is dpmval and the solver it starts: a child that
    only waits on a busy grandchild still shows the grandchild's CPU."""
    busy = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass"
    run = ov.timed([sys.executable, "-c",
                    f"import subprocess, sys; subprocess.run([sys.executable, '-c', {busy!r}])"])
    assert run.cpu_s >= 0.3
    assert run.wall_s >= run.cpu_s * 0.5  # one process at a time: wall covers most of it


def test_a_failed_child_is_an_error_naming_it():
    with pytest.raises(HarnessError, match=r"exited 3: boom"):
        ov.timed([sys.executable, "-c", "import sys; print('boom', file=sys.stderr); "
                  "sys.exit(3)"])


def test_the_table_has_every_row_with_its_ratios_and_goal():
    r = {"wall_s": 2.0, "cpu_s": 1.0, "rss_mib": 50.0}
    base = {"wall_s": 1.0, "cpu_s": 0.5, "rss_mib": 25.0}
    summary = {
        "startup": {"numpy": base, "goal": 3.0,
                    "commands": {"--help": {**r, "ratio": 2.0, "cpu_ratio": 2.0}}},
        "collision": {"dpmval": r, "allrun": base, "ratio": 2.0, "cpu_ratio": 2.0,
                      "overhead_s": 1.0, "goal": 2.5, "goal_overhead_s": 0.15},
        "suite": {"dpmval": r, "floor": base, "cases": 37, "at_a_time": 2, "ratio": 2.0,
                  "cpu_ratio": 2.0, "goal": 1.3}}
    lines = ov.table(summary)
    assert [line.split()[0] for line in lines[1:]] == ["1", "2", "overhead", "3"]
    # with the pairs' own ratios, each of rows 2 and 3 says their spread
    summary["suite"]["pair_ratios"] = [1.3, 0.95, 1.1]
    spread = ov.table(summary)
    assert spread[:5] == lines and spread[5].split()[:2] == ["each", "pair"]
    assert "0.95 to 1.30 over 3 pairs" in spread[5]
    assert ov.pair_ratios([ov.Run(2.0, 1.0, 1.0)], [ov.Run(1.6, 1.0, 1.0)]) == [1.25]
    assert "dpmval --help" in lines[1] and lines[1].rstrip().endswith("<= 3")
    assert "2.00" in lines[2] and lines[2].rstrip().endswith("<= 2.5")
    assert lines[3].rstrip().endswith("<= 0.15 s")
    assert "37 cases" in lines[4] and lines[4].rstrip().endswith("<= 1.3")


def test_an_interrupted_child_is_ended_with_what_it_started(tmp_path):
    """Ctrl-C during a timed command ends its whole process group (GNU time, the command
    and its solvers), not GNU time alone."""
    pid_file = tmp_path / "grandchild.pid"
    spawn = ("import subprocess, sys\n"
             "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
             f"open({str(pid_file)!r}, 'w').write(str(p.pid))\np.wait()")

    def interrupt(*_):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 3.0)
        with pytest.raises(KeyboardInterrupt):
            ov.timed([sys.executable, "-c", spawn])
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    pid = int(pid_file.read_text(encoding="utf-8"))
    for _ in range(100):  # reaped by its own parent, or by init once that is gone
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"the grandchild {pid} still runs")
