"""The one window rule of a bed run's statistics (Tables 4-5), decided by the data.

Every consumer - the report's Tables 4-5, the live page, ``bed_summary.csv`` and the
reference-run tables - averages a bed run over :func:`stationary_window`:

1. **Where to look.** From the run's last recorded dynamics switch on (a resumed run
   that changed dt, E or the velocity, ``settings_changes``): before it the bed was a
   different computation, so no window may start there. A run without a switch is
   searched from its first sample.
2. **The end of the transient.** MSER-5 (White 1997; :func:`mser_truncation`) on ⟨h_p⟩
   over what is searched: the truncation that minimises the marginal standard error of
   what remains. The window runs from there to the last sample. If the truncation sits at
   its bound (half of what is searched: White's limit), the minimum may lie beyond it: the
   transient is not known to be over, the window is "transient" and not decided.
3. **No drift.** A least-squares line through 10 batch means of the kept window
   (:func:`trend`): |slope / SE| > t(8 dof, 5 %) = 2.306 says the mean still moves:
   "drifting", not decided.
4. **Long enough.** A stationary window is decided once it holds
   :data:`MIN_WINDOW_S` (``bed_min_window_s`` in ``dpmval/paper/tolerances.csv``, with its
   source); shorter, its numbers are shown but every Tables 4-5 verdict is n/a.

MSER is applied once, to the searched record: re-applied to its own kept tail it would
cut again (on the reference run it does, 40 % of 2.79-4.63 s), because ⟨h_p⟩ of a
bubbling bed has memory over a bubble period and the tail's first batches are, by chance,
the most spread; the trend test is what asks the kept window whether it still moves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dpmval.metrics.bed import MIN_WINDOW_S, PROTOCOL_WINDOW_S
from dpmval.metrics.ergun import mser_truncation

N_BATCHES = 10
T_CRIT_8DOF = 2.306  # Student t, 8 degrees of freedom, two-sided 5 % (10 batches - 2)
MSER_BATCH = 5
MSER_MAX_FRACTION = 0.5  # White's limit: a truncation beyond half says "run longer"
MIN_SAMPLES = 4 * N_BATCHES  # MSER-5 needs >= 4 batches of 5; 10 batches >= 4 samples each


def batch_means(t: np.ndarray, x: np.ndarray, n_batches: int = N_BATCHES
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Means, mid times and edges (n+1 times) of ``n_batches`` equal-count batches.

    The oldest samples that do not fill a batch are left out, as in ``batch_sem``, so
    the newest data always count.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    m = len(x) // n_batches
    if m < 1:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    off = len(x) - m * n_batches
    tb = t[off:].reshape(n_batches, m)
    means = x[off:].reshape(n_batches, m).mean(axis=1)
    edges = np.append(tb[:, 0], tb[-1, -1])
    return means, tb.mean(axis=1), edges


def trend(mid: np.ndarray, means: np.ndarray) -> tuple[float, float]:
    """Slope of a least-squares line through the batch means and its t statistic."""
    n = len(means)
    if n < 3:
        return math.nan, math.nan
    xc = mid - mid.mean()
    sxx = float(np.sum(xc * xc))
    if sxx <= 0:
        return math.nan, math.nan
    slope = float(np.sum(xc * (means - means.mean())) / sxx)
    resid = means - means.mean() - slope * xc
    s2 = float(np.sum(resid * resid)) / (n - 2)
    se = math.sqrt(s2 / sxx)
    if se == 0:
        return slope, (0.0 if slope == 0 else math.copysign(math.inf, slope))
    return slope, slope / se


def trend_test(t: np.ndarray, x: np.ndarray, unit: str = ""
               ) -> tuple[float, float, str, str]:
    """(slope, t, verdict, reason) of the trend of 10 batch means of ``x(t)``: "drifting"
    when |t| > :data:`T_CRIT_8DOF`, else "stationary"."""
    means, mid, _ = batch_means(t, x)
    slope, tstat = trend(mid, means)
    per = f" {unit}/s" if unit else "/s"
    if abs(tstat) > T_CRIT_8DOF:
        return slope, tstat, "drifting", (f"the batch means trend by {slope:.3g}{per}, "
                                          f"|t| = {abs(tstat):.2f} > {T_CRIT_8DOF} "
                                          "(5 %, 8 dof)")
    return slope, tstat, "stationary", (f"no trend in the batch means (|t| = "
                                        f"{abs(tstat):.2f} ≤ {T_CRIT_8DOF})")


def mser_bound(n: int, batch: int = MSER_BATCH,
               max_fraction: float = MSER_MAX_FRACTION) -> int:
    """The largest truncation :func:`mser_truncation` can return for ``n`` samples."""
    nb = n // batch
    if nb < 4:
        return 0
    return n - nb * batch + int(nb * max_fraction) * batch


def last_switch(changes: Sequence[dict[str, Any]] | None) -> float | None:
    """The time of a run's last recorded dynamics switch (``settings_changes``), if any."""
    times = [float(c["at_s"]) for c in changes or () if c.get("changed")]
    return max(times) if times else None


# trailing windows set beside the one rule's: what the window's length and start do to a
# statistic; the last is the paper's protocol (a 5 s average of 10-20 s simulated, Sect. 4.2)
TRAILING_S = (1.0, 2.0, 3.0, PROTOCOL_WINDOW_S)


def trailing_windows(search_start: float, t_last: float,
                     lengths: Sequence[float] = TRAILING_S) -> list[tuple[float, float]]:
    """``(t_last - L, t_last)`` for every length ``L`` that fits after ``search_start``
    (a run's last switch, or 0: a window across a switch mixes two computations)."""
    return [(t_last - L, t_last) for L in lengths if t_last - L >= search_start - 1e-9]


@dataclass(frozen=True)
class StationaryWindow:
    """The window :func:`stationary_window` decided, and why."""

    search_start: float      # s: the first sample searched (after the last switch)
    switch_at: float | None  # s: the last dynamics switch, if the run has one
    start: float             # s: the window's first sample (the MSER-5 cut)
    end: float               # s: the last sample
    n: int                   # samples in the window
    mser_drop: int           # samples MSER-5 dropped of the searched record
    mser_at_bound: bool      # the cut sits at White's limit: the transient may go on
    slope: float             # unit/s, of the 10 batch means
    slope_t: float
    verdict: str             # stationary | transient | drifting | too short
    reason: str
    min_window_s: float = MIN_WINDOW_S

    @property
    def length(self) -> float:
        return self.end - self.start if self.n else 0.0

    @property
    def decided(self) -> bool:
        """Stationary and long enough for Tables 4-5's verdicts."""
        return self.verdict == "stationary" and self.length >= self.min_window_s - 1e-9

    @property
    def status(self) -> str:
        """One line a reader can act on: the window, and why its verdicts are n/a."""
        if not self.n:
            return "no sample after the last switch yet"
        span = f"window {self.start:.2f}–{self.end:.2f} s"
        if self.decided:
            return f"{span} ({self.length:.2f} s, stationary)"
        if self.verdict == "stationary":
            return f"{span}: {self.length:.2f} s < {self.min_window_s:g} s"
        return f"{span}: {self.verdict} ({self.reason})"

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "length": self.length, "decided": self.decided,
                "status": self.status}


def stationary_window(t: np.ndarray, h: np.ndarray,
                      changes: Sequence[dict[str, Any]] | None = None,
                      min_window_s: float = MIN_WINDOW_S) -> StationaryWindow:
    """The rule of the module docstring on ⟨h_p⟩(t) (``h``) of one run whose recorded
    switches are ``changes`` (``[{"at_s": ..., "changed": {...}}, ...]``)."""
    t = np.asarray(t, float)
    h = np.asarray(h, float)
    switch = last_switch(changes)
    sel = np.isfinite(h) & (t > switch + 1e-9 if switch is not None else np.isfinite(t))
    ts, hs = t[sel], h[sel]
    n = len(hs)
    nan = math.nan
    first = float(ts[0]) if n else (switch if switch is not None else nan)
    last = float(ts[-1]) if n else first
    where = (f"after the switch at {switch:g} s" if switch is not None else "in the run")
    if n < MIN_SAMPLES:
        return StationaryWindow(first, switch, first, last, n, 0, False, nan, nan,
                                "too short", f"{n} samples {where}; {MIN_SAMPLES} are "
                                f"needed for MSER-5 and {N_BATCHES} batch means",
                                min_window_s)
    drop = mser_truncation(hs, batch=MSER_BATCH, max_fraction=MSER_MAX_FRACTION)
    at_bound = drop >= mser_bound(n) > 0
    tw, hw = ts[drop:], hs[drop:]
    slope, tstat, verdict, trend_reason = trend_test(tw, hw)
    cut = f"MSER-5 cuts {tw[0] - first:.2f} s of the {last - first:.2f} s {where}"
    if at_bound:
        verdict = "transient"
        reason = (f"{cut}, its limit ({MSER_MAX_FRACTION:.0%}): the transient may not be "
                  "over")
    else:
        reason = f"{cut}; after it {trend_reason}"
    return StationaryWindow(first, switch, float(tw[0]), last, len(hw), int(drop),
                            bool(at_bound), slope, tstat, verdict, reason, min_window_s)


def projected_end(rule: StationaryWindow, stop_window_s: float, end_time: float
                  ) -> tuple[float, str]:
    """Where a run given ``stop_window_s`` (the bed's parameter) is expected to end, and
    why: where its window by the rule would hold that long if MSER-5's cut stays, never
    past ``end_time``; ``end_time`` itself, as a bound, while the window is not stationary
    (a transient's cut moves as the run grows, so no stop can be projected from it)."""
    if stop_window_s <= 0:
        return end_time, "end_time"
    if not rule.n or rule.verdict != "stationary":
        return end_time, f"end_time at most (window {rule.verdict}: no stop projected)"
    t = rule.start + stop_window_s
    if t >= end_time:
        return end_time, f"end_time (before the window from {rule.start:.2f} s holds " \
            f"{stop_window_s:g} s)"
    return t, f"window from {rule.start:.2f} s + {stop_window_s:g} s, if MSER-5's cut stays"
