"""The inlet/outlet pressure function objects, read incrementally.

:func:`dpmval.scenes.bed.reduce.read_pressure` parses every row each call (1.3 CPU s for
the 300 000 steps of a 6 s run); a page refreshed every few minutes during a 10^6-step
run would spend that again and again. :class:`PressureTail` keeps what it has parsed and
reads only the bytes appended since (a file that shrank or was replaced is read again),
then stitches restarts exactly as ``read_pressure`` does (a restart rewrites everything
from its start time; bottom and top matched on times rounded to 1e-9 s).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dpmval.scenes.bed.reduce import numeric_name, pair_probes, stitch_restarts

PROBES = (("pressureDrop", "p_bottom"), ("pressureTop", "p_top"))


@dataclass
class _FileTail:
    offset: int = 0
    inode: int = -1
    t: list[np.ndarray] = field(default_factory=list)
    p: list[np.ndarray] = field(default_factory=list)


def _parse(chunk: bytes) -> np.ndarray:
    """Rows ``time value`` of a ``surfaceFieldValue.dat`` chunk (comments skipped)."""
    if not chunk.strip():
        return np.zeros((0, 2))
    try:
        arr = np.loadtxt(io.BytesIO(chunk), comments="#", ndmin=2, usecols=(0, 1))
    except ValueError:  # a torn or odd line: parse line by line, keep what is numeric
        rows = []
        for line in chunk.decode(errors="replace").splitlines():
            words = line.split()
            if len(words) >= 2 and not line.startswith("#"):
                try:
                    rows.append((float(words[0]), float(words[1])))
                except ValueError:
                    continue
        arr = np.array(rows, float).reshape(-1, 2)
    return arr


class PressureTail:
    """``read_pressure``'s result, parsing only what was appended since the last call."""

    def __init__(self, case: Path | str):
        self.case = Path(case)
        self._files: dict[Path, _FileTail] = {}
        self._last: tuple[tuple, dict[str, np.ndarray]] | None = None
        self.mtime = math.nan  # newest file time of the probes: the solver's last step
        self.start = math.inf  # start time of the newest probe file: the solver's restart

    def _read(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        st = path.stat()
        tail = self._files.get(path)
        if tail is None or st.st_size < tail.offset or st.st_ino != tail.inode:
            tail = self._files[path] = _FileTail(inode=st.st_ino)
        if st.st_size > tail.offset:
            with open(path, "rb") as fh:
                fh.seek(tail.offset)
                data = fh.read(st.st_size - tail.offset)
            end = data.rfind(b"\n") + 1  # a line still being written waits for the next call
            if end:
                arr = _parse(data[:end])
                tail.t.append(arr[:, 0])
                tail.p.append(arr[:, 1])
                tail.offset += end
        if not tail.t:
            return np.zeros(0), np.zeros(0)
        if len(tail.t) > 1:
            tail.t, tail.p = [np.concatenate(tail.t)], [np.concatenate(tail.p)]
        return tail.t[0], tail.p[0]

    def read(self) -> dict[str, np.ndarray]:
        """``{"time", "p_bottom", "p_top"}`` (kinematic p) or ``{}`` when not written yet."""
        listing = []
        for name, key in PROBES:
            root = self.case / "postProcessing" / name
            files = []
            if root.is_dir():
                for folder in root.iterdir():
                    if folder.is_dir() and numeric_name(folder.name):
                        for f in folder.glob("*.dat"):
                            st = f.stat()
                            files.append((float(folder.name), st.st_mtime, f, st.st_size))
            listing.append((key, tuple(sorted(files, key=lambda x: (x[0], x[1])))))
        self.mtime = max((m for _, files in listing for _, m, _, _ in files), default=math.nan)
        self.start = max((t0 for _, files in listing for t0, _, _, _ in files),
                         default=math.inf)
        signature = tuple((key, tuple((str(f), size) for _, _, f, size in files))
                          for key, files in listing)
        if self._last is not None and self._last[0] == signature:
            return self._last[1]  # nothing was appended since the last call
        out = self._stitch(listing)
        self._last = (signature, out)
        return out

    def _stitch(self, listing: list) -> dict[str, np.ndarray]:
        cols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for key, files in listing:
            stitched = stitch_restarts([self._read(path) for _, _, path, _ in files])
            if stitched is not None:
                cols[key] = stitched
        return pair_probes(cols)

