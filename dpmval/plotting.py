"""matplotlib's pyplot on the file-only Agg backend, imported when a figure is drawn.

Every figure is a PNG written by a run or a report, never a window; and most commands
(a cache hit, a node's case, ``--help``) draw nothing, so pyplot (~0.5 s to import) is
imported by the first figure, not at start-up. The one function-level import for it.
"""

from __future__ import annotations

import threading
from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend selected."""
    import matplotlib  # optional and heavy: only code that draws calls this

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional and heavy (the same)

    return plt


def preload() -> threading.Thread:
    """Start importing pyplot in a background thread, for a caller that will draw once
    its solver runs are over (the collision suite): the import (~0.7 CPU s on a loaded
    2-core machine) then overlaps the runs instead of following them. Not a daemon: an
    interpreter never exits in the middle of an import."""
    thread = threading.Thread(target=pyplot, name="dpmval-preload-pyplot")
    thread.start()
    return thread
