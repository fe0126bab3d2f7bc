"""Output folders: refuse one dpmval cannot write to before anything is rendered or run.

A folder the user names (``--out``, ``--results``, ``--reports``) that cannot be written is
bad input (exit 2, one line naming it), not a traceback after minutes of solver time. The
check writes nothing that stays: it creates and removes an empty probe folder in the
nearest existing ancestor, so even a folder that does not exist yet is checked where it
would be created.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import errno
import io
import os
import shutil
import tempfile
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError, ParameterError


def check_writable(path: Path | str, option: str = "--out") -> Path:
    """``path`` if dpmval can create it (or write into it); else a :class:`ParameterError`
    naming ``option`` and the folder."""
    _check(Path(path), option, shown=Path(path))
    return Path(path)


def check_parent_writable(path: Path | str, option: str = "--out") -> Path:
    """For an option naming a file: its folder must be writable."""
    _check(Path(path).parent, option, shown=Path(path))
    return Path(path)


def _check(folder: Path, option: str, shown: Path) -> None:
    base = folder.absolute()
    while not base.exists() and base != base.parent:  # nearest existing ancestor
        base = base.parent

    def refuse(why: str) -> ParameterError:
        return ParameterError(option, str(shown), f"a place dpmval can write to ({why})")

    if not base.is_dir():
        raise refuse(f"{base} is not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".dpmval-write-probe-", dir=base)
    except OSError as exc:
        raise refuse(f"cannot create anything in {base}: {exc.strerror or exc}") from None
    os.rmdir(probe)


def write_atomic(path: Path | str, text: str) -> None:
    """Write a small file whole or not at all: a reader (another node, the live page's
    browser, a resumed run) sees the old file or the new one, never half of one, and a
    full disk leaves the old one in place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # a temporary name of this writer's own: two writers of one file (the reducer's poll
    # thread and the final poll on SIGTERM, both refreshing live.html) would otherwise
    # share one and the second rename find it gone
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def append_csv_row(path: Path | str, header: Sequence[str], row: Sequence[str]) -> None:
    """Append one CSV row to ``path`` (``header`` first when the file is new), whole or
    not at all: a full disk mid-row truncates back, so a resumed run never reads half a
    row (the bed reducer's ``series.csv`` and ``coupling.csv``)."""
    path = Path(path)
    buf = io.StringIO()
    w = csv.writer(buf)
    if not path.is_file():
        w.writerow(header)
    w.writerow(row)
    with open(path, "a", encoding="utf-8", newline="") as fh:
        size = fh.tell()
        try:
            fh.write(buf.getvalue())
            fh.flush()
        except OSError:
            fh.truncate(size)
            raise


def appended_text(path: Path | str) -> str:
    """A file :func:`append_csv_row` writes, up to its last complete line: a row still
    being appended (a reader racing the writer) or cut by a crash has no line end yet and
    is never read as data."""
    data = Path(path).read_bytes()
    return data[:data.rfind(b"\n") + 1].decode()


def repair_appended(path: Path | str) -> str | None:
    """Cut a CSV of numbers that :func:`append_csv_row` grows back to its last whole row;
    returns what was dropped (None: the file was whole).

    A kill, a full disk or a lost node mid-append can leave a partial last row: no line
    end, too few fields, or the zeros a file system leaves where data never reached the
    disk. That tail is cut (a file without even a whole header is removed, so the next
    append writes one). Damage *before* whole rows is no cut append: a
    :class:`~dpmval.errors.HarnessError` naming the row, and nothing is changed.
    """
    path = Path(path)
    data = path.read_bytes()
    lines = data.split(b"\n")
    width = len(lines[0].split(b",")) if len(lines) > 1 else 0
    good = len(lines[0]) + 1 if len(lines) > 1 else 0  # bytes of the whole rows so far
    bad: int | None = None  # the first row that is not whole
    for i, line in enumerate(lines[1:-1], start=2):
        if _whole_row(line, width):
            if bad is not None:
                raise HarnessError(f"{path}: row {bad} is damaged and whole rows follow "
                                   "it (not a cut append); nothing was changed")
            good += len(line) + 1
        elif bad is None:
            bad = i
    if good == len(data):
        return None
    tail = data[good:]
    if good == 0:
        path.unlink()
    else:
        with open(path, "r+b") as fh:
            fh.truncate(good)
    shown = tail[:40].decode(errors="replace").replace("\x00", "\\0")
    return f"dropped {len(tail)} bytes after its last whole row ({shown!r})"


def _whole_row(line: bytes, width: int) -> bool:
    fields = line.rstrip(b"\r").split(b",")
    if len(fields) != width:
        return False
    try:
        for f in fields:
            float(f)
    except ValueError:
        return False
    return True


@contextlib.contextmanager
def removed_on_failure(tmp: Path) -> Iterator[None]:
    """Remove the temporary folder ``tmp`` if the block fails (a writer's half-written
    folder must not stay looking like a result). An :class:`OSError` that names no file
    (a failed ``write()`` on a full disk) is raised again naming ``tmp``, so the one-line
    disk-full message says where it was."""
    try:
        yield
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror, str(tmp)) from exc
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def replace_dir(new: Path, dest: Path) -> Path | None:
    """Put folder ``new`` in place of ``dest`` in one step; returns where the previous
    ``dest`` now is (for the caller to remove), or None if there was none.

    With ``dest`` present the two are swapped by ``renameat2(RENAME_EXCHANGE)`` (Linux;
    ext4, xfs, btrfs, tmpfs): a process killed at any instant leaves ``dest`` either the
    old folder or the new one, complete. Where the kernel or file system cannot exchange,
    ``dest`` is renamed aside first (``.<name>.old-<pid>``) and :func:`recover_dir` puts it
    back if the writer died between the two renames.
    """
    new, dest = Path(new), Path(dest)
    if not dest.exists():
        os.rename(new, dest)
        return None
    if _exchange(new, dest):
        return new
    old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
    os.rename(dest, old)
    os.rename(new, dest)
    return old


def recover_dir(dest: Path) -> bool:
    """Undo a :func:`replace_dir` cut between its two renames (the fallback without an
    exchange): ``dest`` missing, its previous folder renamed aside. True if recovered."""
    dest = Path(dest)
    if dest.exists():
        return False
    aside = sorted(dest.parent.glob(f".{dest.name}.old-*")) if dest.parent.is_dir() else []
    if not aside:
        return False
    os.rename(aside[-1], dest)
    return True


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 with RENAME_EXCHANGE); False where the
    C library, the kernel or the file system does not offer it."""
    func = getattr(_libc(), "renameat2", None)
    if func is None:
        return False
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                     ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if func(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:  # no C library to load (not Linux): the two-rename fallback
        return None


def write_rows(path: Path, rows: Iterable[dict[str, Any]], fields: Sequence[str]) -> None:
    """A CSV of ``rows`` in ``fields`` order, floats to 6 significant figures."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fields), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k))
                        for k in fields})


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows :func:`write_rows` wrote (strings; a reanalysis converts what it needs)."""
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))
