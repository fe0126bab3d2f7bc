"""``dpmval bench frequency``: bias and spread of the expansion-frequency estimators.

Table 4's frequency is asked of 2-5 s windows at 100 Hz, and the project's two estimators
disagreed on the same window of the reference run (spectral peak 1.19 Hz, cycle count
1.42 Hz over 1.0-4.63 s). Which, if either, is right cannot be told from the run; so each
candidate of :data:`dpmval.metrics.frequency.ESTIMATORS` is run here on synthetic signals
of known frequency that look like the run's ⟨h_p⟩(t):

* a bed oscillation of frequency f0 whose period wanders (the instantaneous frequency is
  f0 (1 + ``jitter`` ξ(t)), ξ an Ornstein-Uhlenbeck process of unit variance and one
  period's correlation time: successive cycles differ by ~``jitter``), random phase;
* red noise: an OU process of time constant ``tau_red`` smoothed by a first-order filter
  of ``tau_smooth`` (the run's ⟨h_p⟩ is smooth over a few samples), carrying the share
  1 - ``share`` of the variance;
* scaled to the run's RMS about its mean, sampled every 0.01 s.

``share``, ``tau_red`` and ``tau_smooth`` are fitted to the autocorrelation of the
reference run's ⟨h_p⟩ after its start-up (:func:`fit_model`, from the shipped
``reduced/series.csv``: nothing is typed in); ``jitter`` is not identifiable from 3-4
cycles and is set to 0.15 (the run's three cycles over 1.0-4.63 s scatter by 23 %, partly
from the noise). The known frequency is f0, the mean rate at which the oscillation's
phase advances: what a longer window converges to. The study is also run with half the
variance in the oscillation (a clearer bed), so the choice does not rest on one share.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from dpmval.metrics.bed import MIN_WINDOW_S
from dpmval.metrics.frequency import ESTIMATORS, FREQUENCY_ESTIMATOR, autocorrelation
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.state import REFERENCE_BED, reference_root

DT = 0.01                       # the bed's snapshot interval (write_interval)
FREQUENCIES_HZ = (1.4, 2.1, 2.9)  # Table 4: experiment and DPMFoam at 2.0, DPMFoam at 1.25
WINDOWS_S = (2.0, 3.0, 4.0, 5.0)
JITTER = 0.15
CLEAR_SHARE = 0.5               # the second case: half the variance in the oscillation
DRAWS = 200
FIT_FROM_S = 1.0                # the run's start-up is over by then (docs/bed.md)
FIT_MAX_LAG_S = 0.9
SEED = 20261221


@dataclass(frozen=True)
class BubblingModel:
    """The synthetic ⟨h_p⟩(t): oscillation + red noise (module docstring)."""

    rms: float          # m, about the mean
    share: float        # of the variance in the oscillation
    tau_red: float      # s
    tau_smooth: float   # s
    jitter: float = JITTER
    mean: float = 0.11  # m (irrelevant to every estimator: each removes the mean)


def ar1(n: int, tau: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary unit-variance OU process sampled every DT (AR(1))."""
    a = math.exp(-DT / tau)
    e = rng.standard_normal(n) * math.sqrt(1 - a * a)
    e[0] = rng.standard_normal()
    return np.asarray(lfilter([1.0], [1.0, -a], e), float)


def synthetic(model: BubblingModel, f0: float, window_s: float,
              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One draw: (t, ⟨h_p⟩) over ``window_s`` at 100 Hz, oscillation at ``f0`` Hz."""
    n = int(round(window_s / DT)) + 1
    burn = int(10 * max(model.tau_red, 1 / f0) / DT)  # start the filters in their state
    freq = f0 * np.clip(1 + model.jitter * ar1(n, 1 / f0, rng), 0.2, None)
    phase = 2 * np.pi * np.cumsum(freq) * DT + rng.uniform(0, 2 * np.pi)
    osc = math.sqrt(2) * np.sin(phase)
    b = math.exp(-DT / model.tau_smooth)
    red = lfilter([1 - b], [1.0, -b], ar1(n + burn, model.tau_red, rng))[burn:]
    red = red / math.sqrt(_smoothed_variance(model))
    x = math.sqrt(model.share) * osc + math.sqrt(1 - model.share) * red
    return np.arange(n) * DT, model.mean + model.rms * x


def _smoothed_variance(model: BubblingModel) -> float:
    """Variance of a unit AR(1) (coefficient a) through y_i = b y_{i-1} + (1-b) x_i."""
    a, b = math.exp(-DT / model.tau_red), math.exp(-DT / model.tau_smooth)
    return (1 - b) ** 2 * (1 + a * b) / ((1 - a * b) * (1 - b * b))


def model_autocorrelation(lag: np.ndarray, f0: float, share: float, tau_red: float,
                          tau_smooth: float, gamma: float) -> np.ndarray:
    """ρ(τ) of the model: a damped cosine beside the smoothed OU's (continuous time)."""
    red = ((tau_red * np.exp(-lag / tau_red) - tau_smooth * np.exp(-lag / tau_smooth))
           / (tau_red - tau_smooth))
    return share * np.exp(-gamma * lag) * np.cos(2 * np.pi * f0 * lag) + (1 - share) * red


def fit_model(t: np.ndarray, h: np.ndarray) -> tuple[BubblingModel, dict[str, float]]:
    """The model's shape fitted to a run's ⟨h_p⟩ autocorrelation (lags to 0.9 s)."""
    n_lags = int(FIT_MAX_LAG_S / DT) + 1
    a = autocorrelation(h, n_lags)
    lag = np.arange(n_lags) * DT

    def resid(p: np.ndarray) -> np.ndarray:
        return model_autocorrelation(lag, *p) - a

    best = None
    for f in (1.0, 1.4, 2.0, 3.0):
        r = least_squares(resid, [f, 0.5, 0.15, 0.008, 1.0],
                          bounds=([0.3, 0.0, 0.02, 0.002, 0.0], [6.0, 1.0, 3.0, 0.015, 20.0]))
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    f0, share, tau_red, tau_smooth, gamma = (float(v) for v in best.x)
    model = BubblingModel(rms=float(np.std(h)), share=share, tau_red=tau_red,
                          tau_smooth=tau_smooth)
    fit = {"f0_Hz": f0, "gamma_per_s": gamma, "acf_rms_residual": float(
        np.sqrt(np.mean(best.fun ** 2)))}
    return model, fit


def reference_model() -> tuple[BubblingModel, dict[str, Any]]:
    """:func:`fit_model` on the shipped reference run from :data:`FIT_FROM_S` on."""
    s = read_series(reference_root() / REFERENCE_BED)
    sel = s["time"] >= FIT_FROM_S - 1e-9
    t, h = s["time"][sel], s["mean_height_m"][sel]
    model, fit = fit_model(t, h)
    return model, {**fit, "window": [float(t[0]), float(t[-1])]}


def study(model: BubblingModel, *, draws: int = DRAWS, seed: int = SEED,
          frequencies: tuple[float, ...] = FREQUENCIES_HZ,
          windows: tuple[float, ...] = WINDOWS_S) -> list[dict[str, Any]]:
    """Per estimator, f0 and window: bias and spread relative to f0, over ``draws``
    synthetic signals (the same draws for every estimator)."""
    rows = []
    rng = np.random.default_rng(seed)
    for f0 in frequencies:
        for w in windows:
            signals = [synthetic(model, f0, w, rng) for _ in range(draws)]
            for name, est in ESTIMATORS.items():
                v = np.array([est(t, x) for t, x in signals]) / f0
                ok = np.isfinite(v)
                rel = v[ok] - 1
                n = int(ok.sum())
                rows.append({
                    "estimator": name, "share": model.share, "f0_Hz": f0, "window_s": w,
                    "draws": draws, "resolved": n / draws,
                    "bias_pct": 100 * float(rel.mean()) if n else math.nan,
                    "bias_se_pct": 100 * float(rel.std(ddof=1) / math.sqrt(n)) if n > 1
                    else math.nan,
                    "spread_pct": 100 * float(rel.std(ddof=1)) if n > 1 else math.nan,
                    "rmse_pct": 100 * float(np.sqrt(np.mean(rel ** 2))) if n else math.nan})
    return rows


def worst(rows: list[dict[str, Any]], min_window_s: float = 0.0) -> dict[str, dict[str, float]]:
    """Per estimator: the largest |bias| and spread over the rows (windows ≥ the min)."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        if r["window_s"] < min_window_s - 1e-9:
            continue
        o = out.setdefault(r["estimator"], {"max_abs_bias_pct": 0.0, "max_spread_pct": 0.0,
                                            "min_resolved": 1.0})
        o["max_abs_bias_pct"] = max(o["max_abs_bias_pct"], abs(r["bias_pct"]))
        o["max_spread_pct"] = max(o["max_spread_pct"], r["spread_pct"])
        o["min_resolved"] = min(o["min_resolved"], r["resolved"])
    return out


def table(rows: list[dict[str, Any]]) -> str:
    """The study as a plain-text table: bias ± its Monte-Carlo SE (spread), % of f0."""
    keys = sorted({(r["share"], r["f0_Hz"]) for r in rows})
    windows = sorted({r["window_s"] for r in rows})
    names = list(dict.fromkeys(r["estimator"] for r in rows))
    idx = {(r["estimator"], r["share"], r["f0_Hz"], r["window_s"]): r for r in rows}
    head = f"{'estimator':24s} {'share':>5s} {'f0':>4s} " + " ".join(
        f"{f'T = {w:g} s':>22s}" for w in windows)
    lines = [head, "-" * len(head)]
    for name in names:
        for share, f0 in keys:
            cells = []
            for w in windows:
                r = idx[(name, share, f0, w)]
                cells.append(f"{r['bias_pct']:+6.1f} ±{r['bias_se_pct']:4.1f} "
                             f"({r['spread_pct']:4.1f}){'' if r['resolved'] > 0.995 else '*'}"
                             .rjust(22))
            lines.append(f"{name:24s} {share:5.2f} {f0:4.1f} " + " ".join(cells))
    lines.append("bias ± its Monte-Carlo SE (spread), % of f0; * some draws unresolved (NaN)")
    return "\n".join(lines)


def bench_frequency(out_dir: Path, draws: int = DRAWS) -> dict[str, Any]:
    """Run the study on the model fitted to the reference run and on a clearer bed; write
    ``frequency.csv`` and print the table. Returns the summary (``frequency.json``)."""
    t0 = time.perf_counter()
    fitted, fit = reference_model()
    rows = study(fitted, draws=draws) + study(replace(fitted, share=CLEAR_SHARE), draws=draws)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "frequency.csv", "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    text = table(rows)
    print(text)
    return {"benchmark": "frequency", "model": asdict(fitted), "model_fit": fit,
            "draws": draws, "frequencies_Hz": FREQUENCIES_HZ, "windows_s": WINDOWS_S,
            "chosen": FREQUENCY_ESTIMATOR,
            "worst_all_windows": worst(rows),
            f"worst_windows_ge_{MIN_WINDOW_S:g}s": worst(rows, MIN_WINDOW_S),
            "rows": rows, "cpu_s": time.process_time(),
            "wall_s": time.perf_counter() - t0}
