"""The ``dpmval`` command line: ``main(argv=None) -> int``, testable in-process.

Each subcommand is one short module under :mod:`dpmval.commands`: ``add_args(parser)``
and a handler ``run(args) -> exit code`` that calls the library. :data:`COMMANDS` wires
them here, explicitly, by module name and help text: only the command being run is
imported (``dpmval -h`` lists them all and imports none), so a command starts in what its
own imports cost. This module maps the library's errors to exit codes and turns
SIGINT/SIGTERM into a clean stop.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import os
import shlex
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType

from dpmval import __version__
from dpmval.commands.common import size_text
from dpmval.errors import CheckFailed, DpmvalError, HarnessError, ParameterError
from dpmval.foam import runner
from dpmval.lock import FolderInUse, command_scope

EXIT_OK, EXIT_CHECK_FAILED, EXIT_HARNESS, EXIT_USAGE = 0, 1, 3, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + SIGINT, 128 + SIGTERM
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)

log = logging.getLogger(__name__)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, SLURM at its time limit): handled exactly like Ctrl-C, so every
    ``finally`` and interrupt path runs, but exits 143."""


# name, module (add_args + run), one-line help: in the order `dpmval -h` lists them. The
# module is a path, imported only when its command runs (or its own --help is asked):
# a command's start-up costs what it runs, and `dpmval -h` lists them all from here.
COMMANDS = (
    ("baseline", "baseline", "show or re-measure the baseline of DPMFoam v1912's known "
     "deviations (the report's second verdict)"),
    ("bed", "bed", "the fluidized bed (paper Sect. 4.2): Tables 4-5, Figs. 7-9"),
    ("bed-compare", "bed_compare", "two bed runs (two codes, two settings): every Tables "
     "4-5 column within 2 combined SE, each over its own stationary window"),
    ("bed-state", "bed_state", "save, list, verify or seal the committable state of a "
     "long bed run (resumed by `dpmval bed --resume` on another machine)"),
    ("bench", "bench", "benchmarks (run time, ratios)"),
    ("cache", "cache", "show or trim the result cache"),
    ("collect", "collect", "wait for a SLURM job record and print its results"),
    ("collision", "collision", "one two-body impact (particle-particle or wall)"),
    ("collisions", "collisions", "paper cases 1-37 (Tables 1-2) with their checks"),
    ("coupling", "coupling", "a bed case's momentum budget: what the particles get "
     "against what the gas's pressure carries (run it with keep_raw)"),
    ("doctor", "doctor", "report the OpenFOAM installation dpmval will drive"),
    ("ergun", "ergun", "pressure drop vs gas velocity (paper Fig. 12)"),
    ("exec-case", "exec_case", "run one already-rendered case (used by batch jobs)"),
    ("export", "export", "export a case's mesh, gas fields and particles"),
    ("oblique", "oblique", "oblique impacts with friction: tangential impulse, spin and "
     "rebound angle vs theory, dt-convergence"),
    ("refdem", "refdem", "the reference soft-sphere DEM (OpenFOAM's contact models, "
     "no CFD)"),
    ("report", "report", "build reports/index.html and reports/validation.pdf from the "
     "results that exist"),
    ("run", "run", "render, run and store one case of a scene"),
    ("slurm", "slurm", "submit scene cases to SLURM, watch or cancel them"),
    ("stress", "stress", "stability stress tests: sweep until it breaks, classify each "
     "run, map the boundary"),
    ("tune", "tune", "cheapest settings within an error budget"),
    ("validate", "validate", "run every validation at a profile, then the report"),
    ("watch", "watch", "live page / table of a running, stopped or finished bed case "
     "(reads its reduced store; starts nothing)"),
)
ALL = "*"  # build_parser(ALL): every command's full arguments (tests walk them)


def command_module(name: str) -> ModuleType:
    """The module of command ``name`` (``"bed-state"`` -> :mod:`dpmval.commands.bed_state`),
    imported now."""
    path = next(mod for cmd, mod, _ in COMMANDS if cmd == name)
    return importlib.import_module(f"dpmval.commands.{path}")


def requested(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names: its first word that is not an option (the top-level
    options take no value), if it is a command."""
    names = {cmd for cmd, _, _ in COMMANDS}
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in names else None


def build_parser(command: str | None = ALL) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported and given its arguments (all of
    them with :data:`ALL`). Without a command (``dpmval -h``, a misspelt one) every
    command is listed by name and help text; with one, it is the only sub-parser: each
    sub-parser costs ~2 ms of argparse's gettext look-ups (a file-system search per
    message), 45 ms of the 90 ms a collision's main thread spent in Python."""
    parser = argparse.ArgumentParser(
        prog="dpmval", description="Validate OpenFOAM's DPMFoam against Fernandes et al. 2018")
    parser.add_argument("--version", action="version", version=f"dpmval {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, _, help_text in COMMANDS:
        if command not in (ALL, None, name):
            continue
        p = sub.add_parser(name, help=help_text)
        if command in (ALL, name):
            module = command_module(name)
            module.add_args(p)
            p.set_defaults(func=module.run)
    if command in (ALL, "validate"):
        # validate runs its steps through this same entry point (handed down: no command
        # imports the CLI), so each step's exit code and interrupts are the typed command's
        sub.choices["validate"].set_defaults(main=main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(requested(argv))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        datefmt="%H:%M:%S")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        with _interrupts(), command_scope():
            return int(args.func(args) or 0)
    except FolderInUse as exc:
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ParameterError as exc:
        print(f"dpmval: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except CheckFailed as exc:
        print(f"dpmval: check failed: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except HarnessError as exc:
        if _pending(exc):  # --no-wait on a cluster: not an error, results come later
            print(f"dpmval: {exc}", file=sys.stderr)
            return EXIT_OK
        full = _disk_full(exc)  # e.g. a sweep's case that failed on a full disk
        if full is not None:
            print(_disk_full_message(full, args, argv), file=sys.stderr)
            return EXIT_HARNESS
        print(f"dpmval: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_HARNESS
    except DpmvalError as exc:  # pragma: no cover - every error is one of the above
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_HARNESS
    except KeyboardInterrupt as exc:
        if _NESTED[0]:  # a step of `validate`: the interrupt ends the whole command
            raise
        what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        print(f"dpmval: {what}; {_continue_hint(args, argv)}", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    except OSError as exc:
        full = _disk_full(exc)
        if full is not None:
            print(_disk_full_message(full, args, argv), file=sys.stderr)
        else:  # permissions, a vanished file, ...: one line; -v shows the traceback
            log.debug("traceback", exc_info=True)
            where = f": {exc.filename}" if exc.filename else ""
            print(f"dpmval: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_HARNESS


@contextlib.contextmanager
def _interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM stop every running solver's process group (in any thread) and
    raise in the main thread; the previous handlers come back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_signal(signum: int, frame: object) -> None:
        runner.stop_all()
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    outer = _NESTED[0] == 0
    if outer:
        runner.STOPPING.clear()
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    _NESTED[0] += 1
    try:
        yield
    finally:
        _NESTED[0] -= 1
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if outer:
            runner.STOPPING.clear()


_NESTED = [0]  # main() calls running inside _interrupts (validate runs its steps in-process)


def _continue_hint(args: argparse.Namespace, argv: list[str], when: str = "") -> str:
    """How to pick up where an interrupted command stopped (a command that caches
    nothing says what it left instead: ``fault_note``)."""
    note = getattr(args, "fault_note", None)
    if note:
        return f"{note}; {when}rerun the same command"
    if hasattr(args, "resume"):
        again = argv if args.resume else [*argv, "--resume"]
        return f"what was reduced is kept; {when}continue with: dpmval {shlex.join(again)}"
    return f"finished cases are cached: {when}rerun the same command to continue"


def _pending(exc: BaseException) -> bool:
    """Is ``exc`` :class:`dpmval.execution.jobs.Pending`? Looked up where it was raised
    from, not imported: the executors (numpy, Jinja, the scenes) are no part of every
    command's start-up, and a Pending exists only once its module is imported."""
    jobs = sys.modules.get("dpmval.execution.jobs")
    return jobs is not None and isinstance(exc, jobs.Pending)


def _disk_full(exc: BaseException) -> OSError | None:
    """The disk-full error behind ``exc`` (itself, a cause or a context), preferring one
    that names its file."""
    found: list[OSError] = []
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if isinstance(cur, OSError) and cur.errno in DISK_FULL:
            found.append(cur)
        cur = cur.__cause__ or cur.__context__
    named = [e for e in found if e.filename]
    return (named or found)[0] if found else None


def _disk_full_message(exc: OSError, args: argparse.Namespace, argv: list[str]) -> str:
    """One line: the file (or the output folder), the file system's free and total
    space, and how to go on once space is freed."""
    # a copy's error names its source first and the file it was writing second
    named = exc.filename2 or exc.filename
    path = Path(named) if named else getattr(args, "out", None)
    where = f" writing {path}" if path is not None else ""
    space = ""
    if path is not None:
        probe = Path(path).absolute()
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        try:
            st = os.statvfs(probe)
            mount = probe
            while mount != mount.parent and os.stat(mount.parent).st_dev == os.stat(probe).st_dev:
                mount = mount.parent
            space = (f" (file system {mount}: {size_text(st.f_bavail * st.f_frsize)} free "
                     f"of {size_text(st.f_blocks * st.f_frsize)})")
        except OSError:
            pass
    what = "quota exceeded" if exc.errno == errno.EDQUOT else "no space left on device"
    hint = _continue_hint(args, argv, when="once space is freed, ")
    kept = "" if getattr(args, "fault_note", None) else "nothing unfinished is cached; "
    return f"dpmval: {what}{where}{space}; {kept}{hint}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
