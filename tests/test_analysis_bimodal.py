"""analysis/scores/bimodal.py and analysis/claims/beside.py: IQM, P(X > Y), stratified bootstrap and the
minimum detectable difference, on arrays whose answers are computed by hand; the claims'
columns and the report's disagreement line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.claims.beside import CLAIM_COLUMNS, check_claims_beside, claim_columns, ttest_rows
from analysis.claims.checks import ClaimData, ClaimResult, TTest
from analysis.claims.paper import paper_claims
from analysis.load.results import load_results
from analysis.report.document import beside_text
from analysis.scores import bimodal
from analysis.synthetic import write_experiment_files, write_trial
from tests.test_analysis import config_of, rows_for
from tune_configs.figures import FIGURES

X = np.array([1000.0, 1000.0, 200.0, 1000.0])
Y = np.array([100.0, 1000.0, 150.0])


def test_probability_of_improvement_counts_pairs_and_half_ties() -> None:
    # Each 1000 beats 100 and 150 and ties 1000 (2.5 of 3); 200 beats 100 and 150 (2 of 3):
    # (3 * 2.5 + 2) / 12.
    assert bimodal.probability_of_improvement(X, Y) == pytest.approx(9.5 / 12)
    # rliable's definition: Mann-Whitney U of x over n m.
    u = stats.mannwhitneyu(X, Y, alternative="greater").statistic
    assert bimodal.probability_of_improvement(X, Y) == pytest.approx(u / (X.size * Y.size))
    assert bimodal.probability_of_improvement(Y, X) == pytest.approx(1 - 9.5 / 12)
    assert bimodal.probability_of_improvement([5.0, 5.0], [5.0]) == 0.5
    batch = bimodal.probability_of_improvement(np.stack([X, X[::-1]]), np.stack([Y, Y]))
    assert batch.shape == (2,) and np.allclose(batch, 9.5 / 12)


def test_iqm_interval_cuts_a_quarter_at_each_end() -> None:
    # n = 8 cuts 2 at each end: 1 2 | 3 4 6 7 | 8 100 -> 5.
    point, low, high = bimodal.iqm_interval(np.array([1.0, 2, 3, 4, 100, 6, 7, 8]))
    assert point == 5.0 and low <= 5.0 <= high
    assert bimodal.iqm_interval(np.array([3.0, 3.0, 3.0])) == (3.0, 3.0, 3.0)
    point, low, high = bimodal.iqm_interval(np.array([7.0]))
    assert point == 7.0 and math.isnan(low) and math.isnan(high)


def test_the_bootstrap_resamples_each_group_apart() -> None:
    # x = [0, 1], y = [0.5, 0.5]: resampling x alone gives P(X>Y) = 0 (x = 0, 0), 0.5 (0, 1 in
    # either order) or 1 (1, 1) with probabilities 1/4, 1/2, 1/4; y's resamples are constant.
    x, y = np.array([0.0, 1.0]), np.array([0.5, 0.5])
    assert bimodal.poi_interval(x, y, confidence=0.4)[1:] == (0.5, 0.5)  # 30 % / 70 % quantiles
    assert bimodal.poi_interval(x, y, confidence=0.6)[1:] == (0.0, 1.0)  # 20 % / 80 % quantiles
    # Every x above every y: every resample too.
    assert bimodal.poi_interval(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == (1.0, 1.0, 1.0)
    # The same seed gives the same interval.
    assert bimodal.poi_interval(X, Y, seed=3) == bimodal.poi_interval(X, Y, seed=3)
    point, low, high = bimodal.poi_interval(X, np.array([5.0]))
    assert point == 1.0 and math.isnan(low) and math.isnan(high)


def test_bootstrap_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="confidence 1.5: expected a number in"):
        bimodal.poi_interval(X, Y, confidence=1.5)
    with pytest.raises(ValueError, match="n_resamples 0"):
        bimodal.stratified_bootstrap([X], bimodal.iqm, n_resamples=0)
    with pytest.raises(ValueError, match="finite per-seed scores"):
        bimodal.poi_interval(np.array([1.0, math.nan]), Y)


def test_directions() -> None:
    assert bimodal.interval_direction(0.6, 0.9, 0.5) == "higher"
    assert bimodal.interval_direction(0.1, 0.4, 0.5) == "lower"
    assert bimodal.interval_direction(0.4, 0.9, 0.5) == "neither"
    assert bimodal.interval_direction(math.nan, math.nan, 0.5) == "neither"
    assert bimodal.p_direction(0.01, 0.99, 0.05) == "higher"
    assert bimodal.p_direction(0.97, 0.03, 0.05) == "lower"
    assert bimodal.p_direction(math.nan, math.nan, 0.05) == "neither"


def test_min_detectable_difference() -> None:
    # SD 100, 10 seeds each: se = sqrt(2 * 100^2 / 10) = 44.72, Welch df = 18.
    se = math.sqrt(2 * 100.0**2 / 10)
    assert bimodal.welch_df(100.0, 10, 100.0, 10) == pytest.approx(18.0)
    normal = bimodal.min_detectable_difference_normal(100.0, 10, 100.0, 10)
    assert normal == pytest.approx((1.644854 + 0.841621) * se, rel=1e-5)  # 111.2
    mdd = bimodal.min_detectable_difference(100.0, 10, 100.0, 10)
    # At that difference the noncentral t's power is 0.8, and it needs more than the normal.
    assert stats.nct.sf(stats.t.ppf(0.95, 18), 18, mdd / se) == pytest.approx(0.8, abs=1e-9)
    assert normal < mdd < 1.05 * normal
    # Simulated: normal seeds 10 per group, means apart by the MDD: Welch rejects ~80 %.
    rng = np.random.default_rng(0)
    a = rng.normal(mdd, 100.0, (20_000, 10))
    b = rng.normal(0.0, 100.0, (20_000, 10))
    p = stats.ttest_ind(a, b, axis=1, equal_var=False, alternative="greater").pvalue
    assert 0.77 < np.mean(p < 0.05) < 0.83
    # Unequal groups: the Welch-Satterthwaite df.
    va, vb = 300.0**2 / 5, 10.0**2 / 20
    assert bimodal.welch_df(300.0, 5, 10.0, 20) == pytest.approx(
        (va + vb) ** 2 / (va**2 / 4 + vb**2 / 19))
    # One sample (paired differences): se = sd / sqrt(n), df = n - 1.
    one = bimodal.min_detectable_difference(2.0, 4)
    assert stats.nct.sf(stats.t.ppf(0.95, 3), 3, one / 1.0) == pytest.approx(0.8, abs=1e-9)
    assert math.isnan(bimodal.min_detectable_difference(0.0, 5, 0.0, 5))  # no spread
    assert bimodal.min_detectable_difference(0.0, 5, 50.0, 5) > 0  # one constant group


def test_min_detectable_difference_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="seed counts 1, 5: a t-test needs >= 2"):
        bimodal.min_detectable_difference(10.0, 1, 10.0, 5)
    with pytest.raises(ValueError, match="alpha 0.0: expected a number in"):
        bimodal.min_detectable_difference(10.0, 5, alpha=0.0)
    with pytest.raises(ValueError, match="power 1.2"):
        bimodal.min_detectable_difference_normal(10.0, 5, power=1.2)
    with pytest.raises(ValueError, match="standard deviations -1.0"):
        bimodal.min_detectable_difference(-1.0, 5)


def _tested(a: np.ndarray, b: np.ndarray) -> TTest:
    _, p = stats.ttest_ind(a, b, equal_var=False, alternative="greater")
    _, p_reverse = stats.ttest_ind(b, a, equal_var=False, alternative="greater")
    return TTest("A", a, "B", b, float(p), float(p_reverse))


def test_welch_and_poi_disagree_on_bimodal_seeds() -> None:
    # One seed balances, three fail just above B's: every A is above every B (P = 1, every
    # resample too) but the mean's spread leaves Welch not significant.
    a, b = np.array([1000.0, 12, 11, 10]), np.array([9.0, 9.5, 8, 9])
    row = ttest_rows("c", [_tested(a, b)], n_resamples=500)[0]
    assert row["welch"] == "neither" and row["p"] > 0.05
    assert (row["poi"], row["poi_low"], row["poi_high"]) == (1.0, 1.0, 1.0)
    assert row["poi_says"] == "higher" and row["agree"] is False
    assert row["iqm_a"] == pytest.approx(11.5)  # n = 4 cuts one at each end: (12 + 11) / 2
    assert row["diff"] == pytest.approx(a.mean() - b.mean())
    # Three balancing seeds of eight carry the mean (Welch p < 0.05) while P(A > B) = 3 / 8
    # has a 90 % interval around 0.5.
    a2, b2 = np.array([1000.0, 1000, 1000, 0, 0, 0, 0, 0]), np.array([10.0, 11, 9, 10, 12, 8, 10, 10])
    row2 = ttest_rows("c", [_tested(a2, b2)], n_resamples=1000)[0]
    assert row2["welch"] == "higher" and row2["poi"] == pytest.approx(3 / 8)
    assert row2["poi_says"] == "neither" and row2["poi_low"] < 0.5 < row2["poi_high"]
    columns = claim_columns(ClaimResult("inconclusive", "", ()), [row, row2])
    assert columns["welch_vs_poi"] == "disagree" and columns["tests"] == 2
    assert columns["disagreement"].startswith("A vs B: Welch neither (p=")
    assert "P(X>Y) higher (1 [1, 1])" in columns["disagreement"]
    assert columns["mdd"] == max(row["mdd"], row2["mdd"])
    assert "disagree" in beside_text(pd.Series(columns))


def test_one_sample_and_untested_claims() -> None:
    drop = np.array([100.0, 200.0, 300.0])
    row = ttest_rows("u", [TTest("best - final", drop, p=0.03, p_reverse=0.97)])[0]
    assert row["b"] == "0 (one-sample)" and row["diff"] == 200.0 and math.isnan(row["poi"])
    assert row["mdd"] == pytest.approx(bimodal.min_detectable_difference(100.0, 3))
    columns = claim_columns(ClaimResult("supported", "", ()), [row])
    assert columns["welch_vs_poi"] == "" and columns["mdd"] == row["mdd"]
    threshold = ClaimResult("supported", "", untested=("threshold check (a mean against a "
                                                       "fixed value): no test",))
    columns = claim_columns(threshold, [])
    assert math.isnan(columns["mdd"]) and columns["mdd_note"].startswith("threshold check")
    missing = claim_columns(ClaimResult("missing", "too few seeds (...)"), [])
    assert missing["mdd_note"].startswith("claim missing")


def write_cartpole30(root: Path, finals: dict[str, list[float]]) -> Path:
    """fig:all_plot's CartPole 30 % conditions, one trial per final value (seeds 0, 1, ...)."""
    exp = root / "cp30"
    write_experiment_files(exp)
    panel = FIGURES["fig:all_plot"].panels[0]
    index = 0
    for condition in panel.conditions():
        for seed, final in enumerate(finals[condition["algorithm"]]):
            write_trial(exp, index, config_of(condition, seed), rows_for([final] * 10))
            index += 1
    return exp


def test_claims_get_the_columns_beside_the_rule(tmp_path: Path) -> None:
    finals = {"candere_coach": [1000.0, 990, 980, 970], "candere_coach_no_ar": [500.0, 520, 480, 510],
              "deep_coach": [100.0, 150, 200, 120], "deep_coach_preload": [300.0, 320, 310, 290]}
    data = ClaimData(load_results(str(write_cartpole30(tmp_path, finals))).wide)
    claims = [c for c in paper_claims() if c.id in ("cp30_candere", "ll30_success")]
    table, tests = check_claims_beside(claims, data, n_resamples=200)
    assert list(table.columns)[-len(CLAIM_COLUMNS):] == list(CLAIM_COLUMNS)
    row = table.set_index("id").loc["cp30_candere"]
    assert row["status"] == "supported" and row["tests"] == 2 and row["welch_vs_poi"] == "agree"
    cp = tests[tests["claim"] == "cp30_candere"]
    assert cp["poi"].tolist() == [1.0, 1.0] and cp["n_a"].tolist() == [4, 4]
    assert "Deep COACH (Preload)" in row["mdd_test"] or "Deep COACH" in row["mdd_test"]
    assert row["mdd"] == pytest.approx(cp["mdd"].max())
    expected = bimodal.min_detectable_difference(np.std(finals["candere_coach"], ddof=1), 4,
                                                 np.std(finals["deep_coach"], ddof=1), 4)
    assert cp.iloc[0]["mdd"] == pytest.approx(expected)
    lunar = table.set_index("id").loc["ll30_success"]
    assert lunar["status"] == "missing" and math.isnan(lunar["mdd"])
    assert lunar["mdd_note"].startswith("claim missing")


def test_summary_tests_get_the_columns_beside_the_rule(tmp_path: Path) -> None:
    from analysis.claims.beside import SUMMARY_COLUMNS, summary_beside, summary_disagreements
    from analysis.claims.summary import summary_comparisons
    from analysis.scores.per_seed import final_performance
    from tests.test_analysis import write_summary_experiment

    # DoorKey 30 %: baselines end at 0.10 / 0.15 / 0.20, the variants 0.5 above.
    finals = final_performance(load_results(str(write_summary_experiment(tmp_path, 0.5))).wide)
    comparisons = summary_comparisons(finals)
    beside = summary_beside(comparisons, finals, n_resamples=200)
    assert list(beside.columns) == [*comparisons.columns, *SUMMARY_COLUMNS]
    tested = beside[beside["n_variant"] >= 2]
    assert len(tested) and (tested["poi"] == 1.0).all() and (tested["poi_low"] == 1.0).all()
    assert (tested["welch"] == "higher").all() and tested["agree"].all()
    assert tested["iqm_variant"].iloc[0] == pytest.approx(0.65)  # n = 3: the mean
    sd = np.std([0.10, 0.15, 0.20], ddof=1)
    assert tested["mdd"].iloc[0] == pytest.approx(bimodal.min_detectable_difference(sd, 3, sd, 3))
    assert beside[beside["n_variant"] < 2]["poi"].isna().all()
    assert summary_disagreements(beside) == []
    flipped = tested.head(1).assign(welch="neither", agree=False, poi_says="higher")
    assert summary_disagreements(flipped) == [
        f"doorkey 30% N={flipped['pretrain_size'].iloc[0]} {flipped['variant'].iloc[0]} vs "
        f"{flipped['baseline'].iloc[0]}: Welch neither (p={flipped['p'].iloc[0]:.3g}, reverse "
        f"p={flipped['p_reverse'].iloc[0]:.3g}), P(X>Y) higher (1 [1, 1])"]


def test_no_test_still_gives_the_columns(tmp_path: Path) -> None:
    from analysis.claims.beside import TEST_COLUMNS

    data = ClaimData(load_results(str(write_cartpole30(tmp_path, {
        "candere_coach": [1.0], "candere_coach_no_ar": [1.0], "deep_coach": [1.0],
        "deep_coach_preload": [1.0]}))).wide)
    table, tests = check_claims_beside([c for c in paper_claims() if c.id == "cp30_candere"], data)
    assert tests.empty and list(tests.columns) == list(TEST_COLUMNS)
    assert table.loc[0, "status"] == "missing" and table.loc[0, "tests"] == 0
    assert len(ttest_rows("c", [_tested(np.array([1.0, 2, 3]), np.array([0.0, 1, 1]))])[0]) == len(
        TEST_COLUMNS)
