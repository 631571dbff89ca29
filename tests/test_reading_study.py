"""The reading study's analysis: variant views, scores with intervals, claim verdicts per variant."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from analysis.studies.reading import (
    variant_claims,
    variant_effects,
    variant_scores,
    variant_view,
)
from analysis.studies.registry import write_reading_study
from tune_configs.figures import FIGURES

ALGORITHMS = ("candere_coach", "candere_coach_no_ar", "deep_coach", "deep_coach_preload")
STEPS = np.arange(1000, 11000, 1000)


def frame(levels: dict[tuple[str, str], float], seeds=range(4)) -> pd.DataFrame:
    """Flat curves: (variant, algorithm) -> return level, plus seed * 10; both noise levels."""
    base = {c["algorithm"]: c for c in FIGURES["fig:all_plot"].conditions()
            if c["domain"] == "cartpole" and c["noise"] == 0.3}
    rows = []
    for (variant, algorithm), level in levels.items():
        for noise in (0.3, 0.4):
            for seed in seeds:
                for step in STEPS:
                    rows.append({**base[algorithm], "noise": noise, "variant": variant, "seed": seed,
                                 "trial_id": f"{variant}-{algorithm}-{noise}-{seed}", "step": step,
                                 "eval/return_mean": level + 10.0 * seed})
    return pd.DataFrame(rows)


def levels() -> dict[tuple[str, str], float]:
    out = {("default", a): 500.0 for a in ALGORITHMS}
    out[("default", "candere_coach")] = 100.0
    out[("online_off", "candere_coach")] = 900.0  # online_off changes only the two filters
    out[("online_off", "candere_coach_no_ar")] = 800.0
    return out


def test_a_variant_view_borrows_the_defaults_of_the_algorithms_it_leaves_alone():
    wide = frame(levels())
    view = variant_view(wide, "online_off")
    assert set(view["variant"]) == {"default"}
    by_algorithm = view.groupby("algorithm")["eval/return_mean"].min().to_dict()
    assert by_algorithm == {"candere_coach": 900.0, "candere_coach_no_ar": 800.0,
                            "deep_coach": 500.0, "deep_coach_preload": 500.0}


def test_scores_are_per_seed_means_with_an_interval_around_them():
    scores = variant_scores(frame(levels()), n_resamples=500)
    row = scores[(scores["variant"] == "online_off") & (scores["algorithm"] == "candere_coach")
                 & np.isclose(scores["noise"], 0.3)].iloc[0]
    # seeds 0..3 at 900 + 10 * seed: mean 915, flat curves so final = area
    assert row["n_seeds"] == 4 and row["final"] == 915.0 and row["area"] == 915.0
    assert 900.0 <= row["final_low"] <= 915.0 <= row["final_high"] <= 930.0
    assert list(dict.fromkeys(scores["variant"])) == ["default", "online_off"]


def test_claim_verdicts_change_with_the_variant():
    claims = variant_claims(frame(levels()))
    verdict = claims.set_index(["variant", "id"])["status"]
    assert verdict[("default", "cp30_candere")] == "contradicted"  # 115 against 515
    assert verdict[("online_off", "cp30_candere")] == "supported"  # 915 against 515
    assert "p=" in claims.set_index(["variant", "id"]).loc[("online_off", "cp30_candere"), "evidence"]


def test_effects_are_the_change_of_each_changed_algorithm_with_a_welch_p():
    effects = variant_effects(frame(levels()))
    # online_off changes only the two filtered algorithms, at both noise levels
    assert sorted(set(effects["algorithm"])) == ["candere_coach", "candere_coach_no_ar"]
    assert len(effects) == 4 and set(effects["variant"]) == {"online_off"}
    row = effects[(effects["algorithm"] == "candere_coach") & np.isclose(effects["noise"], 0.3)].iloc[0]
    assert (row["variant_final"], row["default_final"], row["delta"]) == (915.0, 115.0, 800.0)
    # by hand: both groups are {0, 10, 20, 30} + level, variance 500 / 3 each, n = 4
    var, n = 500.0 / 3.0, 4
    t = 800.0 / np.sqrt(2 * var / n)
    df = (2 * var / n) ** 2 / (2 * (var / n) ** 2 / (n - 1))  # Welch-Satterthwaite: 6
    assert np.isclose(row["p"], 2 * stats.t.sf(t, df), rtol=1e-9)


def test_nothing_is_written_for_results_of_the_defaults_only(tmp_path):
    only_default = frame({k: v for k, v in levels().items() if k[0] == "default"})
    assert write_reading_study(only_default, tmp_path) == []
    written = write_reading_study(frame(levels()), tmp_path, n_resamples=200)
    assert [p.name for p in written] == ["reading_study.md", "reading_study_scores.csv",
                                         "reading_study_claims.csv", "reading_study.png",
                                         "reading_study_effects.csv"]
    assert "| online_off | 30% | CANDERE-COACH | 915 | 115 | +800 |" in written[0].read_text()
    assert "| online_off | 30% | CANDERE-COACH | 4 | 915 [" in written[0].read_text()


def test_only_trials_that_ran_every_step_enter_the_study():
    from types import SimpleNamespace

    from analysis.load.views import complete_trials

    wide = frame(levels())
    ids = sorted(wide["trial_id"].unique())
    trials = pd.DataFrame({"trial_id": ids, "status": "used", "last_step": 10_000, "target_steps": 10_000})
    trials.loc[0, "last_step"] = 4_000  # still running
    trials.loc[1, "status"] = "duplicate seed"
    kept = complete_trials(SimpleNamespace(wide=wide, trials=trials))
    assert set(kept["trial_id"]) == set(ids[2:])
