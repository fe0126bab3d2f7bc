"""Runner behaviour that needs a misbehaving application: scripted stand-ins on PATH.

(The real-solver failures — a broken dictionary, a timeout under mpirun — are in
test_foundation_solver.py.)"""

from __future__ import annotations

import dataclasses
import logging
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from dpmval.errors import SolverError
from dpmval.foam.runner import FATAL_RE, _fatal, _Progress, run_app, signal_app


def _fake_app(tmp_path, foam, name: str, body: str):
    bindir = tmp_path / "bin"
    bindir.mkdir(exist_ok=True)
    script = bindir / name
    script.write_text("#!/bin/sh\n" + body, encoding="utf-8")
    script.chmod(0o755)
    env = dict(foam.env, PATH=f"{bindir}:{foam.env['PATH']}")
    case = tmp_path / "case"
    (case / "system").mkdir(parents=True, exist_ok=True)
    (case / "system" / "controlDict").write_text("startTime 0;\nendTime 3;\n", encoding="utf-8")
    return case, dataclasses.replace(foam, env=env)


def test_nan_in_cloud_info_fails_fast_with_excerpt(tmp_path, foam):
    case, fake = _fake_app(tmp_path, foam, "fakeFoam", """
echo "Time = 1"
echo "    Linear kinetic energy           = 1e-6"
echo "Time = 2"
echo "    Linear kinetic energy           = nan"
sleep 60
""")
    t0 = time.monotonic()
    with pytest.raises(SolverError) as err:
        run_app(case, "fakeFoam", foam=fake, progress=False)
    assert time.monotonic() - t0 < 20  # killed on sight, not after the sleep
    assert "NaN" in err.value.reason and "= nan" in err.value.log_excerpt
    assert (case / "log.fakeFoam").read_text(encoding="utf-8").count("Time =") == 2


def test_nonzero_exit_without_fatal_message(tmp_path, foam):
    case, fake = _fake_app(tmp_path, foam, "crashFoam", 'echo "Time = 1"\nexit 7\n')
    with pytest.raises(SolverError) as err:
        run_app(case, "crashFoam", foam=fake, progress=False)
    assert err.value.returncode == 7 and "exit code 7" in str(err.value)


def test_fpe_banner_is_not_a_failure(tmp_path, foam):
    case, fake = _fake_app(tmp_path, foam, "okFoam", """
echo "trapFpe: Floating point exception trapping enabled (FOAM_SIGFPE)."
echo "Time = 1"
echo "End"
""")
    result = run_app(case, "okFoam", foam=fake, progress=False)
    assert result.last_time == 1.0


def test_progress_lines_when_not_a_terminal(caplog):
    bar = _Progress("DPMFoam case", start=0.0, end=2.0, enabled=True, every_s=0.0)
    bar.tty = False
    with caplog.at_level(logging.INFO, logger="dpmval.foam.runner"):
        bar.update(0.5)
        time.sleep(0.01)
        bar.update(1.0)
    messages = [r.getMessage() for r in caplog.records]
    assert any("t=0.5/2" in m and "25.0 %" in m for m in messages)
    assert any("50.0 %" in m and "ETA" in m for m in messages)


def test_progress_after_a_resume_counts_from_the_restart():
    """A bed resumed at 4.63 s whose segment ends at 5.13 s and whose run ends at 6 s,
    stepping at 2.6 h per simulated second: the ETA is that rate times the 1.36 s left of
    the run (3.5 h), not the time so far scaled by t/endTime counted from 0 (the old line
    read "t=4.6407/5.13 (90.5 %) ... ETA 13 s")."""
    bar = _Progress("DPMFoam case", start=0.0, end=6.0, enabled=True)
    rate = 2.6 * 3600
    bar.first = (4.63, 1000.0)  # the first step the resumed solver reports
    frac, text = bar.line(4.6407, 1000.0 + rate * 0.0107)
    assert "t=4.6407/6 (77.3 %)" in text
    assert "2.6 h per simulated s since t=4.63" in text and text.endswith("ETA 3.5 h")
    assert frac == pytest.approx(4.6407 / 6)


def test_signal_app_reaches_the_running_solver(tmp_path, foam):
    """A chained segment's "write now and stop" (SIGUSR1) goes to the solver this process
    started, through the runner's registry of running applications."""
    case, fake = _fake_app(tmp_path, foam, "segFoam", """
trap 'echo "Time = 2"; echo "End"; exit 0' USR1
echo "Time = 1"
for i in $(seq 1 600); do sleep 0.1; done
""")
    sent: list[int] = []
    timer = threading.Timer(1.0, lambda: sent.append(signal_app("segFoam", signal.SIGUSR1)))
    timer.start()
    t0 = time.monotonic()
    result = run_app(case, "segFoam", foam=fake, progress=False)
    assert sent == [1] and result.last_time == 2.0
    assert time.monotonic() - t0 < 30  # stopped by the signal, not after the loop


@pytest.mark.parametrize("np_", [1, 2])
def test_kill_9_of_dpmval_ends_a_silent_application(tmp_path, foam, np_):
    """dpmval killed with SIGKILL: its application gets the parent-death signal at once,
    even one that prints nothing (before, only its next write to the closed pipe ended it,
    and this one would have slept on for two minutes). With 2 ranks the signal goes to
    mpirun, which ends both (the real 2-rank bed did the same, 1.5 s after the kill:
    docs/faults.md)."""
    case, _ = _fake_app(tmp_path, foam, "quietFoam",
                        f'echo $$ >> {tmp_path}/app.pids\nexec sleep 120\n')
    script = ("import dataclasses, sys\nfrom pathlib import Path\n"
              "from dpmval.foam.env import find_foam\nfrom dpmval.foam.runner import run_app\n"
              "foam = find_foam()\n"
              "env = dict(foam.env, PATH=sys.argv[1] + ':' + foam.env['PATH'])\n"
              "run_app(Path(sys.argv[2]), 'quietFoam', foam=dataclasses.replace(foam, env=env),"
              f" progress=False, np={np_})\n")
    runner = subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "bin"), str(case)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    pidfile = tmp_path / "app.pids"
    deadline = time.monotonic() + 120
    while not (pidfile.is_file() and len(pidfile.read_text(encoding="utf-8").split()) == np_):
        assert runner.poll() is None, runner.stderr.read() if runner.stderr else ""
        assert time.monotonic() < deadline, "the application never started"
        time.sleep(0.1)
    apps = [int(p) for p in pidfile.read_text(encoding="utf-8").split()]

    def alive(pid: int) -> bool:
        try:
            return "zombie" not in open(f"/proc/{pid}/status", encoding="utf-8").read()
        except OSError:
            return False

    try:
        runner.kill()  # SIGKILL: nothing in dpmval runs
        runner.wait(timeout=30)
        t0 = time.monotonic()
        while any(map(alive, apps)) and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        left = [p for p in apps if alive(p)]
        assert not left, f"pids {left} outlived their killed dpmval"
        print(f"{np_} rank(s) gone {time.monotonic() - t0:.2f} s after the kill -9")
    finally:
        for pid in apps:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.parametrize("line", [
    "--> FOAM FATAL ERROR:", "--> FOAM FATAL IO ERROR:",
    "#0  Foam::sigFpe::sigHandler(int) at ??:?", "#1  Foam::sigSegv::sigHandler(int)",
    "Floating point exception (core dumped)", "Segmentation fault (core dumped)",
    "MPI_ABORT was invoked on rank 1 in communicator MPI_COMM_WORLD",
])
def test_every_fatal_pattern_passes_its_cheap_hint(line):
    """The substring hints in front of FATAL_RE never hide a crash it would find."""
    assert FATAL_RE.search(line) and _fatal(line)


def test_banners_and_numbers_are_not_fatal():
    for line in ("trapFpe: Floating point exception trapping enabled (FOAM_SIGFPE).",
                 "Time = 0.00012", "    2 move-collide subCycles", "Courant Number mean: 0"):
        assert not _fatal(line)


def test_a_nan_is_found_behind_the_lowercase_hint(tmp_path, foam):
    case, env = _fake_app(tmp_path, foam, "nanApp",
                          "echo 'Time = 1'\necho 'Courant Number mean: NaN max: 1'\nsleep 5\n")
    with pytest.raises(SolverError, match="NaN"):
        run_app(case, "nanApp", progress=False, foam=env, timeout=30)
