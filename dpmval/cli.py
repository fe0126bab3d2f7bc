"""The ``dpmval`` command line: ``main(argv=None) -> int``, testable in-process.

Each subcommand lives in its own module under :mod:`dpmval.commands` and exposes
``register(subparsers)``; that function adds its parser and sets ``func`` (taking the
parsed namespace and returning an exit code). Modules are discovered automatically.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import os
import pkgutil
import shlex
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from dpmval import __version__
from dpmval.errors import CheckFailed, DpmvalError, HarnessError, ParameterError
from dpmval.execution import Pending
from dpmval.foam import runner
from dpmval.lock import FolderInUse, command_scope

EXIT_OK, EXIT_CHECK_FAILED, EXIT_HARNESS, EXIT_USAGE = 0, 1, 3, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + SIGINT, 128 + SIGTERM
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)

log = logging.getLogger(__name__)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, SLURM at its time limit): handled exactly like Ctrl-C, so every
    ``finally`` and interrupt path runs, but exits 143."""


def build_parser() -> argparse.ArgumentParser:
    import dpmval.commands as commands

    parser = argparse.ArgumentParser(
        prog="dpmval", description="Validate OpenFOAM's DPMFoam against Fernandes et al. 2018")
    parser.add_argument("--version", action="version", version=f"dpmval {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"dpmval.commands.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        datefmt="%H:%M:%S")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        with _interrupts(), command_scope():
            return int(args.func(args) or 0)
    except FolderInUse as exc:
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ParameterError as exc:
        print(f"dpmval: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Pending as exc:  # --no-wait on a cluster: not an error, results come later
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_OK
    except CheckFailed as exc:
        print(f"dpmval: check failed: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except HarnessError as exc:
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
    """How to pick up where an interrupted command stopped."""
    if hasattr(args, "resume"):
        again = argv if args.resume else [*argv, "--resume"]
        return f"what was reduced is kept; {when}continue with: dpmval {shlex.join(again)}"
    return f"finished cases are cached: {when}rerun the same command to continue"


def _disk_full(exc: BaseException) -> OSError | None:
    """The disk-full error behind ``exc`` (itself, a cause or a context), preferring one
    that names its file."""
    found: list[OSError] = []
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in DISK_FULL:
            found.append(exc)
        exc = exc.__cause__ or exc.__context__
    named = [e for e in found if e.filename]
    return (named or found or [None])[0]


def _disk_full_message(exc: OSError, args: argparse.Namespace, argv: list[str]) -> str:
    """One line: the file (or the output folder), the file system's free and total
    space, and how to go on once space is freed."""
    path = Path(exc.filename) if exc.filename else getattr(args, "out", None)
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
            space = (f" (file system {mount}: {_size(st.f_bavail * st.f_frsize)} free of "
                     f"{_size(st.f_blocks * st.f_frsize)})")
        except OSError:
            pass
    what = "quota exceeded" if exc.errno == errno.EDQUOT else "no space left on device"
    hint = _continue_hint(args, argv, when="once space is freed, ")
    return f"dpmval: {what}{where}{space}; the unfinished run was not cached; {hint}"


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
