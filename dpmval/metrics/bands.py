"""Noise bands from realisations: where the next realisation of a baseline value may fall.

A baseline value (:mod:`dpmval.baseline`) is one realisation of what DPMFoam v1912 gives:
of round-off for a deterministic run (a collision, the oblique impacts), of chaos for the
bubbling bed, whose trajectory another machine's libm, another rank count or another heap
layout changes from the first steps (docs/bed.md). The *range* of n realisations is left
by the next one with probability 2/(n + 1) (for independent continuous values the next is
the smallest or the largest of the n + 1 with that probability): 67 % at n = 2, 50 % at
n = 3. Measured: the first fresh machine's ``make validate`` left the quick bed's range in
3 of its values, and failed its gate with the paper's verdicts unchanged.

The band is therefore the two-sided *prediction interval* for one more realisation, for
independent normal values (Hahn & Meeker, *Statistical Intervals*, 1991):

    mean ± t(n − 1, (1 + level)/2) · s · √(1 + 1/n),     level = 0.99,

joined with the range (never narrower than what was measured). Its false-alarm rate is
1 − level per row whatever n is; its width is what n realisations can honestly bound
(t = 63.7 at n = 2, 9.92 at 3, 4.60 at 5, 3.25 at 10), and it shrinks as members are added.
Values that all agree (a count, an exact quantity) keep the zero-width band.

Pure functions; :mod:`dpmval.report.baseline_update` is their one user.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from scipy.special import stdtrit

LEVEL = 0.99  # the prediction interval's level: a 1 % false alarm per row on a fresh machine


def prediction_band(samples: Sequence[float], level: float = LEVEL) -> tuple[float, float]:
    """``(low, high)``: the range of ``samples`` joined with the ``level`` prediction interval
    for one more (module docstring); the range itself for fewer than two or equal values.

    ``ValueError`` for no samples or a non-finite one (a band of nothing is a guess)."""
    vals = [float(v) for v in samples]
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"prediction_band: finite samples needed, got {vals!r}")
    low, high = min(vals), max(vals)
    n = len(vals)
    if n < 2 or low == high:
        return low, high
    mean = math.fsum(vals) / n
    s = math.sqrt(math.fsum((v - mean) ** 2 for v in vals) / (n - 1))
    half = float(stdtrit(n - 1, 0.5 + level / 2)) * s * math.sqrt(1.0 + 1.0 / n)
    return min(low, mean - half), max(high, mean + half)


def band_rule(n: int, level: float = LEVEL) -> str:
    """How a band of ``n`` realisations was made, for a baseline row's ``band_source``."""
    if n < 2:
        return "one realisation"
    return (f"{level * 100:g} % prediction interval for one more realisation from {n} "
            "realisations (mean ± t·s·√(1 + 1/n), with their range)")
