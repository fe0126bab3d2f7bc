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
import platform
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
    """An installed distribution's version (``-``: not installed), without importing it."""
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
    candidates = [Path.cwd() / "matplotlibrc",  # matplotlib_fname's order; every one
                  *([Path(rc), Path(rc) / "matplotlibrc"] if rc else []),  # that exists
                  config / "matplotlibrc"]  # counts, not just the first it would take
    found = [p for p in candidates if p.is_file()]
    return found + sorted(Path(p) for p in glob.glob(str(cache / "fontlist-*.json")))


def figure_key(spec: Any, arrays: Sequence[np.ndarray], code: Iterable[Path],
               draw: Callable[..., Any] | None = None) -> str | None:
    """The key of ``draw`` drawing ``spec`` (plain data) and ``arrays`` with the modules
    ``code``. None (draw, keep nothing): ``spec`` is not plain data, an array holds
    objects (its bytes would be addresses), or matplotlib has no font list yet (the first
    drawing writes it, so the key made before would not be the next one's)."""
    text = kept.plain(spec)
    configs = _config_files()
    if (text is None or any(np.asarray(a).dtype.hasobject for a in arrays)
            or not any(p.name.startswith("fontlist-") for p in configs)):
        return None
    name = "" if draw is None else ".".join(  # a function, or an object with __call__
        getattr(draw, a, getattr(type(draw), a)) for a in ("__module__", "__qualname__"))
    h = hashlib.sha256(f"figures 1\0{sys.version}\0{platform.machine()}\0{name}\0"
                       f"{text}\0".encode())
    for dist in DRAWN_BY:
        h.update(f"{dist}={_version(dist)}\0".encode())
    for path in [*code, Path(__file__), *configs]:
        blob = path.read_bytes()
        h.update(f"{path.name}\0{len(blob)}\0".encode() + blob)
    mpl = sys.modules.get("matplotlib")
    if mpl is not None:  # imported already: the settings it draws with are the live ones
        # (read as stored: rcParams' own lookup of "backend" imports pyplot; pyplot()
        # draws on Agg whatever it says)
        h.update(repr(sorted((k, v) for k, v in dict.items(mpl.rcParams)
                             if k != "backend")).encode())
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
    key = figure_key(spec, arrays, code, draw)
    pngs = kept.restore("figures", key) if key else None
    if pngs is None:
        pngs = draw(spec, arrays)
        if key and pngs:
            kept.keep("figures", key, pngs)
    return pngs
