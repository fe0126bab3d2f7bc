"""The ``dpmval watch`` loop: refresh the page or print the table until the case ends."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TextIO

from dpmval.errors import ParameterError
from dpmval.live.page import LivePage
from dpmval.live.state import load_params, resolve_case
from dpmval.live.svg import fmt
from dpmval.live.terminal import CLEAR, table

TERMINAL_INTERVAL_S = 10.0


def watch(case: Path | str, *, out: Path | str | None = None, terminal: bool = False,
          once: bool = False, interval: float | None = None, stream: TextIO | None = None,
          max_refreshes: int | None = None) -> int:
    """Write ``live.html`` (or print the table) once, or every ``interval`` seconds.

    The page is written once unless ``interval`` is given; the table updates every
    ``interval`` (10 s) unless ``once``. A loop ends when the case has finished, after
    ``max_refreshes``, or on Ctrl-C (a normal way to stop watching: exit 0).
    """
    stream = stream or sys.stdout
    if interval is not None and not interval > 0:
        raise ParameterError("--interval", interval, "a number of seconds > 0")
    case = resolve_case(case)
    page = LivePage(case, load_params(case), out)
    loop = not once and (terminal or interval is not None)
    wait = interval if interval is not None else TERMINAL_INTERVAL_S
    in_place = loop and stream.isatty()
    done = 0
    try:
        while True:
            if terminal:
                st = page.state()
                stream.write((CLEAR if in_place else "") + table(st) + "\n\n")
            else:
                try:
                    st = page.write()
                except OSError as exc:
                    raise ParameterError("--out", str(page.out),
                                         f"a writable file ({exc.strerror})") from None
                d = st.data
                stream.write(f"{page.out}: {d['status']}, t = {fmt(d['simulated_s'])} of "
                             f"{fmt(d['end_time_s'])} s, {d['n_snapshots']} snapshots\n")
            stream.flush()
            done += 1
            if (not loop or st.data["status"] == "finished"
                    or (max_refreshes is not None and done >= max_refreshes)):
                return 0
            time.sleep(wait)
    except KeyboardInterrupt:
        return 0
