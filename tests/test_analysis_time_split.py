"""analysis.studies.time_split: trial seconds summed per experiment and algorithm."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from analysis.studies.time_split import time_split, time_split_markdown


def rows(experiment: str, algorithm: str, reports: list[dict]) -> list[dict]:
    return [{"experiment": experiment, "algorithm": algorithm, **report} for report in reports]


def report(window: float, env: float, update: float, filt: float, evaluation: float,
           setup: float = 0.0, reporting: float = 0.0) -> dict:
    return {"time/window_seconds": window, "time/env_seconds": env, "time/update_seconds": update,
            "time/filter_seconds": filt, "time/eval_seconds": evaluation,
            "time/setup_seconds": setup, "time/report_seconds": reporting}


def test_parts_are_shares_of_the_measured_trial_time():
    # two seeds of one batched trial (each its share), two reports each; one other algorithm
    wide = pd.DataFrame(
        rows("grid", "candere_coach", [report(1000, 100, 400, 300, 100, setup=50, reporting=10),
                                       report(1000, 100, 400, 300, 100, reporting=10)] * 2)
        + rows("grid", "deep_coach", [report(360, 36, 288, 0, 0)])
        + rows("old", "deep_coach", [{"time/window_seconds": math.nan}]))
    table = time_split(wide).set_index("algorithm")
    assert list(table.index) == ["candere_coach", "deep_coach"]  # the untimed row left out
    total = 2 * (50 + 2000 + 20)  # setup + windows + reporting over both seeds
    coach = table.loc["candere_coach"]
    assert coach["hours"] == pytest.approx(total / 3600)
    assert coach["evaluation"] == pytest.approx(400 / total)
    assert coach["filter"] == pytest.approx(1200 / total)
    assert coach["other"] == pytest.approx(2 * (2000 - 1800) / total)
    assert coach[["setup", "env steps", "update", "filter", "evaluation", "reporting",
                  "other"]].sum() == pytest.approx(1.0)
    assert table.loc["deep_coach", "hours"] == pytest.approx(0.1)
    text = time_split_markdown(time_split(wide))
    assert "| grid | deep_coach | 0.1 | 0% | 10% | 80% | 0% | 0% | 0% | 10% |" in text


def test_results_without_time_metrics_give_an_empty_table():
    wide = pd.DataFrame({"experiment": ["e"], "algorithm": ["a"], "eval/return_mean": [1.0]})
    assert time_split(wide).empty
    assert "No time split" in time_split_markdown(time_split(wide))
