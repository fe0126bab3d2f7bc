"""Running statistics of a bed trace over the run's window: mean ± SE, batch means, trend.

The window itself is not decided here: it is the one rule of every consumer,
:func:`dpmval.metrics.stationarity.stationary_window` (after the last recorded switch,
from where MSER-5 on ⟨h_p⟩ puts the end of the transient, no trend; decided once it holds
``bed_min_window_s``). This module gives each trace of the live page its statistics over
that window.

Why batch means. Snapshots of <h_p> (every 0.01 s in the paper's set-up) are strongly
autocorrelated: a bubble cycle takes 0.4-0.7 s (Table 4: 1.4-2.6 Hz), so consecutive
samples are not independent and a trend test or an SE on the raw samples would call pure
bubbling "significant". The SE is the report's (:func:`dpmval.metrics.bed.mean_se`:
batches of 0.5 s, about one bubble cycle, so their means are close to independent); the
trend is tested on ``N_BATCHES`` = 10 equal batches of the window (over the paper's 5 s
window, 0.5 s each). A
least-squares line through them against their mid times; its slope over its standard
error is Student-t with 8 degrees of freedom when there is no trend: |t| > 2.306
(two-sided 5 %) says the trace drifts over the window. A window with fewer than
``MIN_SAMPLES`` samples is "too short to tell". Measured on synthetic bubbling (5 s at
0.01 s: a 2 Hz sine of amplitude 5 mm on 100 mm plus AR(1) noise of 4 mm with a 0.1 s
correlation time; 300 draws each): stationary windows pass the trend test in 89 % of draws
(batch means of 0.5 s are not fully independent); a 10 % rise over the window is flagged
in 93 % (the tests check these rates on fewer draws).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from dpmval.metrics.bed import BATCH_S, mean_se
from dpmval.metrics.stationarity import (
    MIN_SAMPLES,
    N_BATCHES,
    T_CRIT_8DOF,
    batch_means,
    trend,
    trend_test,
)

__all__ = ["WindowStats", "window_stats", "batch_means", "trend", "N_BATCHES",
           "MIN_SAMPLES", "T_CRIT_8DOF"]


@dataclass(frozen=True)
class WindowStats:
    """One trace over the averaging window."""

    name: str
    unit: str
    start: float
    end: float
    n: int
    mean: float
    sem: float
    std: float
    slope: float                   # trend of the batch means, unit per second
    slope_t: float                 # slope / its standard error (8 dof)
    verdict: str                   # stationary | drifting | too short
    reason: str
    batch_means: list[float] = field(default_factory=list)
    batch_edges: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def window_stats(name: str, unit: str, t: np.ndarray, x: np.ndarray, start: float,
                 end: float) -> WindowStats:
    """Mean ± batch-means SE, trend and its verdict over [start, end]."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    sel = (t >= start - 1e-12) & (t <= end + 1e-12) & np.isfinite(x)
    tw, xw = t[sel], x[sel]
    n = len(xw)
    nan = math.nan
    if n == 0:
        return WindowStats(name, unit, start, end, 0, nan, nan, nan, nan, nan,
                           "too short", "no sample in the window yet")
    mean = float(xw.mean())
    std = float(xw.std(ddof=1)) if n > 1 else 0.0
    if n < MIN_SAMPLES:
        return WindowStats(name, unit, start, end, n, mean, nan, std, nan, nan,
                           "too short",
                           f"{n} samples in the window; {MIN_SAMPLES} are needed for "
                           f"{N_BATCHES} batch means")
    sem = mean_se(tw, xw, float(tw[0]), float(tw[-1]), BATCH_S)["se"]
    means, _, edges = batch_means(tw, xw)
    slope, tstat, verdict, reason = trend_test(tw, xw, unit)
    return WindowStats(name, unit, start, end, n, mean, sem, std, slope, tstat, verdict,
                       reason, [float(v) for v in means], [float(v) for v in edges])
