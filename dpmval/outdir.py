"""Output folders: refuse one dpmval cannot write to before anything is rendered or run.

A folder the user names (``--out``, ``--results``, ``--reports``) that cannot be written is
bad input (exit 2, one line naming it), not a traceback after minutes of solver time. The
check writes nothing that stays: it creates and removes an empty probe folder in the
nearest existing ancestor, so even a folder that does not exist yet is checked where it
would be created.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
import threading
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from dpmval.errors import ParameterError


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
        tmp.write_text(text)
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
    with open(path, "a", newline="") as fh:
        size = fh.tell()
        try:
            fh.write(buf.getvalue())
            fh.flush()
        except OSError:
            fh.truncate(size)
            raise


def write_rows(path: Path, rows: Iterable[dict[str, Any]], fields: Sequence[str]) -> None:
    """A CSV of ``rows`` in ``fields`` order, floats to 6 significant figures."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fields), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k))
                        for k in fields})


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows :func:`write_rows` wrote (strings; a reanalysis converts what it needs)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
