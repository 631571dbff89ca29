"""analysis.scores.per_seed and analysis.scores.stats against numbers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis.scores.per_seed import (
    area_score,
    best_window_score,
    early_reports_score,
    early_score,
    final_performance,
    final_score,
    final_window,
    late_reports_score,
    late_score,
    score,
    seed_scores,
)
from analysis.scores.stats import one_sample_p, spearman, welch_greater
from tune_configs.figures import CONDITION_KEYS

STEPS = np.array([200, 400, 600, 800, 1000])
RISING = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
FALLING = np.array([1.0, 8.0, 16.0, 4.0, 2.0])


def test_five_report_curve():
    # final (10 %): step > 1000 - 100 -> the last report only
    assert final_score(STEPS, RISING) == 16.0
    # final (50 %): step > 500 -> 600, 800, 1000
    assert final_score(STEPS, RISING, last_frac=0.5) == pytest.approx((4 + 8 + 16) / 3)
    assert area_score(RISING) == pytest.approx(31 / 5)
    # early / late (25 % of the span 200..1000 = 200 steps): <= 400 and >= 800
    assert early_score(STEPS, RISING) == pytest.approx((1 + 2) / 2)
    assert late_score(STEPS, RISING) == pytest.approx((8 + 16) / 2)
    # by reports (30 % of 5 reports -> ceil(1.5) = 2 reports)
    assert early_reports_score(RISING) == pytest.approx(1.5)
    assert late_reports_score(RISING) == pytest.approx(12.0)
    # best window as long as the final window (40 %: step > 600 -> 800, 1000: 2 reports):
    # pairs (1, 8), (8, 16), (16, 4), (4, 2) -> (8 + 16) / 2
    assert best_window_score(STEPS, FALLING, last_frac=0.4) == pytest.approx(12.0)
    assert score(STEPS, FALLING, "final") == 2.0
    with pytest.raises(ValueError, match="unknown score kind"):
        score(STEPS, FALLING, "median")


def test_a_high_last_report_alone_is_not_a_best_window():
    """15 reports every 1000 steps, 50 each but the last, 500: the final window (step > 13,500)
    is 14,000 and 15,000, (50 + 500) / 2 = 275, and no run of two reports is higher, so the
    drop from the best window is 0 (a window starting at 15,000 would hold the 500 alone)."""
    steps = np.arange(1000, 15001, 1000)
    values = np.full(15, 50.0)
    values[-1] = 500.0
    assert final_score(steps, values) == pytest.approx(275.0)
    assert best_window_score(steps, values) == pytest.approx(275.0)
    # and at 20,000 steps (final: 19,000 and 20,000) a three-report stretch is not a candidate
    steps = np.arange(1000, 20001, 1000)
    values = np.where(np.isin(steps, [5000, 6000, 7000]), [100.0], [10.0])
    values[5] = 40.0  # step 6000: the best pair is (100, 40) or (40, 100), mean 70
    assert best_window_score(steps, values) == pytest.approx(70.0)


def test_early_late_by_span_and_by_reports_differ_on_uneven_reports():
    steps = np.array([100, 200, 300, 900, 1000])
    # span 900, 25 % = 225: early = steps <= 325 (three reports); by reports: the first two
    assert early_score(steps, RISING) == pytest.approx((1 + 2 + 4) / 3)
    assert early_reports_score(RISING) == pytest.approx((1 + 2) / 2)
    assert late_score(steps, RISING) == late_reports_score(RISING) == pytest.approx(12.0)


def test_nan_values_are_ignored_and_an_empty_window_is_nan():
    values = np.array([1.0, math.nan, 4.0, 8.0, math.nan])
    assert area_score(values) == pytest.approx(13 / 3)
    assert math.isnan(final_score(STEPS, values))  # the window (step 1000) has no value
    assert early_score(STEPS, values) == 1.0
    assert math.isnan(area_score(np.full(3, math.nan)))
    assert math.isnan(early_reports_score(np.array([math.nan, math.nan, 1.0])))


def test_final_window_is_exact_at_fractions_that_round():
    steps = np.arange(1, 91)
    # last 30 % of 90 steps: step > 63, so 64 ... 90 = 27 reports; (1 - 0.3) * 90 is
    # 62.99999999999999, which would take step 63 in as well
    assert (1 - 0.3) * 90 < 63
    assert final_window(steps, 0.3).sum() == 27
    assert final_window(np.array([5]), 0.1).tolist() == [True]  # always the last report


def _frame() -> pd.DataFrame:
    rows = []
    for trial, values in (("b", RISING), ("a", [1.0, 2.0, 4.0, 8.0, math.nan])):
        for step, value in zip(STEPS, values, strict=True):
            rows.append({"experiment": "e", "trial_id": trial, "seed": 0, "step": int(step),
                         "m": value})
    frame = pd.DataFrame(rows)
    for key in CONDITION_KEYS:
        frame[key] = 0
    return frame


def test_seed_scores_use_the_measured_reports_and_final_performance_every_report():
    frame = _frame()
    # trial "a" has no value at step 1000: seed_scores windows its measured steps (last 800,
    # window > 720 -> 8); final_performance windows every step (1000 -> no value -> NaN)
    assert seed_scores(frame, "m").tolist() == [8.0, 16.0]  # trial_id order: a, b
    assert seed_scores(frame, "m", "area").tolist() == pytest.approx([15 / 4, 31 / 5])
    assert seed_scores(frame, "absent").size == 0
    finals = final_performance(frame, "m").set_index("trial_id")
    assert finals.loc["b", "final"] == 16.0 and math.isnan(finals.loc["a", "final"])
    assert finals.loc["b", "reports"] == 1 and finals.loc["b", "last_step"] == 1000


def test_tests_against_hand_computed_statistics():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 1.0])
    # means 2 and 1/3, variances 1 and 1/3: t = (5/3) / sqrt(1/3 + 1/9) = 2.5; Welch df 3.2
    t, p = welch_greater(a, b)
    assert t == pytest.approx(2.5)
    assert p == pytest.approx(sps.t.sf(2.5, 3.2))
    # mean 2, sd 1, n 3: t = 2 * sqrt(3), df 2
    assert one_sample_p(a, "greater") == pytest.approx(sps.t.sf(2 * math.sqrt(3), 2))
    assert one_sample_p(-a, "less") == pytest.approx(sps.t.sf(2 * math.sqrt(3), 2))
    assert math.isnan(one_sample_p(np.array([0.0, 0.0]), "greater"))  # 0 / 0
    rho, p = spearman([0.0, 1.0, 2.0, 3.0], [4.0, 3.0, 2.0, 1.0], "less")
    assert rho == pytest.approx(-1.0) and p < 0.05
    assert math.isnan(welch_greater(np.array([1.0, 1.0]), np.array([1.0, 1.0]))[1])
