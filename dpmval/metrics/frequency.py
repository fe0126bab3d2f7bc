"""Candidate estimators of a bubbling bed's expansion frequency (Table 4), pure functions.

Table 4's "dominant fluctuation frequency" of ⟨h_p⟩(t) is asked of windows of 2-5 s
sampled at 100 Hz (the project's stationary windows; the paper's is 5 s). Over such a
window a bubbling bed's ⟨h_p⟩ is a broad-band signal: an irregular bed oscillation
(periods scatter by ~20 % from cycle to cycle) on top of red noise from the bubbles that
carries most of the variance (the reference run's <h_p>: a fit of that model to its
autocorrelation puts 20-30 % of the variance in the oscillation). Two estimators the
project had disagreed on the same window (spectral peak 1.19 Hz, cycle count 1.42 Hz,
1.0-4.63 s of the reference run), so every candidate here is measured on synthetic
signals of known frequency modelled on that run (``dpmval bench frequency``,
:mod:`dpmval.bench.frequency`; the table in docs/bed.md) and the one that is unbiased
at these window lengths is :func:`expansion_frequency`, with its SE from that study.

Every estimator takes evenly spaced samples ``t`` (s), ``x`` and returns Hz (NaN when the
window cannot tell).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

# the autocorrelation fit: lags up to ACF_MAX_LAG_S (longer than the period of the
# slowest bed in the paper, 1/1.4 Hz, and at most half the window: an autocorrelation at a
# lag near the window length rests on a few products)
ACF_MAX_LAG_S = 1.0
ACF_BOUNDS_HZ = (0.3, 8.0)
# a frequency is only identifiable where the lags span this much of its period: over the
# study's 2-5 s windows (lags to 1 s) that is the 0.3 Hz bound itself; over the quick
# bed's 0.1 s (lags to 0.05 s) it is 6 Hz, above the paper's beds: NaN, not a guess
ACF_MIN_PERIODS = 0.3
# the grid the fit starts from: frequency, phase-decay rate γ (1/s), red-noise time (s)
ACF_GRID_HZ = tuple(float(f) for f in np.arange(0.4, 6.0001, 0.1))
ACF_GRID_GAMMA = (0.0, 1.0, 3.0, 8.0, 16.0)
ACF_GRID_TAU = (0.02, 0.05, 0.1, 0.2, 0.4, 1.0)


def dominant_frequency(t: np.ndarray, x: np.ndarray, pad: int = 16) -> float:
    """Frequency of the highest spectral peak of ``x(t)`` (mean removed), in Hz.

    A Hann-windowed periodogram, zero-padded ``pad`` times, with a parabolic fit through
    the peak bin: over a 5 s window the raw resolution is 0.2 Hz, too coarse for
    Table 4's 2.1 vs 2.6 Hz. Uneven samples are first interpolated onto an even grid.
    The zero bin is excluded; NaN when fewer than 4 samples, a constant signal, or no
    peak above the main lobe (the power still rising towards f = 0 at the lobe's edge:
    a trend, or a window shorter than ~2 periods - 0.5 s of a collapsing bed gave -0.29 Hz
    before this rule, a parabola through a monotone edge).
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if len(t) < 4:
        return math.nan
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return math.nan
    if np.ptp(np.diff(t)) > 1e-6 * dt:
        even = np.arange(t[0], t[-1] + dt / 2, dt)
        x = np.interp(even, t, x)
    y = x - x.mean()
    if not np.any(np.abs(y) > 1e-15 * max(1.0, float(np.abs(x).max()))):
        return math.nan
    y = y * np.hanning(len(y))
    nfft = int(2 ** math.ceil(math.log2(len(y) * pad)))
    power = np.abs(np.fft.rfft(y, nfft)) ** 2
    freqs = np.fft.rfftfreq(nfft, dt)
    # skip the main lobe around f = 0 left by the mean removal and the window
    lobe = int(math.ceil(2 * nfft / len(y)))
    if lobe >= len(power) - 1:
        return math.nan
    k = lobe + int(np.argmax(power[lobe:]))
    if power[k - 1] > power[k]:  # not a peak: the spectrum still rises below the lobe
        return math.nan
    if k < len(power) - 1:
        a, b, c = np.log(power[k - 1:k + 2] + 1e-300)
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom < 0 else 0.0
        return float((k + min(max(shift, -0.5), 0.5)) * (freqs[1] - freqs[0]))
    return float(freqs[k])




# the cycle count's hysteresis: an up-crossing of the window mean counts once the signal
# has swung from below mean − CYCLE_BAND·RMS to above mean + CYCLE_BAND·RMS, so noise
# about the mean does not split a cycle
CYCLE_BAND = 0.25



def cycle_periods(t: np.ndarray, x: np.ndarray, band: float = CYCLE_BAND) -> np.ndarray:
    """Durations of the full cycles of ``x(t)``: the times between successive up-crossings
    of its mean, with hysteresis (a Schmitt trigger): a crossing counts once ``x`` has gone
    from below mean − ``band``·RMS to above mean + ``band``·RMS, and is timed at the last
    crossing of the mean on the way (linear interpolation)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    if len(t) < 3:
        return np.zeros(0)
    y = x - x.mean()
    b = band * float(np.sqrt(np.mean(y**2)))
    ups: list[float] = []
    armed, last_zero = False, math.nan
    for i in range(1, len(y)):
        if y[i - 1] <= 0 < y[i]:
            last_zero = float(t[i - 1] + (t[i] - t[i - 1]) * -y[i - 1] / (y[i] - y[i - 1]))
        if y[i] < -b:
            armed = True
        elif armed and y[i] > b:
            ups.append(last_zero)
            armed = False
    return np.diff(np.asarray(ups))


def cycle_frequency(t: np.ndarray, x: np.ndarray) -> dict[str, float]:
    """The mean cycle frequency 1 / mean period, its SE from the spread of the periods
    (successive bubble cycles taken as independent; delta method), and the cycle count.
    NaN SE below 2 full cycles."""
    periods = cycle_periods(t, x)
    n = len(periods)
    if not n:
        return {"cycle_frequency_Hz": math.nan, "cycle_frequency_se_Hz": math.nan,
                "n_cycles": 0}
    mean = float(periods.mean())
    se = (float(np.std(periods, ddof=1) / math.sqrt(n)) / mean**2 if n >= 2 else math.nan)
    return {"cycle_frequency_Hz": 1.0 / mean, "cycle_frequency_se_Hz": se, "n_cycles": n}




def spectral_peak(t: np.ndarray, x: np.ndarray) -> float:
    """The highest peak of the Hann-windowed periodogram (:func:`dominant_frequency`)."""
    return dominant_frequency(t, x)


def cycle_count(t: np.ndarray, x: np.ndarray, band: float = 0.25) -> float:
    """1 / the mean period of the full cycles about the window mean (a Schmitt trigger at
    ±``band``·RMS, :func:`cycle_periods`); NaN below one full cycle."""
    p = cycle_periods(t, x, band=band)
    return float(1.0 / p.mean()) if len(p) else math.nan


def autocorrelation(x: np.ndarray, n_lags: int) -> np.ndarray:
    """The sample autocorrelation at lags 0..n_lags-1 (biased estimator: divided by n)."""
    y = np.asarray(x, float) - float(np.mean(x))
    n = len(y)
    c0 = float(np.dot(y, y)) / n
    if c0 <= 0:
        return np.full(n_lags, math.nan)
    nfft = int(2 ** math.ceil(math.log2(2 * n)))
    f = np.fft.rfft(y, nfft)
    ac = np.fft.irfft(f * np.conj(f), nfft)[:n_lags] / n
    return np.asarray(ac / c0, float)


def _dt(t: np.ndarray) -> float:
    return float(np.median(np.diff(np.asarray(t, float)))) if len(t) > 1 else math.nan


def acf_peak(t: np.ndarray, x: np.ndarray) -> float:
    """1 / the lag of the autocorrelation's first maximum after its first minimum
    (parabolic interpolation); NaN without one within half the window."""
    dt = _dt(t)
    if not math.isfinite(dt) or len(x) < 8:
        return math.nan
    a = autocorrelation(x, len(x) // 2)
    d = np.diff(a)
    mins = np.flatnonzero((d[:-1] < 0) & (d[1:] >= 0))
    if not len(mins):
        return math.nan
    maxs = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))
    maxs = maxs[maxs > mins[0]]
    if not len(maxs):
        return math.nan
    k = int(maxs[0]) + 1
    y0, y1, y2 = a[k - 1], a[k], a[k + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(1.0 / ((k + shift) * dt))


def acf_fit(t: np.ndarray, x: np.ndarray) -> float:
    """The frequency of a damped oscillation in a fit of the autocorrelation.

    Model: ρ(τ) = w e^{-γτ} cos 2πfτ + (1 - w) e^{-τ/τ_r}, a bed oscillation whose phase
    wanders (γ) beside red noise (τ_r), least squares over lags up to
    :data:`ACF_MAX_LAG_S` (at most half the window). The model is linear in w, so w is
    solved for on a grid of (f, γ, τ_r) (:data:`ACF_GRID_HZ`, ...) and the best grid point
    refined by a bounded least-squares fit. The red noise is modelled, so its power near
    f = 0 does not pull the estimate down as it pulls a spectral peak's. NaN when the
    autocorrelation never turns (no local minimum within the lags: a trend or a
    start-up, not an oscillation), when the lags cannot span :data:`ACF_MIN_PERIODS` of a
    period, or when the fit is pinned to a bound of :data:`ACF_BOUNDS_HZ`.
    """
    dt = _dt(t)
    if not math.isfinite(dt) or len(x) < 8:
        return math.nan
    n_lags = max(4, min(int(ACF_MAX_LAG_S / dt), len(x) // 2) + 1)
    a = autocorrelation(x, n_lags)
    if not np.all(np.isfinite(a)):
        return math.nan
    d = np.diff(a)
    if not np.any((d[:-1] < 0) & (d[1:] >= 0)):  # the correlation never turns: a trend
        return math.nan
    lag = np.arange(n_lags) * dt
    lo, hi = max(ACF_BOUNDS_HZ[0], ACF_MIN_PERIODS / lag[-1]), ACF_BOUNDS_HZ[1]
    grid_hz = np.asarray([f for f in ACF_GRID_HZ if lo <= f <= hi])
    if not len(grid_hz):
        return math.nan
    osc = (np.exp(-np.outer(ACF_GRID_GAMMA, lag))[:, None, :]
           * np.cos(2 * np.pi * np.outer(grid_hz, lag))[None, :, :])       # (g, f, L)
    red = np.exp(-lag[None, :] / np.asarray(ACF_GRID_TAU)[:, None])         # (r, L)
    u = osc[:, :, None, :] - red[None, None, :, :]                          # (g, f, r, L)
    b = a[None, None, None, :] - red[None, None, :, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.clip(np.sum(u * b, axis=-1) / np.sum(u * u, axis=-1), 0.0, 1.0)
    cost = np.sum((b - w[..., None] * u) ** 2, axis=-1)
    gi, fi, ri = np.unravel_index(int(np.nanargmin(cost)), cost.shape)
    p0 = [grid_hz[fi], ACF_GRID_GAMMA[gi], ACF_GRID_TAU[ri], float(w[gi, fi, ri])]

    def parts(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        f, g, tr, _ = p
        damp = np.exp(-g * lag)
        arg = 2 * np.pi * f * lag
        return damp, np.cos(arg), np.sin(arg), np.exp(-lag / tr)

    def resid(p: np.ndarray) -> np.ndarray:
        damp, cos, _, red = parts(p)
        return p[3] * damp * cos + (1 - p[3]) * red - a

    def jac(p: np.ndarray) -> np.ndarray:
        damp, cos, sin, red = parts(p)
        f, g, tr, ww = p
        return np.column_stack([-ww * damp * sin * 2 * np.pi * lag,
                                -ww * lag * damp * cos,
                                (1 - ww) * red * lag / tr ** 2,
                                damp * cos - red])

    lower = [lo, 0.0, ACF_GRID_TAU[0], 0.0]
    upper = [hi, ACF_GRID_GAMMA[-1], ACF_GRID_TAU[-1], 1.0]
    p0 = list(np.clip(p0, lower, upper))
    from scipy.optimize import least_squares  # scipy (~0.3 s): only a fit needs it

    r = least_squares(resid, p0, jac=jac, bounds=(lower, upper))
    if r.x[3] < 1e-3:  # no oscillation in the fit
        return math.nan
    f = float(r.x[0])
    if f <= lo * (1 + 1e-3) or f >= hi * (1 - 1e-3):  # pinned to a bound: not resolved
        return math.nan
    return f


#: name -> estimator, in the order the study's table lists them
ESTIMATORS: dict[str, Callable[[np.ndarray, np.ndarray], float]] = {
    "spectral peak": spectral_peak,
    "cycle count (±RMS/4)": cycle_count,
    "cycle count (±RMS/2)": lambda t, x: cycle_count(t, x, band=0.5),
    "autocorrelation peak": acf_peak,
    "autocorrelation fit": acf_fit,
}

#: the estimator Table 4's frequency uses: the study's verdict (docs/bed.md, "The
#: expansion frequency"). At the reference run's own frequency (1.4 Hz) and noise it is the
#: one candidate unbiased at 2-4 s (-1 to -5 % ± 2-3 %; the spectral peak +16 to -7 %
#: with unresolved draws, the cycle count +62 to +87 %), on a clearer bed it is within
#: 4 % at every frequency and window, and its worst bias over all cases is the smallest
#: (-31 %, the spectral peak's -42 %)
FREQUENCY_ESTIMATOR = "autocorrelation fit"
# Its standard error, from the same study: the root-mean-square error about the known
# frequency (spread and bias together), in % of the frequency, the largest over f0 = 1.4,
# 2.1 and 2.9 Hz on signals modelled on the reference run, per window length (s; 200
# draws each, `dpmval bench frequency`). Linear in between; beyond 5 s the 5 s value
# shrinks as 1/sqrt(T) (independent stretches of bubbling); below 2 s the study says
# nothing: NaN.
FREQUENCY_RMSE_PCT = ((2.0, 45.5), (3.0, 46.0), (4.0, 41.8), (5.0, 40.3))


def frequency_se(f: float, window_s: float) -> float:
    """The chosen estimator's SE for an estimate ``f`` over a window of ``window_s``."""
    if not math.isfinite(f) or not math.isfinite(window_s):
        return math.nan
    ts = [w for w, _ in FREQUENCY_RMSE_PCT]
    rs = [r for _, r in FREQUENCY_RMSE_PCT]
    if window_s < ts[0] - 1e-9:
        return math.nan
    if window_s > ts[-1]:
        rel = rs[-1] * math.sqrt(ts[-1] / window_s)
    else:
        rel = float(np.interp(window_s, ts, rs))
    return abs(f) * rel / 100.0


def expansion_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """Table 4's expansion frequency of ⟨h_p⟩(t): :data:`FREQUENCY_ESTIMATOR`."""
    return ESTIMATORS[FREQUENCY_ESTIMATOR](t, x)
