"""matplotlib's pyplot on the file-only Agg backend, imported when a figure is drawn, and
figures kept by content hash.

Every figure is a PNG written by a run or a report, never a window; and most commands
(a cache hit, a node's case, ``--help``) draw nothing, so pyplot (~0.5 s to import) is
imported by the first figure, not at start-up. The one function-level import for it.

A figure is a pure function of the data it plots, the code that draws it and the
matplotlib it is drawn with, so :func:`kept_figures` keys the PNGs by all of those and
hands back a verified copy when none changed (:mod:`dpmval.kept`, kind ``figures``):
the collision suite rerun with ``--force`` reruns every case to the bit, and its two
Fig. 5 analogues (~1 CPU-s of drawing and ~0.8 of importing pyplot on two busy cores,
a sixth of the suite's CPU) would come out byte-identical.
"""

from __future__ import annotations

import glob
import hashlib
import importlib.metadata
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dpmval import kept

#: the distributions whose code turns plotted data into PNG bytes
DRAWN_BY = ("matplotlib", "numpy", "pillow", "kiwisolver", "contourpy", "fonttools")


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend selected."""
    import matplotlib  # optional and heavy: only code that draws calls this

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional and heavy (the same)

    return plt


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "-"


def _config_files() -> list[Path]:
    """What matplotlib reads besides its package when it is imported, found without
    importing it (once it is, :func:`figure_key` adds its live settings too): the
    matplotlibrc it would take (``$MATPLOTLIBRC``, ``./matplotlibrc``, the user's config
    folder; the package's own is covered by its version) and the font list it caches (it
    picks fonts from that list, rebuilt only when matplotlib changes)."""
    home = Path.home()
    config = Path(os.environ.get("MPLCONFIGDIR") or
                  Path(os.environ.get("XDG_CONFIG_HOME") or home / ".config") / "matplotlib")
    cache = Path(os.environ.get("MPLCONFIGDIR") or
                 Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "matplotlib")
    rc = os.environ.get("MATPLOTLIBRC")
    candidates = ([Path(rc), Path(rc) / "matplotlibrc"] if rc else []) + [
        Path.cwd() / "matplotlibrc", config / "matplotlibrc"]
    found = [p for p in candidates if p.is_file()][:1]
    return found + sorted(Path(p) for p in glob.glob(str(cache / "fontlist-*.json")))


def figure_key(spec: Any, arrays: Sequence[np.ndarray], code: Iterable[Path]) -> str | None:
    """The key of drawing ``spec`` (plain data) and ``arrays`` with the modules ``code``
    (None: ``spec`` is not plain data, so it has no key)."""
    text = kept.plain(spec)
    if text is None:
        return None
    h = hashlib.sha256(f"figures 1\0{sys.version}\0{text}\0".encode())
    for dist in DRAWN_BY:
        h.update(f"{dist}={_version(dist)}\0".encode())
    for path in [*code, Path(__file__), *_config_files()]:
        blob = path.read_bytes()
        h.update(f"{path.name}\0{len(blob)}\0".encode() + blob)
    mpl = sys.modules.get("matplotlib")
    if mpl is not None:  # imported already: the settings it draws with are the live ones
        h.update(repr(sorted(mpl.rcParams.items())).encode())
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}\0".encode() + a.tobytes())
    return h.hexdigest()


def kept_figures(spec: Any, arrays: Sequence[np.ndarray],
                 draw: Callable[[Any, Sequence[np.ndarray]], dict[str, bytes]],
                 code: Iterable[Path]) -> dict[str, bytes]:
    """``draw(spec, arrays)``'s PNGs by file name, from their kept copy when the data,
    the drawing code (the modules ``code``, this one) and matplotlib's set-up are those
    they were drawn from; drawn (and kept) otherwise. ``draw`` must read nothing else."""
    key = figure_key(spec, arrays, code)
    pngs = kept.restore("figures", key) if key else None
    if pngs is None:
        pngs = draw(spec, arrays)
        if key:
            kept.keep("figures", key, pngs)
    return pngs
