"""One runner for every process dpmval launches: OpenFOAM applications and short commands.

Takes argument lists (never shell strings), writes ``log.<app>`` into the case, streams
``Time =`` progress (a bar on a terminal, periodic log lines otherwise), kills the whole
process group on timeout, and turns failures - exit code, ``FOAM FATAL ERROR``, floating
point exceptions, ``nan`` in residuals or cloud info - into :class:`SolverError` carrying
a log excerpt.

Every running application is registered here, so an interrupt (SIGINT, or the SIGTERM
that ``kill`` and SLURM send) stops all of their process groups at once - also those
started by worker threads of a concurrent sweep - and no new one starts after it. A
``kill -9`` of dpmval cannot be handled, so every application is started with a
parent-death signal (:data:`PARENT_DEATH`, Linux's ``PR_SET_PDEATHSIG`` through
util-linux's ``setpriv``): when dpmval dies, its solver gets SIGTERM at once, and mpirun
passes it to its ranks.
:func:`signal_app` reaches a running solver through the same registry (a chained segment's
"write now and stop"), and :func:`run_command` runs the short commands whose output is
read (``sbatch``, ``squeue``, ``sinfo``), so no other module starts processes itself.
"""

from __future__ import annotations

import collections
import functools
import logging
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from dpmval.errors import SolverError, SolverTimeout
from dpmval.foam.env import FoamEnv, find_foam

log = logging.getLogger(__name__)

TIME_RE = re.compile(r"^Time = ([-+0-9.eE]+)\s*$")
# "trapFpe: Floating point exception trapping enabled" is a banner, not a crash: match
# the signal handlers' stack frames and the shell's message at line start instead.
FATAL_RE = re.compile(r"FOAM FATAL (IO )?ERROR|Foam::sigFpe::sigHandler|Foam::sigSegv::|"
                      r"^Floating point exception|^Segmentation fault|MPI_ABORT was invoked")
# every FATAL_RE alternative holds one of these: a substring test costs a tenth of the
# regex's search, and a solver's log has tens of thousands of lines (37 700 for one
# collision case)
FATAL_HINTS = ("FATAL", "Foam::sig", "Floating point", "Segmentation", "MPI_ABORT")
NAN_RE = re.compile(r"(?<![A-Za-z])-?nan(?![A-Za-z])", re.IGNORECASE)
# Lines whose numbers describe the solution: a NaN there means the run is garbage.
NAN_CONTEXT_RE = re.compile(r"residual|Courant|continuity|momentum|energy|mass|"
                            r"Linear|Rotational|Time =", re.IGNORECASE)

ProgressCallback = Callable[[float], None]

# Why a parent-death signal, measured (strace of a 2-rank bed whose dpmval got kill -9):
# without it the solvers died only by accident - mpirun's next write to its stdout, a
# pipe to the dead dpmval, failed with EPIPE and mpirun's SIGPIPE handler aborted the job
# (SIGTERM to the ranks 1 s later); a serial solver dies of SIGPIPE on its next line. One
# silent for a while (reading a mesh, a long step) ran on until it printed. The signal
# makes it immediate and independent of output. ``setpriv`` sets it and execs the
# application (same pid: the process group, the registry and signal_app are unchanged).
# Linux sends it when the *thread* that started the child ends: run_app waits for its
# child in that thread, so it never ends first.
PARENT_DEATH = "TERM"


def _fatal(line: str) -> bool:
    """Does ``line`` report a crash (:data:`FATAL_RE`, behind its cheap hints)?"""
    h = FATAL_HINTS
    return ((h[0] in line or h[1] in line or h[2] in line or h[3] in line or h[4] in line)
            and FATAL_RE.search(line) is not None)


_LIVE: set[subprocess.Popen] = set()  # applications running now, in any thread
# re-entrant: stop_all() runs in a signal handler, maybe while this thread holds it
_LIVE_LOCK = threading.RLock()
STOPPING = threading.Event()  # set by stop_all(): no application starts, running ones end


class Stopped(KeyboardInterrupt):
    """An application was stopped by :func:`stop_all` (an interrupt), not by failing."""


def stop_all(sig: int = signal.SIGTERM) -> int:
    """Send ``sig`` to the process group of every running application (mpirun forwards
    it to its ranks) and refuse new ones; returns how many groups were signalled.

    Safe in a signal handler: it only sends signals. Each :func:`run_app` then reaps its
    own group (SIGKILL after a grace period) and raises :class:`Stopped`.
    """
    STOPPING.set()
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for proc in procs:
        try:
            os.killpg(proc.pid, sig)  # start_new_session: the group id is the leader's pid
        except ProcessLookupError:
            pass
    return len(procs)


def signal_app(app: str, sig: int) -> int:
    """Send ``sig`` to every running ``app`` started here (to mpirun for a parallel run,
    which forwards it to its ranks); returns how many were signalled.

    For asking a solver to do something rather than to end (SIGUSR1 with
    ``stopAtWriteNowSignal``: write the current time step and stop cleanly), so unlike
    :func:`stop_all` it signals the leader only and does not mark the process as stopping.
    """
    with _LIVE_LOCK:
        # run_app starts every one with a list of strings (Popen types args as any _CMD)
        procs = [p for p in _LIVE
                 if any(Path(str(a)).name == app for a in cast("list[str]", p.args))]
    for proc in procs:
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            pass
    return len(procs)


def run_command(cmd: Sequence[str], *, timeout: float = 60.0,
                env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run a short command whose output dpmval reads: an argument list (never a shell
    string), no stdin, stdout and stderr captured as text.

    Raises :class:`OSError` when it cannot start and :class:`subprocess.TimeoutExpired`
    once ``timeout`` is over (the command is killed); the exit code is the caller's to
    judge.
    """
    return subprocess.run(list(cmd), capture_output=True, encoding="utf-8", timeout=timeout,
                          stdin=subprocess.DEVNULL, env=None if env is None else dict(env))


@dataclass(frozen=True)
class RunResult:
    """What a finished application run left behind."""

    app: str
    case: Path
    log_path: Path
    wall_s: float
    last_time: float | None
    np: int


def _control_number(case: Path, entry: str) -> float | None:
    """A number entry of system/controlDict (None if unreadable or absent)."""
    try:
        text = (case / "system" / "controlDict").read_text(encoding="utf-8")
    except OSError:
        return None
    match = re.search(rf"^\s*{entry}\s+([-+0-9.eE]+)\s*;", text, re.MULTILINE)
    return float(match.group(1)) if match else None


@functools.cache
def parent_death_prefix() -> tuple[str, ...]:
    """``setpriv --pdeathsig TERM --`` (empty where setpriv or its option is missing: the
    applications then run as before, and a kill -9 of dpmval leaves them to SIGPIPE)."""
    exe = shutil.which("setpriv")
    if exe is None:
        log.warning("setpriv not found (util-linux): a solver outlives a kill -9 of dpmval "
                    "until it next writes output")
        return ()
    try:
        ok = subprocess.run([exe, "--pdeathsig", PARENT_DEATH, "--", "true"],
                            capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return (exe, "--pdeathsig", PARENT_DEATH, "--") if ok else ()


def read_end_time(case: Path) -> float | None:
    """endTime from system/controlDict, for progress and ETA (None if unreadable)."""
    return _control_number(case, "endTime")


def read_start_time(case: Path) -> float:
    """startTime from system/controlDict (0 if unreadable)."""
    start = _control_number(case, "startTime")
    return 0.0 if start is None else start


def duration(s: float | None) -> str:
    """Seconds as '42 s', '17 min', '3.2 h' or '1.5 d' ('–' when unknown)."""
    if s is None or not math.isfinite(s):
        return "–"
    s = float(s)
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 172800:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.1f} d"


class _Progress:
    """Renders simulated-time progress: a bar on a TTY, a log line every ``every_s`` otherwise.

    The rate is measured from the first step this solver reports (a resumed run starts
    at its restart time, not at 0; start-up costs before the first step are not stepping)
    and the ETA is that rate times what is left to ``end``: the run's end, which a
    segmented run (a bed's ``segment_time``) passes in, since its controlDict's endTime is
    only the segment's.
    """

    def __init__(self, label: str, start: float, end: float | None, enabled: bool,
                 every_s: float = 30.0):
        self.label = label
        self.start = start
        self.end = end
        self.enabled = enabled
        self.tty = enabled and sys.stderr.isatty()
        self.every_s = every_s
        self.t0 = time.monotonic()
        self.last_emit = self.t0
        self.first: tuple[float, float] | None = None  # (sim time, monotonic) of step one

    def rate(self, sim_time: float, now: float) -> float | None:
        """Wall seconds per simulated second since the first step (None: not yet known)."""
        if self.first is None or sim_time <= self.first[0]:
            return None
        return (now - self.first[1]) / (sim_time - self.first[0])

    def line(self, sim_time: float, now: float) -> tuple[float | None, str]:
        """(fraction of the run done, the text after the bar)."""
        elapsed = now - self.t0
        frac = None
        if self.end is not None and self.end > 0:
            frac = min(max(sim_time / self.end, 0.0), 1.0)
        rate = self.rate(sim_time, now)
        end_txt = f"{self.end:g}" if self.end is not None else "?"
        if rate is None or self.end is None:
            eta_txt, rate_txt = "ETA ?", ""
        else:
            eta_txt = f"ETA {duration(rate * max(self.end - sim_time, 0.0))}"
            rate_txt = (f", {duration(rate)} per simulated s since t="
                        f"{self.first[0]:.6g}" if self.first else "")
        pct = f"{100 * frac:.1f} %" if frac is not None else "?"
        return frac, (f"t={sim_time:.6g}/{end_txt} ({pct}) elapsed {duration(elapsed)}"
                      f"{rate_txt} {eta_txt}")

    def update(self, sim_time: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.first is None:
            self.first = (sim_time, now)
        if not self.tty and now - self.last_emit < self.every_s:
            return
        if self.tty and now - self.last_emit < 0.2:
            return
        self.last_emit = now
        frac, text = self.line(sim_time, now)
        if self.tty:
            width = 30
            filled = int(width * (frac or 0))
            bar = "#" * filled + "-" * (width - filled)
            sys.stderr.write(f"\r{self.label} [{bar}] {text}\x1b[K")
            sys.stderr.flush()
        else:
            log.info("%s %s", self.label, text)

    def close(self) -> None:
        if self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _excerpt(log_path: Path, hit_line: int | None, context_after: int = 30,
             tail: int = 40) -> str:
    try:
        lines = log_path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    if hit_line is not None:
        lo = max(hit_line - 10, 0)
        return "\n".join(lines[lo:hit_line + context_after])
    return "\n".join(lines[-tail:])


def _kill_group(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """SIGTERM the whole process group (mpirun and its ranks), then SIGKILL.

    The group id is the leader's pid (``start_new_session``), so stragglers are found
    even when the leader has already been reaped.
    """
    pgid = proc.pid
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, grace_s)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            # the leader is gone; make sure no straggler in its group survives
            try:
                os.killpg(pgid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            return
        except subprocess.TimeoutExpired:
            continue


def run_app(
    case: Path | str,
    app: str,
    args: Sequence[str] = (),
    *,
    np: int = 1,
    timeout: float | None = None,
    progress: bool = True,
    log_name: str | None = None,
    foam: FoamEnv | None = None,
    on_time: ProgressCallback | None = None,
    check_nan: bool = True,
    run_end: float | None = None,
) -> RunResult:
    """Run ``app`` in ``case``; with ``np > 1`` under ``mpirun -np N ... -parallel``.

    ``run_end``: the end of the whole run when this invocation is one segment of it (the
    progress line's ETA is to that end; default the controlDict's endTime).

    Raises :class:`SolverError` (with a log excerpt) on any failure and
    :class:`SolverTimeout` after killing the process group when ``timeout`` expires.
    """
    case = Path(case).resolve()
    foam = foam or find_foam()
    log_path = case / (log_name or f"log.{app}")
    cmd = [foam.app_path(app), "-case", str(case), *args]
    if np > 1:
        if foam.mpirun is None:
            raise SolverError(app, case, f"np={np} requested but mpirun is not installed")
        cmd = [str(foam.mpirun), "-np", str(np), *cmd, "-parallel"]
    cmd = [*parent_death_prefix(), *cmd]  # it ends when dpmval does, even by kill -9
    bar = _Progress(f"{app} {case.name}", read_start_time(case),
                    run_end if run_end is not None else read_end_time(case), enabled=progress)
    t0 = time.monotonic()
    last_time: float | None = None
    fatal_line: int | None = None
    nan_line: int | None = None
    timed_out = threading.Event()
    tmp_log = log_path.with_name(log_path.name + ".running")
    if STOPPING.is_set():
        raise Stopped(f"{app} not started: interrupted")
    with open(tmp_log, "w", encoding="utf-8") as logf:
        env = dict(foam.env, PWD=str(case))  # else OpenFOAM warns "PWD is not the cwd()"
        started: list[subprocess.Popen] = []
        try:
            with _LIVE_LOCK:  # checked and registered as one step: stop_all() sees it
                if STOPPING.is_set():
                    raise Stopped(f"{app} not started: interrupted")
                started.append(subprocess.Popen(
                    cmd, cwd=case, env=env, stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, encoding="utf-8",
                    errors="replace", bufsize=1, start_new_session=True))
                _LIVE.add(started[0])
        except BaseException:  # an interrupt between the start and the registration
            for p in started:
                _kill_group(p)
                with _LIVE_LOCK:
                    _LIVE.discard(p)
            raise
        proc = started[0]

        def on_timeout() -> None:
            timed_out.set()
            _kill_group(proc)

        timer = threading.Timer(timeout, on_timeout) if timeout else None
        if timer:
            timer.daemon = True
            timer.start()
        try:
            assert proc.stdout is not None
            for lineno, line in enumerate(proc.stdout):
                try:
                    logf.write(line)
                except OSError as exc:  # a full disk: name the file the write was for
                    raise OSError(exc.errno, exc.strerror, str(tmp_log)) from exc
                match = TIME_RE.match(line)
                if match:
                    last_time = float(match.group(1))
                    bar.update(last_time)
                    if on_time:
                        on_time(last_time)
                if fatal_line is None and _fatal(line):
                    fatal_line = lineno
                if (check_nan and nan_line is None and "nan" in line.lower()
                        and NAN_RE.search(line) and NAN_CONTEXT_RE.search(line)):
                    nan_line = lineno
                    # a NaN never heals: stop burning CPU on it
                    _kill_group(proc)
            proc.wait()
            if STOPPING.is_set():  # stop_all() ended it: reap stragglers, not a failure
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                raise Stopped(f"{app} stopped in {case}: interrupted")
        except BaseException:
            _kill_group(proc)
            raise
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(proc)
            if timer:
                timer.cancel()
            bar.close()
    os.replace(tmp_log, log_path)
    wall = time.monotonic() - t0
    if timed_out.is_set():
        raise SolverTimeout(app, case, f"timed out after {timeout:g} s (process group killed)",
                            _excerpt(log_path, None), proc.returncode)
    if nan_line is not None:
        raise SolverError(app, case, "NaN in the solution (residuals or cloud info)",
                          _excerpt(log_path, nan_line, context_after=5), proc.returncode)
    if fatal_line is not None:
        raise SolverError(app, case, "fatal error in log", _excerpt(log_path, fatal_line),
                          proc.returncode)
    if proc.returncode != 0:
        raise SolverError(app, case, f"exit code {proc.returncode}", _excerpt(log_path, None),
                          proc.returncode)
    return RunResult(app=app, case=case, log_path=log_path, wall_s=wall, last_time=last_time,
                     np=np)


def processor_dirs(case: Path) -> list[Path]:
    return sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))


def time_dirs(case: Path) -> list[tuple[float, Path]]:
    """Numeric time folders of a case (or of one processor folder), sorted by time."""
    out: list[tuple[float, Path]] = []
    for child in case.iterdir():
        if not child.is_dir():
            continue
        try:
            out.append((float(child.name), child))
        except ValueError:
            continue
    return sorted(out)


def latest_time(case: Path) -> float:
    """Latest written time, looking into processor folders for a decomposed case."""
    procs = processor_dirs(case)
    dirs = time_dirs(procs[0]) if procs else time_dirs(case)
    return dirs[-1][0] if dirs else 0.0


def run_solver(
    case: Path | str,
    app: str,
    *,
    np: int = 1,
    timeout: float | None = None,
    progress: bool = True,
    reconstruct: bool = False,
    resume: bool = False,
    on_time: ProgressCallback | None = None,
    foam: FoamEnv | None = None,
    run_end: float | None = None,
) -> RunResult:
    """Run a solver serially or decomposed over ``np`` MPI ranks (``run_end``: see
    :func:`run_app`).

    With ``resume`` a decomposed case keeps its processor folders (the controlDict's
    ``startFrom latestTime`` picks up the last written time); otherwise it is decomposed
    afresh. ``reconstructPar`` runs only when ``reconstruct`` asks for it.
    """
    case = Path(case).resolve()
    foam = foam or find_foam()
    if np > 1:
        procs = processor_dirs(case)
        if not (resume and len(procs) == np):
            run_app(case, "decomposePar", ["-force"], progress=False, foam=foam,
                    timeout=timeout)
    result = run_app(case, app, np=np, timeout=timeout, progress=progress, on_time=on_time,
                     foam=foam, run_end=run_end)
    if np > 1 and reconstruct:
        run_app(case, "reconstructPar", ["-newTimes"], progress=False, foam=foam,
                timeout=timeout)
    return result


def tail_log(log_path: Path, lines: int = 40) -> str:
    """The last lines of a log (for error messages from callers)."""
    try:
        with open(log_path, encoding="utf-8", errors="replace") as fh:
            return "".join(collections.deque(fh, maxlen=lines))
    except OSError:
        return ""
