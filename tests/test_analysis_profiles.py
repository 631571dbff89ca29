"""analysis/studies/profiles.py (fig:all_plot's performance profiles), analysis/studies/seed_sensitivity.py
(``--compare-seeds``) and the legends that name the statistic, on hand-made results."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.claims.paper import paper_claims
from analysis.draw.figures import FIGURE_FUNCTIONS, legend_title
from analysis.draw.profiles import plot_profiles
from analysis.load.results import load_results
from analysis.studies.profiles import LABEL, performance_profile, profile_table, tau_grid
from analysis.studies.seed_sensitivity import parse_seeds, seed_sensitivity, seeds_text, sensitivity_markdown
from tests.test_analysis_bimodal import write_cartpole30
from tune_configs.figures import FIGURES


def test_profile_is_the_share_of_seeds_strictly_above_tau() -> None:
    share, low, high = performance_profile(np.array([1000.0, 1000, 200, 100]),
                                           np.array([0.0, 150, 500, 1000]), n_resamples=500)
    assert share.tolist() == [1.0, 0.75, 0.5, 0.0]
    # Every seed above 0 and none above 1000: so is every resample.
    assert (low[0], high[0], low[-1], high[-1]) == (1.0, 1.0, 0.0, 0.0)
    assert np.all(low <= share) and np.all(share <= high)
    share, low, high = performance_profile(np.array([300.0]), np.array([0.0, 500.0]))
    assert share.tolist() == [1.0, 0.0] and np.isnan(low).all() and np.isnan(high).all()


def test_profile_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="scores: expected a 1-D array of finite values"):
        performance_profile(np.array([1.0, math.nan]), np.array([0.0]))
    with pytest.raises(ValueError, match="taus: expected a non-empty 1-D grid"):
        performance_profile(np.array([1.0, 2.0]), np.array([]))
    with pytest.raises(ValueError, match="points 1: expected an integer >= 2"):
        tau_grid("cartpole", np.array([1.0]), points=1)


def test_tau_grid_spans_the_domain_or_the_data_and_the_success_line() -> None:
    grid = tau_grid("cartpole", np.array([5.0]))
    assert (grid[0], grid[-1], grid.size, grid[1]) == (0.0, 1000.0, 101, 10.0)
    assert tau_grid("doorkey", np.array([0.2]))[-1] == 1.0
    lunar = tau_grid("lunarlander", np.array([-100.0, 50.0]), points=4)
    assert lunar.tolist() == [-100.0, 0.0, 100.0, 200.0]  # widened to the success return 200


@pytest.mark.integration
def test_profile_table_and_figure_per_fig_all_plot_panel(tmp_path: Path) -> None:
    from analysis.scores.per_seed import final_performance

    finals = {"candere_coach": [1000.0, 1000, 100], "candere_coach_no_ar": [500.0, 520, 480],
              "deep_coach": [100.0, 150, 200], "deep_coach_preload": [300.0, 320, 310]}
    wide = load_results(str(write_cartpole30(tmp_path, finals))).wide
    table = profile_table(final_performance(wide), n_resamples=100)
    assert set(table["panel"]) == {0} and set(table["n_seeds"]) == {3}
    candere = table[table["algorithm"] == "candere_coach"].set_index("tau")
    assert candere.loc[50.0, "share"] == 1.0 and candere.loc[500.0, "share"] == pytest.approx(2 / 3)
    assert candere.loc[1000.0, "share"] == 0.0
    fig, axes = plot_profiles(table, FIGURES[LABEL])
    assert len(axes) == 1  # the one panel the results hold (CartPole 30 %)
    assert axes[0].get_title().startswith(FIGURES[LABEL].panels[0].title[:20])
    labels = [line.get_label() for line in axes[0].get_lines()]
    assert "CANDERE-COACH (n=3)" in labels and "Deep COACH (Preload) (n=3)" in labels
    assert "95% bootstrap CI" in fig._suptitle.get_text()
    _, every = plot_profiles(table.iloc[:0], FIGURES[LABEL])  # no results: every panel
    assert len(every) == len(FIGURES[LABEL].panels)
    assert "no results" in [t.get_text() for t in every[1].texts]


@pytest.mark.integration
def test_fig_all_plot_legends_name_n_and_the_statistic() -> None:
    curves = pd.DataFrame({
        "domain": "cartpole", "algorithm": ["candere_coach", "deep_coach"], "noise": 0.3,
        "budget": 1000.0, "pretrain_size": 30, "pretrain_noise": 0.0, "variant": "default",
        "overrides": "", "metric": "eval/return_mean", "step": 100, "n_seeds": 10,
        "mean": [1.0, 2.0], "mean_low": 0.5, "mean_high": 2.5, "iqm": [1.0, 2.0],
        "iqm_low": 0.5, "iqm_high": 2.5})
    for stat, word in (("mean", "mean"), ("iqm", "IQM")):
        _, axes = FIGURE_FUNCTIONS["fig:all_plot"](curves, stat=stat)
        legend = axes[0].get_legend()
        assert legend.get_title().get_text() == f"Algorithm: {word} of n seeds, 95% CI band"
        assert "CANDERE-COACH (n=10)" in [t.get_text() for t in legend.get_texts()]
    with pytest.raises(ValueError, match="stat must be 'mean' or 'iqm', got 'median'"):
        legend_title("algorithm", "median")


def test_parse_seeds() -> None:
    assert parse_seeds("0-9") == tuple(range(10))
    assert parse_seeds("0-4,7, 9-10") == (0, 1, 2, 3, 4, 7, 9, 10)
    assert seeds_text((0, 1, 2, 3, 7, 9, 10)) == "0-3, 7, 9-10"
    with pytest.raises(ValueError, match="seeds '9-0': range 9-0 runs backwards"):
        parse_seeds("9-0")
    with pytest.raises(ValueError, match="seeds 'a': expected integers >= 0"):
        parse_seeds("a")
    with pytest.raises(ValueError, match="seeds '': expected integers"):
        parse_seeds("")


# Seeds 0-2: CANDERE-COACH far above both baselines; seeds 3-5 the reverse, so that over all six
# the difference is gone.
FLIPPING = {"candere_coach": [900.0, 950, 1000, 100, 120, 140],
            "candere_coach_no_ar": [500.0, 520, 480, 510, 490, 505],
            "deep_coach": [100.0, 150, 200, 900, 950, 1000],
            "deep_coach_preload": [110.0, 160, 210, 910, 960, 990]}


@pytest.mark.integration
def test_seed_sensitivity_lists_the_verdicts_that_change(tmp_path: Path) -> None:
    wide = load_results(str(write_cartpole30(tmp_path, FLIPPING))).wide
    claims = [c for c in paper_claims() if c.source == "fig:all_plot"]
    table = seed_sensitivity(wide, claims, (0, 1, 2))
    row = table.set_index("id").loc["cp30_candere"]
    assert (row["verdict_subset"], row["verdict_all"], row["changed"]) == (
        "supported", "inconclusive", True)
    assert "(n=3)" in row["evidence_subset"] and "(n=6)" in row["evidence_all"]
    assert (row["seeds_subset"], row["seeds_all"]) == ("0-2", "0-5")
    cell = table.set_index("id").loc["cartpole 30% candere_coach"]
    assert cell["kind"] == "tab:summary" and cell["changed"]
    assert cell["verdict_subset"].startswith("Outperform with pretrain size 30")
    assert cell["verdict_all"] == "missing"
    assert "N=30 vs Deep COACH: 950 (n=3) / 150 (n=3)" in cell["evidence_subset"]
    text = sensitivity_markdown(table, (0, 1, 2))
    assert f"{int(table['changed'].sum())} verdicts change" in text and "cp30_candere" in text
    same = seed_sensitivity(wide, claims, tuple(range(6)))
    assert not same["changed"].any()
    assert "No verdict changes between seeds 0-5 and all stored seeds." in sensitivity_markdown(
        same, tuple(range(6)))
    with pytest.raises(ValueError, match="seeds: expected at least one seed"):
        seed_sensitivity(wide, claims, ())


@pytest.mark.integration
def test_command_writes_profiles_claim_tests_and_seed_sensitivity(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture) -> None:
    root = tmp_path / "results"
    write_cartpole30(root, FLIPPING)
    out = tmp_path / "out"
    assert main([str(root), "--out", str(out), "--formats", "png", "--n-resamples", "100",
                 "--labels", "fig:all_plot", "--compare-seeds", "0-2"]) == 0
    assert "seed sensitivity: " in capsys.readouterr().out
    for name in ("fig_all_plot_profiles.png", "performance_profiles.csv", "claim_tests.csv",
                 "seed_sensitivity.md", "seed_sensitivity.csv"):
        assert (out / name).exists(), name
    claims = pd.read_csv(out / "claims.csv")
    assert {"mdd", "mdd_note", "welch_vs_poi", "disagreement"} <= set(claims.columns)
    report = (out / "report.md").read_text()
    assert "fig_all_plot_profiles.png" in report and "## Seed sensitivity" in report
    assert "### Beside the rule: IQM, P(X > Y), detectable differences" in report
    assert "cp30_candere" in (out / "seed_sensitivity.md").read_text()


def test_command_rejects_a_bad_seed_list(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as stop:
        main([str(tmp_path), "--out", str(tmp_path / "out"), "--compare-seeds", "3-1"])
    assert stop.value.code == 2
    assert "--compare-seeds: seeds '3-1': range 3-1 runs backwards" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.integration
def test_the_report_says_where_welch_and_poi_disagree(tmp_path: Path) -> None:
    # One CANDERE-COACH seed balances, three end just above both baselines: every seed of it
    # is above every baseline seed (P = 1) but Welch is not significant.
    finals = {"candere_coach": [1000.0, 12, 11, 10], "candere_coach_no_ar": [5.0, 5, 5, 5],
              "deep_coach": [9.0, 9.5, 8, 9], "deep_coach_preload": [9.0, 9.5, 8, 9]}
    root = tmp_path / "results"
    write_cartpole30(root, finals)
    out = tmp_path / "out"
    assert main([str(root), "--out", str(out), "--formats", "png", "--n-resamples", "100",
                 "--labels", "fig:all_plot"]) == 0
    claims = pd.read_csv(out / "claims.csv").set_index("id")
    assert claims.loc["cp30_candere", "status"] == "inconclusive"  # the rule is unchanged
    assert claims.loc["cp30_candere", "welch_vs_poi"] == "disagree"
    assert claims.loc["cp30_no_ar", "welch_vs_poi"] == "disagree"  # via CANDERE vs w/o AR
    report = (out / "report.md").read_text()
    # and candere_always_best, missing (no other panel has results) but with the tests it ran
    assert claims.loc["candere_always_best", "status"] == "missing"
    assert claims.loc["candere_always_best", "welch_vs_poi"] == "disagree"
    assert "**Welch and P(X > Y) disagree on 3 claim(s)** (the status stays Welch's):" in report
    assert "- cp30_candere: final CANDERE-COACH [cartpole, noise 30%" in report
    assert "Welch neither" in report and "P(X>Y) higher (1 [1, 1])" in report
    assert "⚠ Welch and P(X>Y) disagree" in report
