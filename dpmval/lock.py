"""One dpmval at a time per output folder: an advisory ``flock`` beside the folder.

Two runs writing into one case folder would delete each other's files mid-run. The lock
is ``flock`` on ``<parent>/.<folder>.dpmval-lock`` (beside the folder, not in it: a case
folder is deleted and renamed into place when it is rendered afresh). The kernel drops
the lock when its process ends however it ends, so a killed run leaves no stale lock;
the file itself stays and only says who held it last. The second run is refused with
the holder's process id and command line (exit 2), or with ``--wait`` queues behind it.
Commands call :func:`hold_folder` once their input is checked (nothing is written for
bad input); ``dpmval.cli.main`` releases what they hold when they return.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import logging
import os
import shlex
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from dpmval.errors import DpmvalError

log = logging.getLogger(__name__)


class FolderInUse(DpmvalError):
    """Another process holds the folder's lock (bad timing, not a broken harness: exit 2)."""

    def __init__(self, folder: Path, holder: str):
        self.folder = folder
        self.holder = holder
        super().__init__(f"{folder} is in use by {holder}; wait for it to finish, choose "
                         f"another --out, or add --wait to start when it is done")


def add_wait_option(parser: argparse.ArgumentParser) -> None:
    """``--wait``: queue behind another dpmval using the same output folder."""
    parser.add_argument("--wait", dest="wait_lock", action="store_true",
                        help="if another dpmval is writing into the same --out folder, "
                             "wait for it to finish instead of exiting (exit code 2)")


def lock_path(folder: Path | str) -> Path:
    folder = Path(folder).absolute()
    return folder.parent / f".{folder.name}.dpmval-lock"


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 4096, 0).decode(errors="replace").strip()
    except OSError:
        text = ""
    return text or "another process (it has not written its name yet)"


@contextlib.contextmanager
def folder_lock(folder: Path | str, *, wait: bool = False) -> Iterator[Path]:
    """Hold ``folder``'s lock for the ``with`` block (creating its parent if needed).

    Raises :class:`FolderInUse` when another process holds it and ``wait`` is False.
    Waiting is interruptible (SIGINT/SIGTERM end it like any other wait).
    """
    folder = Path(folder).absolute()
    path = lock_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            if not wait:
                raise FolderInUse(folder, holder) from None
            log.info("%s is in use by %s: waiting for it (--wait)", folder, holder)
            t0 = time.monotonic()
            fcntl.flock(fd, fcntl.LOCK_EX)
            log.info("%s is free after %.0f s: going on", folder, time.monotonic() - t0)
        me = (f"process {os.getpid()} (dpmval {shlex.join(sys.argv[1:])}) since "
              f"{time.strftime('%Y-%m-%d %H:%M:%S')}")
        os.ftruncate(fd, 0)
        os.pwrite(fd, (me + "\n").encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock


_HELD: list[tuple[Path, contextlib.ExitStack | None]] = []  # this process's held locks


def hold_folder(folder: Path | str, *, wait: bool = False) -> Path:
    """Take ``folder``'s lock until the command ends (:func:`command_scope` in
    ``dpmval.cli.main`` releases it; without one, when the process ends).

    One line in a command, right before it writes: ``hold_folder(args.out,
    wait=args.wait_lock)``. Re-entrant within a process (``validate`` runs commands
    in-process): a folder this process holds already is not locked twice.
    """
    path = lock_path(folder)
    if any(held == path for held, _ in _HELD):
        _HELD.append((path, None))
        return path
    stack = contextlib.ExitStack()
    stack.enter_context(folder_lock(folder, wait=wait))
    _HELD.append((path, stack))
    return path


@contextlib.contextmanager
def command_scope() -> Iterator[None]:
    """Release the locks :func:`hold_folder` took inside this block."""
    mark = len(_HELD)
    try:
        yield
    finally:
        while len(_HELD) > mark:
            _, stack = _HELD.pop()
            if stack is not None:
                stack.close()
