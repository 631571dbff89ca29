"""The size ladder (analysis.size_ladder): rungs in size order, means by hand, other conditions
left out, the Markdown table."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.size_ladder import actor_weights, ladder_markdown, ladder_table, rung_label

RUNGS = {"2x1024": ("1024x1024", 256), "1x1024": ("1024", 256), "b256": ("64x64", 256),
         "local": ("64x64", 64)}


def fake_results(entries):
    """``entries``: (rung key, algorithm, noise, finals per seed, extra condition fields)."""
    trials, finals = [], []
    for number, (rung, algorithm, noise, values, extra) in enumerate(entries):
        hidden, batch = RUNGS[rung]
        for seed, value in enumerate(values):
            trial_id = f"t{number}-s{seed}"
            trials.append({"trial_id": trial_id, "status": "used", "actor_hidden": hidden,
                           "batch_size": float(batch), "target_steps": 15000})
            finals.append({"trial_id": trial_id, "domain": "cartpole", "variant": "default",
                           "algorithm": algorithm, "pretrain_size": 30, "budget": 1000.0,
                           "pretrain_noise": 0.0, "noise": noise, "seed": seed, "final": value,
                           **extra})
    return pd.DataFrame(trials), pd.DataFrame(finals)


def test_weights_by_hand():
    # 4 -> 64 -> 64 -> 2: (4*64 + 64) + (64*64 + 64) + (64*2 + 2)
    assert actor_weights("64x64", 4, 2) == 320 + 4160 + 130 == 4610
    # 4 -> 1024 -> 2: one hidden layer is bigger than 2x64 though it has no 1024x1024 matrix
    assert actor_weights("1024", 4, 2) == 5120 + 2050
    assert rung_label("1024x1024", 256, 15000) == "2x1024 / b256 / 15k"
    assert rung_label("1024", 256.0, 30000) == "1x1024 / b256 / 30k"


def test_rungs_read_from_small_to_large_with_means_by_hand():
    trials, finals = fake_results([
        ("2x1024", "deep_coach", 0.4, [100.0, 300.0], {}),
        ("1x1024", "deep_coach", 0.4, [10.0, 20.0, 60.0], {}),
        ("b256", "deep_coach", 0.4, [1000.0, 0.0], {}),
        ("local", "candere_coach", 0.4, [5.0, 7.0], {}),
        ("local", "deep_coach", 0.4, [50.0, 70.0], {}),
    ])
    table = ladder_table(trials, finals, n_resamples=200)
    assert list(dict.fromkeys(table["rung"])) == [
        "2x64 / b64 / 15k", "2x64 / b256 / 15k", "1x1024 / b256 / 15k", "2x1024 / b256 / 15k"]
    means = dict(zip(table["rung"] + " " + table["algorithm"], table["mean"], strict=True))
    assert means["1x1024 / b256 / 15k deep_coach"] == pytest.approx(30.0)
    assert means["2x64 / b64 / 15k candere_coach"] == pytest.approx(6.0)
    assert means["2x1024 / b256 / 15k deep_coach"] == pytest.approx(200.0)
    assert list(table.loc[table["rung"] == "2x64 / b64 / 15k", "algorithm"]) == [
        "candere_coach", "deep_coach"]  # the paper's order of algorithms within a rung
    low, high = table.loc[2, ["mean_low", "mean_high"]]
    assert 0.0 <= low <= 500.0 <= high <= 1000.0


def test_other_conditions_and_unfinished_seeds_are_left_out():
    trials, finals = fake_results([
        ("local", "deep_coach", 0.4, [50.0, float("nan")], {}),
        ("local", "deep_coach", 0.4, [999.0], {"pretrain_size": 20}),
        ("local", "deep_coach", 0.4, [999.0], {"domain": "doorkey"}),
        ("local", "deep_coach", 0.2, [999.0], {}),
        ("local", "classifier_policy", 0.4, [999.0], {}),
    ])
    table = ladder_table(trials, finals, n_resamples=200)
    assert len(table) == 1 and table.loc[0, "n_seeds"] == 1 and table.loc[0, "mean"] == 50.0


def test_markdown_has_one_row_per_rung_and_noise():
    trials, finals = fake_results([
        ("local", "deep_coach", 0.3, [800.0, 1000.0], {}),
        ("local", "deep_coach", 0.4, [100.0, 300.0], {}),
        ("b256", "candere_coach", 0.4, [10.0, 30.0], {}),
    ])
    text = ladder_markdown(ladder_table(trials, finals, n_resamples=200))
    lines = text.strip().splitlines()
    assert lines[0] == "| rung | noise | CANDERE-COACH | Deep COACH |"
    assert lines[2].startswith("| 2x64 / b64 / 15k | 30% |  | 900 [")
    assert lines[2].endswith("(2) |")
    assert lines[4].startswith("| 2x64 / b256 / 15k | 40% | 20 [")
    assert ladder_markdown(ladder_table(trials.iloc[:0], finals.iloc[:0])).startswith("No fig:all_plot")
