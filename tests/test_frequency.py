"""The expansion-frequency estimator the study chose (metrics.frequency), checked on
synthetic signals of known frequency (bench.frequency's generator), and the study's own
plumbing on a few draws (the full study: ``dpmval bench frequency``, docs/bed.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dpmval.bench import frequency as bf
from dpmval.metrics import bed as bm
from dpmval.metrics import frequency as fr


def test_chosen_estimator_on_clean_oscillations():
    rng = np.random.default_rng(1)
    t = np.arange(301) * 0.01  # 3 s at 100 Hz
    for f0 in (1.4, 2.1, 2.9):
        x = 0.11 + 0.01 * np.sin(2 * np.pi * f0 * t + 0.7) + 1e-4 * rng.normal(size=len(t))
        assert fr.expansion_frequency(t, x) == pytest.approx(f0, rel=0.02), f0
    assert fr.FREQUENCY_ESTIMATOR in fr.ESTIMATORS
    assert bm.height_statistics(t, x, 0.0)["expansion_frequency_Hz"] == \
        fr.expansion_frequency(t, x)


def test_chosen_estimator_says_nan_where_nothing_oscillates():
    """A collapsing bed (0.5 s), a ramp, the quick bed's 0.1 s: no frequency, not a guess."""
    t = np.arange(0.5, 1.0 + 1e-9, 0.01)
    assert math.isnan(fr.expansion_frequency(t, 0.16 - 0.08 * (t - 0.5)
                                             + 0.01 * (t - 0.5) ** 2))
    t = np.arange(21) * 0.005
    assert math.isnan(fr.expansion_frequency(t, 0.07 + 0.1 * t))
    assert math.isnan(fr.expansion_frequency(t, 0.1 + 0.01 * np.sin(2 * np.pi * 3 * t)))
    assert math.isnan(fr.expansion_frequency(t[:5], t[:5]))


def _draws(model, f0, window_s, n, seed):
    rng = np.random.default_rng(seed)
    est = np.array([fr.expansion_frequency(*bf.synthetic(model, f0, window_s, rng))
                    for _ in range(n)])
    rel = est / f0 - 1
    return float(rel.mean()), float(rel.std(ddof=1) / math.sqrt(n)), float(
        np.sqrt(np.mean(rel ** 2)))


def test_chosen_estimator_is_unbiased_on_bubbling_of_known_frequency():
    """On the model fitted to the reference run (at its own 1.4 Hz) and on a clearer bed
    (half the variance in the oscillation, at 2.1 Hz), 3 s windows: the bias within
    3 Monte-Carlo SE of zero (+ 3 %); the run-modelled RMS error what the SE table says."""
    model, fit = bf.reference_model()
    assert 0.1 < model.share < 0.4 and 1.0 < fit["f0_Hz"] < 2.0  # docs/bed.md: 0.19, 1.36
    bias, se, rmse = _draws(model, 1.4, 3.0, 60, 11)
    assert abs(bias) < 3 * se + 0.03, (bias, se)
    table = dict(fr.FREQUENCY_RMSE_PCT)
    assert 100 * rmse == pytest.approx(table[3.0], rel=0.35)
    bias, se, rmse = _draws(replace(model, share=bf.CLEAR_SHARE), 2.1, 3.0, 60, 12)
    assert abs(bias) < 3 * se + 0.03, (bias, se)
    assert rmse < 0.2


def test_frequency_se_from_the_study():
    assert math.isnan(fr.frequency_se(1.2, 1.84))  # below the study's 2 s
    assert fr.frequency_se(2.0, 3.0) == pytest.approx(2.0 * 0.460)
    assert fr.frequency_se(2.0, 3.5) == pytest.approx(2.0 * (0.460 + 0.418) / 2)
    assert fr.frequency_se(2.0, 20.0) == pytest.approx(2.0 * 0.403 * math.sqrt(5 / 20))
    assert math.isnan(fr.frequency_se(math.nan, 3.0))


def test_study_rows_and_table():
    model, _ = bf.reference_model()
    rows = bf.study(model, draws=4, frequencies=(2.0,), windows=(2.0,))
    assert [r["estimator"] for r in rows] == list(fr.ESTIMATORS)
    assert all(r["draws"] == 4 and 0 <= r["resolved"] <= 1 for r in rows)
    text = bf.table(rows)
    assert "autocorrelation fit" in text and "T = 2 s" in text
    worst = bf.worst(rows)
    assert set(worst) == set(fr.ESTIMATORS)
    t, x = bf.synthetic(model, 2.0, 5.0, np.random.default_rng(0))
    assert len(t) == 501 and np.std(x) == pytest.approx(model.rms, rel=0.5)
