"""Running statistics of a bed trace: window mean ± SE, batch means, a stationarity verdict.

Why these tests. Snapshots of <h_p> (every 0.01 s in the paper's set-up) are strongly
autocorrelated: a bubble cycle takes 0.4-0.7 s (Table 4: 1.4-2.6 Hz), so consecutive
samples are not independent and a trend test or an SE on the raw samples would call pure
bubbling "significant". The batch-means method (as :func:`dpmval.metrics.ergun.batch_sem`)
cuts the window into ``N_BATCHES`` = 10 equal batches; over the paper's 5 s window a batch
is 0.5 s, about one bubble cycle, so the batch means are close to independent. Two
questions are then asked of the window:

1. Does it start with a transient? MSER-5 (White 1997, the same rule the Ergun sweep
   uses: :func:`dpmval.metrics.ergun.mser_truncation`) picks the number of leading samples
   whose removal minimises the marginal standard error of the rest. Stationary noise gives
   a small truncation; a start-up (the bed lifting off, a packed bed expanding) gives a
   large one. If MSER-5 would drop more than ``TRANSIENT_FRACTION`` (10 %) of the
   window, the window holds a transient: start averaging later (``average_start``) or
   run longer. 10 % is the 95th percentile of MSER-5's truncation on stationary
   synthetic bubbling (below), so it flags ~5 % of stationary windows by chance.
2. Does it drift? A least-squares line through the 10 batch means against their mid
   times; its slope over its standard error is Student-t with 8 degrees of freedom when
   there is no trend. |t| > 2.306 (two-sided 5 %) says the window drifts.

A window passing both is "stationary"; one with fewer than ``MIN_SAMPLES`` samples is
"too short to tell". Measured on synthetic bubbling (5 s at 0.01 s: a 2 Hz sine of
amplitude 5 mm on 100 mm plus AR(1) noise of 4 mm with a 0.1 s correlation time; 300
draws each): stationary windows are called "stationary" in 87 % of draws (7 % drifting:
batch means of 0.5 s are not fully independent; 6 % transient); a 10 % rise over the
window is flagged in 94 %; an exponential start-up of 30 mm with a 0.42 s time constant
in 86 % (the tests check these rates on fewer draws).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from dpmval.metrics.ergun import batch_sem, mser_truncation

N_BATCHES = 10
T_CRIT_8DOF = 2.306  # Student t, 8 degrees of freedom, two-sided 5 % (10 batches - 2)
TRANSIENT_FRACTION = 0.10
MIN_SAMPLES = 4 * N_BATCHES  # MSER-5 needs >= 4 batches of 5; 10 batches >= 4 samples each
MSER_BATCH = 5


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
    mser_drop: int                 # leading samples MSER-5 would drop
    mser_start: float              # the time of the first sample it keeps
    slope: float                   # trend of the batch means, unit per second
    slope_t: float                 # slope / its standard error (8 dof)
    verdict: str                   # stationary | transient | drifting | too short
    reason: str
    batch_means: list[float] = field(default_factory=list)
    batch_edges: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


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


def window_stats(name: str, unit: str, t: np.ndarray, x: np.ndarray, start: float,
                 end: float) -> WindowStats:
    """Mean ± batch-means SE, MSER-5 truncation, trend and the verdict over [start, end]."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    sel = (t >= start - 1e-12) & (t <= end + 1e-12) & np.isfinite(x)
    tw, xw = t[sel], x[sel]
    n = len(xw)
    nan = math.nan
    if n == 0:
        return WindowStats(name, unit, start, end, 0, nan, nan, nan, 0, nan, nan, nan,
                           "too short", "no sample in the window yet")
    mean = float(xw.mean())
    std = float(xw.std(ddof=1)) if n > 1 else 0.0
    if n < MIN_SAMPLES:
        return WindowStats(name, unit, start, end, n, mean, nan, std, 0, float(tw[0]), nan,
                           nan, "too short",
                           f"{n} samples in the window; {MIN_SAMPLES} are needed for "
                           f"{N_BATCHES} batch means")
    sem = batch_sem(xw, N_BATCHES)
    drop = mser_truncation(xw, batch=MSER_BATCH, max_fraction=0.5)
    means, mid, edges = batch_means(tw, xw)
    slope, tstat = trend(mid, means)
    span = float(tw[-1] - tw[0])
    if drop > TRANSIENT_FRACTION * n:
        verdict = "transient"
        reason = (f"MSER-5 drops the first {tw[drop] - tw[0]:.3g} s of {span:.3g} s "
                  f"({drop / n:.0%} > {TRANSIENT_FRACTION:.0%}): the window starts "
                  "with a transient")
    elif abs(tstat) > T_CRIT_8DOF:
        verdict = "drifting"
        reason = (f"the batch means trend by {slope:.3g} {unit}/s, |t| = {abs(tstat):.2f} "
                  f"> {T_CRIT_8DOF} (5 %, 8 dof)")
    else:
        verdict = "stationary"
        reason = (f"no trend in the batch means (|t| = {abs(tstat):.2f} <= {T_CRIT_8DOF}); "
                  f"MSER-5 drops {drop / n:.0%} of the window")
    return WindowStats(name, unit, start, end, n, mean, sem, std, int(drop),
                       float(tw[drop]), slope, tstat, verdict, reason,
                       [float(v) for v in means], [float(v) for v in edges])
