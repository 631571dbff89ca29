"""The size ladder (analysis.studies.size_ladder): rungs in size order, means by hand, other conditions
left out, the Markdown tables, Welch p by hand, claims decided per rung."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest
from scipy.stats import t as scipy_t

from analysis.studies.size_ladder import (
    actor_weights,
    ladder_claims,
    ladder_claims_markdown,
    ladder_markdown,
    ladder_table,
    ladder_tests,
    ladder_tests_markdown,
    rung_label,
)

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


def test_tests_give_welch_p_by_hand_in_both_directions():
    trials, finals = fake_results([
        ("local", "candere_coach", 0.4, [10.0, 20.0, 30.0], {}),
        ("local", "deep_coach", 0.4, [0.0, 5.0, 10.0], {}),
        ("local", "candere_coach_no_ar", 0.3, [1.0, 2.0], {}),  # no CANDERE-COACH at 30 %: no row
    ])
    table = ladder_tests(trials, finals)
    assert len(table) == 1
    row = table.iloc[0]
    assert (row["rung"], row["noise"], row["against"], row["n"], row["n_against"]) == (
        "2x64 / b64 / 15k", 0.4, "deep_coach", 3, 3)
    # Welch by hand: means 20 and 5, variances 100 and 25, three seeds each
    se2 = 100 / 3 + 25 / 3
    t = 15 / math.sqrt(se2)
    df = se2 ** 2 / ((100 / 3) ** 2 / 2 + (25 / 3) ** 2 / 2)
    assert row["p_higher"] == pytest.approx(scipy_t.sf(t, df))
    assert row["p_lower"] == pytest.approx(scipy_t.sf(-t, df))
    assert row["p_higher"] + row["p_lower"] == pytest.approx(1.0)
    text = ladder_tests_markdown(table)
    assert "| 2x64 / b64 / 15k | 40% | " in text and "vs Deep COACH" in text
    assert ladder_tests_markdown(ladder_tests(trials.iloc[:0], finals.iloc[:0])).startswith("No rung")


def _constant_trials(exp: Path, entries, first_seed: int = 0, last_step: int = 300) -> None:
    """``entries``: (config overrides, algorithm, noise, final return per seed); every trial
    plans 300 steps and reports a constant return up to ``last_step``, fig:all_plot's CartPole
    condition otherwise; seeds count from ``first_seed``."""
    from analysis.synthetic import write_experiment_files, write_trial
    from candere.metrics import METRICS
    from tune_configs.figures import FIGURES

    if not exp.exists():
        write_experiment_files(exp)
    panels = {p.conditions()[0]["noise"]: p for p in FIGURES["fig:all_plot"].panels
              if p.conditions()[0]["domain"] == "cartpole"}
    index = len(list(exp.glob("CandereTrainable_*")))
    for size, algorithm, noise, values in entries:
        condition = next(c for c in panels[noise].conditions() if c["algorithm"] == algorithm)
        for seed, value in enumerate(values, start=first_seed):
            rows = [{**{k: math.nan for k in METRICS}, "env/steps": step,
                     "eval/return_mean": value} for step in (100, 200, 300) if step <= last_step]
            config = {**condition, **size, "seed": seed, "steps": 300, "eval_every": 100}
            write_trial(exp, index, config, rows)
            index += 1


def test_claims_are_decided_per_rung_on_that_rungs_trials_alone(tmp_path):
    """cp40_ar (CANDERE-COACH above w/o AR at 40 %): supported at the small rung, contradicted
    at the wide one (the reverse), missing where w/o AR was not run; the 30 % claims are
    missing everywhere (no 30 % trials)."""
    from analysis.load.results import load_results

    small = {"actor_hidden": [64, 64], "batch_size": 64, "overrides": ""}
    wide = {"actor_hidden": [1024], "batch_size": 256, "overrides": "actor_hidden=1024+batch_size=256"}
    big = {"actor_hidden": [1024, 1024], "batch_size": 256,
           "overrides": "actor_hidden=1024,1024+batch_size=256"}
    high, low = [900.0, 950.0, 1000.0, 920.0], [10.0, 30.0, 20.0, 40.0]
    _constant_trials(tmp_path / "exp", [
        (small, "candere_coach", 0.4, high), (small, "candere_coach_no_ar", 0.4, low),
        (wide, "candere_coach", 0.4, low), (wide, "candere_coach_no_ar", 0.4, high),
        (big, "candere_coach", 0.4, high),
    ])
    results = load_results([str(tmp_path / "exp")])
    table = ladder_claims(results.trials, results.wide, last_frac=0.1)
    status = {(r.rung, r.id): r.status for r in table.itertuples()}
    assert status[("2x64 / b64 / 0k", "cp40_ar")] == "supported"
    assert status[("1x1024 / b256 / 0k", "cp40_ar")] == "contradicted"
    assert status[("2x1024 / b256 / 0k", "cp40_ar")] == "missing"
    assert {status[(r, "cp30_candere")] for r, _ in status} == {"missing"}
    assert list(dict.fromkeys(table["rung"])) == ["2x64 / b64 / 0k", "1x1024 / b256 / 0k",
                                                   "2x1024 / b256 / 0k"]
    lines = ladder_claims_markdown(table).strip().splitlines()
    assert lines[0] == "| claim | 2x64 / b64 / 0k | 1x1024 / b256 / 0k | 2x1024 / b256 / 0k |"
    assert lines[-1].startswith("| `cp40_ar`: ") and lines[-1].endswith(
        "| supported | contradicted | missing |")


def test_claims_count_only_trials_that_ran_every_planned_step(tmp_path):
    """Two finished w/o AR seeds end low and four cut-off ones high: counting the cut-off ones
    would make cp40_ar inconclusive (w/o AR 10-1000, mean 671); without them it is supported
    (CANDERE-COACH 942 against 20), as the ladder table's finals count them."""
    from analysis.load.results import load_results

    wide = {"actor_hidden": [1024], "batch_size": 256, "overrides": "actor_hidden=1024+batch_size=256"}
    exp = tmp_path / "exp"
    _constant_trials(exp, [(wide, "candere_coach", 0.4, [900.0, 950.0, 1000.0, 920.0]),
                           (wide, "candere_coach_no_ar", 0.4, [10.0, 30.0])])
    _constant_trials(exp, [(wide, "candere_coach_no_ar", 0.4, [990.0, 1000.0, 995.0, 1000.0])],
                     first_seed=2, last_step=200)
    results = load_results([str(exp)])
    assert sorted(results.trials["last_step"]) == [200.0] * 4 + [300.0] * 6
    table = ladder_claims(results.trials, results.wide, last_frac=0.1).set_index("id")
    assert table.loc["cp40_ar", "status"] == "supported"
    assert "(n=2)" in table.loc["cp40_ar", "evidence"] and "(n=4)" in table.loc["cp40_ar", "evidence"]
