"""The early-stopping gate (``analysis/studies/early_stopping.py``): a search's cost with the
CPU restart rule, the races' picks, the per-algorithm conditions and the cost ratios on
hand-made numbers (Welch p checked against SciPy, P counted by hand), the verdict's flips at the
thresholds, the command line on hand-built folders, and bad input as one line and exit 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.claims.paper import condition
from analysis.studies.early_stopping import (
    UNDECIDED,
    USE,
    WITHOUT,
    GateInputError,
    Pick,
    SearchCost,
    check_same_panel,
    commit_note,
    gate,
    main,
    race_picks,
    read_race,
    search_cost,
    trial_cpu_seconds,
)
from tune_configs.figures import RETURN

CP40 = 3
"""fig:all_plot's panel of CartPole at 40 % noise."""
FULL = "search-fig_all_plot-local-only-domain=cartpole-noise=0.4-seeds300-309-trials4"
ASHA = FULL + "-asha"
ALGORITHMS = ("deep_coach", "candere_coach")


# --- hand-built folders -------------------------------------------------------------------------


def _cpu_rows(steps: list[int], cpu: list[float] | None, done: bool = True,
              commit: str = "c" * 40) -> list[dict]:
    """Result rows at ``steps`` with ``trial/cpu_seconds`` ``cpu`` (none if ``None``)."""
    return [{"env/steps": step, "training_iteration": i + 1, "done": done and i == len(steps) - 1,
             "trial/final_return_mean": 100.0, "source/commit": commit,
             **({} if cpu is None else {"trial/cpu_seconds": cpu[i]})}
            for i, step in enumerate(steps)]


def _trial(folder: Path, trial_id: str, algorithm: str, rows: list[dict], settings: dict | None = None,
           noise: float = 0.4, search: bool = True) -> Path:
    """A trial folder of a search of ``algorithm`` at ``settings`` with result rows ``rows``."""
    from tune_configs.overrides import overrides_label

    settings = settings if settings is not None else {"actor_lr": 1e-4}
    trial = folder / f"{trial_id}_cartpole_{algorithm}"
    trial.mkdir(parents=True)
    params = {**condition("fig:all_plot", CP40, algorithm), "noise": noise, "steps": 15000,
              "batch_seeds": list(range(300, 310)), **settings,
              "overrides": overrides_label(settings), **({"search": settings} if search else {})}
    (trial / "params.json").write_text(json.dumps(params))
    (trial / "result.json").write_text("".join(json.dumps({**row, "trial_id": trial_id}) + "\n"
                                               for row in rows))
    return trial


def _search(root: Path, name: str, steps: int = 15000, cpu: float = 100.0, noise: float = 0.4,
            algorithms: tuple[str, ...] = ALGORITHMS) -> Path:
    """A search of two trials per algorithm, each ending at ``steps`` with ``cpu`` CPU seconds."""
    folder = root / name
    for algorithm in algorithms:
        for i in range(2):
            _trial(folder, f"{algorithm[:4]}{i}", algorithm,
                   _cpu_rows([steps // 2, steps], [cpu / 2, cpu]), {"actor_lr": 1e-4 * (i + 1)},
                   noise=noise)
    return folder


def _race(root: Path, name: str, search: str, picks: dict[str, dict | None]) -> Path:
    """A race folder with a ``race_table.json`` of ``search``: per algorithm a picked candidate
    at the given settings (none for ``None``) and one more that is not picked."""
    algorithms = {}
    for algorithm, settings in picks.items():
        candidates = [{"algorithm": algorithm, "rank": 2, "trial_id": f"{algorithm}-other",
                       "order": 5, "pick": False, "settings": {"actor_lr": 0.5}}]
        if settings is not None:
            candidates.insert(0, {"algorithm": algorithm, "rank": 1, "trial_id": f"{algorithm}-pick",
                                  "order": 1, "pick": True, "settings": settings})
        algorithms[algorithm] = {"condition": {k: v for k, v in condition("fig:all_plot", CP40, algorithm)
                                               .items() if k != "overrides"},
                                 "pick": f"{algorithm}-pick" if settings is not None else None,
                                 "pick_settings": settings, "candidates": candidates}
        if settings is not None:  # the rerun command the race writes beside its pick
            algorithms[algorithm]["command"] = (
                f"python -m candere.tune fig:all_plot --preset local --only algorithm={algorithm} "
                "--only domain=cartpole --only noise=0.4 --seeds 400-429 "
                + " ".join(f"--set {k}={v}" for k, v in sorted(settings.items())))
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "race_table.json").write_text(json.dumps(
        {"search": search, "race": name, "top": 2, "seeds": "300-329", "preset": "local",
         "algorithms": algorithms}))
    return folder


def _fresh(root: Path, finals: dict[tuple[str, str], list[float]]) -> Path:
    """An experiment of reruns on 400, 401, ...: per ``(algorithm, overrides label)`` one trial
    per seed whose return is constant, so that its final is the given value."""
    from analysis.synthetic import write_synthetic_experiment

    folder = root / "fresh"
    for (algorithm, label), values in finals.items():
        def curve(cond, seed, steps, values=values):
            return {RETURN: np.full(steps.shape, values[seed - 400])}

        write_synthetic_experiment(folder / f"{algorithm}-{label}",
                                   [{**condition("fig:all_plot", CP40, algorithm), "overrides": label}],
                                   seeds=range(400, 400 + len(values)), steps=(1000, 2000, 3000),
                                   curve=curve)
    return folder


def _wide(finals: dict[tuple[str, str], list[float]]) -> pd.DataFrame:
    """The wide frame of reruns on 400, 401, ...: one trial per ``(algorithm, label)`` and seed
    with a constant return (its final)."""
    rows = []
    for (algorithm, label), values in finals.items():
        cond = {**condition("fig:all_plot", CP40, algorithm), "overrides": label}
        for offset, value in enumerate(values):
            for step in (1000, 2000, 3000):
                rows.append({"experiment": "x", "trial_id": f"{algorithm}-{label}-{400 + offset}",
                             **cond, "seed": 400 + offset, "step": step, RETURN: value})
    return pd.DataFrame(rows)


def _pick(algorithm: str, label: str) -> Pick:
    return Pick(algorithm, "cartpole", 0.4, f"{algorithm}-{label}", {"x": label}, label,
                f"rerun {algorithm} {label}")


def _cost(steps: int = 1000, cpu: float = 100.0, missing: int = 0) -> SearchCost:
    return SearchCost("s", 4, 4, steps, cpu, missing)


SPREAD = [100.0, 1000.0, 300.0, 950.0, 600.0]
"""Finals with spread for the algorithm that is not under test."""


def _gate(full: list[float], asha: list[float], full_cost: SearchCost | None = None,
          asha_cost: SearchCost | None = None):
    """The gate of deep_coach with those finals (picks "f" and "a") and candere_coach whose two
    races picked the same settings "s" (one set of reruns: SPREAD)."""
    wide = _wide({("deep_coach", "f"): full, ("deep_coach", "a"): asha, ("candere_coach", "s"): SPREAD})
    return gate(full_cost or _cost(1000, 100.0), asha_cost or _cost(500, 50.0),
                {"deep_coach": _pick("deep_coach", "f"), "candere_coach": _pick("candere_coach", "s")},
                {"deep_coach": _pick("deep_coach", "a"), "candere_coach": _pick("candere_coach", "s")},
                wide)


# --- cost ----------------------------------------------------------------------------------------


def test_a_trials_cpu_is_the_sum_of_the_last_value_of_each_stretch_between_restarts():
    assert trial_cpu_seconds(_cpu_rows([1, 2, 3, 3, 4], [10, 20, 30, 5, 15])) == 45.0  # 30 + 15
    assert trial_cpu_seconds(_cpu_rows([1, 2, 3], [10, 10, 20])) == 20.0  # equal is no restart
    assert trial_cpu_seconds(_cpu_rows([1, 2, 3, 4], [8, 2, 9, 1])) == 8 + 9 + 1
    assert trial_cpu_seconds([]) == 0.0
    assert math.isnan(trial_cpu_seconds(_cpu_rows([1, 2], None)))
    partly = _cpu_rows([1, 2], [3, 4])
    del partly[0]["trial/cpu_seconds"]
    assert math.isnan(trial_cpu_seconds(partly))


def test_a_searchs_cost_sums_its_trials_last_steps_and_cpu(tmp_path):
    folder = tmp_path / FULL
    # restored once after 3000 steps: CPU 10, 20, 30, then 5, 15 -> 45; done at 4000 steps
    _trial(folder, "a", "deep_coach", _cpu_rows([1000, 2000, 3000, 3000, 4000], [10, 20, 30, 5, 15]))
    # stopped early (by ASHA) at 2000 steps, not done: 12 CPU seconds
    _trial(folder, "b", "deep_coach", _cpu_rows([1000, 2000], [7, 12], done=False, commit="b" * 40))
    _trial(folder, "c", "candere_coach", [])  # created, never reported: 0 steps, 0 CPU
    _trial(folder, "d", "candere_coach", _cpu_rows([99], [99]), search=False)  # not a searched trial
    _trial(folder / ".orphans", "e", "candere_coach", _cpu_rows([99], [99]))  # moved aside
    cost = search_cost(folder)
    assert (cost.trials, cost.finished, cost.steps, cost.missing_cpu) == (3, 1, 4000 + 2000, 0)
    assert cost.cpu_seconds == 45.0 + 12.0
    assert cost.commits == ("b" * 40, "c" * 40)


def test_searches_at_different_commits_are_named_in_a_note():
    at = {name: SearchCost("s", 4, 4, 1000, 10.0, 0, commits) for name, commits in
          (("one", ("a" * 40,)), ("other", ("b" * 40, "c" * 40)))}
    assert commit_note(gate(at["one"], at["one"], {}, {}, _wide({}))) is None
    assert commit_note(gate(at["one"], at["other"], {}, {}, _wide({}))) == (
        "the two searches ran at different commits (full aaaaaaa; ASHA bbbbbbb, ccccccc); the "
        "rule compares two searches at one commit")


def test_a_trial_without_cpu_seconds_makes_the_total_unknown_and_is_counted(tmp_path):
    folder = tmp_path / FULL
    _trial(folder, "a", "deep_coach", _cpu_rows([1000, 2000], [10, 20]))
    _trial(folder, "b", "deep_coach", _cpu_rows([1000, 3000], None))
    cost = search_cost(folder)
    assert (cost.steps, cost.missing_cpu) == (5000, 1) and math.isnan(cost.cpu_seconds)
    result = gate(cost, _cost(1000, 10.0), {}, {}, _wide({}))
    assert result.verdict == UNDECIDED and math.isnan(result.cpu_ratio)
    assert any("1 of the 2 trials of the full search report no trial/cpu_seconds" in u
               for u in result.undecided)


# --- the races' picks -----------------------------------------------------------------------------


def test_a_races_picks_are_its_picked_candidates_settings_as_overrides_labels(tmp_path):
    race = _race(tmp_path, "race", FULL, {"deep_coach": {"window": 5, "actor_lr": 0.0001},
                                          "candere_coach": None})
    picks = race_picks(race)
    assert picks["candere_coach"] is None  # no pick yet
    pick = picks["deep_coach"]
    assert (pick.trial_id, pick.label) == ("deep_coach-pick", "actor_lr=0.0001+window=5")
    assert pick.command == ("python -m candere.tune fig:all_plot --preset local --only "
                            "algorithm=deep_coach --only domain=cartpole --only noise=0.4 --seeds "
                            "400-429 --set actor_lr=0.0001 --set window=5")


def test_a_folder_without_a_race_table_is_refused(tmp_path):
    with pytest.raises(GateInputError, match="no race_table.json"):
        read_race(tmp_path)


def test_searches_of_different_panels_or_algorithms_are_refused(tmp_path):
    full = _search(tmp_path, FULL)
    with pytest.raises(GateInputError, match="panels: candere_coach at noise=0.4 against noise=0.3"):
        check_same_panel(full, _search(tmp_path / "a", ASHA, noise=0.3))
    with pytest.raises(GateInputError, match="different algorithms"):
        check_same_panel(full, _search(tmp_path / "b", ASHA, algorithms=("deep_coach",)))
    check_same_panel(full, _search(tmp_path / "c", ASHA, steps=5000))  # ASHA stops trials early


# --- the conditions ---------------------------------------------------------------------------------


def test_the_gate_reports_each_sides_finals_the_welch_p_and_p_of_improvement():
    full, asha = [100.0, 200.0, 960.0, 300.0], [950.0, 1000.0, 400.0, 980.0]
    result = _gate(full, asha)
    row = result.rows.set_index("algorithm").loc["deep_coach"]
    assert (row["n_full"], row["n_asha"], row["seeds_full"]) == (4, 4, "400-403")
    assert row["mean_full"] == pytest.approx(390.0) and row["mean_asha"] == pytest.approx(832.5)
    assert row["iqm_full"] == pytest.approx(250.0) and row["iqm_asha"] == pytest.approx(965.0)  # middle 2
    assert row["p_welch"] == pytest.approx(stats.ttest_ind(asha, full, equal_var=False).pvalue)
    assert row["p_welch"] > 0.05 and row["not_different"]
    # of the 16 (ASHA, full) pairs the ASHA seed is above in 3 + 4 + 3 + 4, no ties
    assert row["p_asha_above"] == pytest.approx(14 / 16)
    assert result.steps_ratio == 0.5 and result.cpu_ratio == 0.5
    assert result.verdict == USE and not result.failed and not result.undecided


def test_when_both_races_picked_the_same_settings_the_sides_are_equal():
    row = _gate(SPREAD, SPREAD).rows.set_index("algorithm").loc["candere_coach"]
    assert row["same_pick"] and row["n_full"] == row["n_asha"] == 5
    assert row["p_welch"] == 1.0  # t = 0
    assert row["p_asha_above"] == 0.5  # 5 ties of 25 pairs count a half, the rest split 10 / 10
    assert row["holds"]


@pytest.mark.parametrize("last, improvement, verdict", [(35.0, 0.39, WITHOUT), (55.0, 0.41, USE)])
def test_the_verdict_turns_on_p_of_improvement_at_0_4(last, improvement, verdict):
    full = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
    # full finals below each ASHA final: 0, 1, ..., 8 for 5 ... 85, then 3 (35) or 5 (55):
    # 36 + 3 = 39 or 36 + 5 = 41 of the 100 pairs, no ties
    asha = [5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0, last]
    result = _gate(full, asha)
    row = result.rows.set_index("algorithm").loc["deep_coach"]
    assert row["p_asha_above"] == pytest.approx(improvement)
    assert row["p_welch"] == pytest.approx(stats.ttest_ind(asha, full, equal_var=False).pvalue)
    assert row["not_different"]  # p about 0.4 and 0.6: only P decides
    assert result.verdict == verdict
    assert [f.startswith("deep_coach: P(ASHA pick > full pick) = 0.39 < 0.4") for f in result.failed] == (
        [True] if verdict == WITHOUT else [])


@pytest.mark.parametrize("measure", ["steps", "cpu"])
@pytest.mark.parametrize("ratio, verdict", [(0.61, WITHOUT), (0.59, USE), (0.6, USE)])
def test_the_verdict_turns_on_each_cost_ratio_at_0_6(measure, ratio, verdict):
    # the measure under test at ``ratio`` of the full search's, the other at 0.5
    asha = (SearchCost("s", 4, 2, int(ratio * 1000), 50.0, 0) if measure == "steps"
            else SearchCost("s", 4, 2, 500, ratio * 100.0, 0))
    result = _gate(SPREAD, SPREAD, _cost(1000, 100.0), asha)
    assert (result.steps_ratio if measure == "steps" else result.cpu_ratio) == pytest.approx(ratio)
    assert result.verdict == verdict
    if verdict == WITHOUT:
        assert result.failed == (("steps: ASHA / full environment steps = 610 / 1000 = 0.61 > 0.6",)
                                 if measure == "steps" else
                                 ("CPU: ASHA / full CPU seconds = 61 / 100 = 0.61 > 0.6",))


def test_a_significant_difference_fails_the_gate_even_in_asha_s_favour():
    full, asha = [100.0, 150.0, 120.0, 90.0, 130.0], [900.0, 950.0, 1000.0, 920.0, 980.0]
    result = _gate(full, asha)
    row = result.rows.set_index("algorithm").loc["deep_coach"]
    assert row["p_welch"] == pytest.approx(stats.ttest_ind(asha, full, equal_var=False).pvalue)
    assert row["p_welch"] < 0.001 and row["p_asha_above"] == 1.0  # every pair: P holds
    assert (row["not_different"], row["improvement_holds"], row["holds"]) == (False, True, False)
    assert result.verdict == WITHOUT and len(result.failed) == 1
    assert result.failed[0].startswith("deep_coach: the picks' fresh finals differ (two-sided Welch p = ")


def test_two_constant_equal_sides_have_no_welch_p_and_count_as_not_different():
    row = _gate([1000.0] * 3, [1000.0] * 3).rows.set_index("algorithm").loc["deep_coach"]
    assert math.isnan(row["p_welch"]) and row["p_asha_above"] == 0.5 and row["holds"]
    row = _gate([1000.0] * 3, [900.0] * 3).rows.set_index("algorithm").loc["deep_coach"]
    assert row["p_welch"] == 0.0 and not row["not_different"]  # a constant difference


def test_a_pick_without_fresh_rows_leaves_the_verdict_undecided_with_its_rerun_command():
    wide = _wide({("deep_coach", "f"): SPREAD})
    result = gate(_cost(), _cost(500, 50.0), {"deep_coach": _pick("deep_coach", "f")},
                  {"deep_coach": _pick("deep_coach", "a")}, wide)
    assert result.verdict == UNDECIDED and not result.failed
    assert result.undecided == ("deep_coach: no fresh rows of the ASHA pick deep_coach-a (a); "
                                "rerun it: rerun deep_coach a",)
    assert result.rows["holds"].iloc[0] is None and result.rows["n_asha"].iloc[0] == 0
    # a condition that fails decides: no fresh result could make ASHA pass
    costly = gate(_cost(), _cost(900, 50.0), {"deep_coach": _pick("deep_coach", "f")},
                  {"deep_coach": _pick("deep_coach", "a")}, wide)
    assert costly.verdict == WITHOUT and len(costly.undecided) == 1
    no_pick = gate(_cost(), _cost(500, 50.0), {"deep_coach": _pick("deep_coach", "f")},
                   {"deep_coach": None}, wide)
    assert no_pick.verdict == UNDECIDED and "the ASHA race has no pick" in no_pick.undecided[0]


# --- the command line ------------------------------------------------------------------------------


@pytest.fixture
def folders(tmp_path: Path) -> dict[str, Path]:
    """A full and an ASHA search (the ASHA one ran 0.4 of the steps at 0.5 of the CPU), their
    races (deep_coach picked at different settings, candere_coach at the same) and the reruns."""
    full = _search(tmp_path, FULL, steps=15000, cpu=100.0)
    asha = _search(tmp_path, ASHA, steps=6000, cpu=50.0)
    same = {"actor_lr": 0.0002}
    full_race = _race(tmp_path, "race-full", FULL, {"deep_coach": {"actor_lr": 0.0001},
                                                    "candere_coach": same})
    asha_race = _race(tmp_path, "race-asha", ASHA, {"deep_coach": {"actor_lr": 0.0003},
                                                    "candere_coach": same})
    fresh = _fresh(tmp_path, {("deep_coach", "actor_lr=0.0001"): [100.0, 200.0, 960.0, 300.0],
                              ("deep_coach", "actor_lr=0.0003"): [950.0, 1000.0, 400.0, 980.0],
                              ("candere_coach", "actor_lr=0.0002"): [500.0, 900.0, 1000.0, 20.0]})
    empty = tmp_path / "empty"
    empty.mkdir()
    return {"full": full, "asha": asha, "full_race": full_race, "asha_race": asha_race,
            "fresh": fresh, "empty": empty, "out": tmp_path / "out"}


def _argv(f: dict[str, Path], **change: object) -> list[str]:
    values = {key: str(f[key]) for key in ("full", "asha", "full_race", "asha_race", "fresh", "out")}
    values.update({key: str(value) for key, value in change.items()})
    argv = []
    for key in ("full", "asha", "full_race", "asha_race", "fresh", "out"):
        argv += [f"--{key.replace('_', '-')}", values[key]]
    return argv


def test_the_command_writes_the_table_and_prints_the_verdict_in_one_line(folders, capsys):
    assert main(_argv(folders)) == 0
    printed = capsys.readouterr().out
    assert printed == "verdict: use ASHA\n"
    table = pd.read_csv(folders["out"] / "early_stopping.csv")
    assert list(table["algorithm"]) == ["deep_coach", "candere_coach"]  # ALGORITHMS order
    deep = table.set_index("algorithm").loc["deep_coach"]
    assert (deep["n_full"], deep["n_asha"], deep["seeds_asha"]) == (4, 4, "400-403")
    assert deep["mean_full"] == pytest.approx(390.0) and deep["p_asha_above"] == pytest.approx(14 / 16)
    assert deep["label_full"] == "actor_lr=0.0001" and not deep["same_pick"]
    assert deep["steps_full"] == 4 * 15000 and deep["steps_asha"] == 4 * 6000
    assert deep["steps_ratio"] == pytest.approx(0.4) and deep["cpu_ratio"] == pytest.approx(0.5)
    same = table.set_index("algorithm").loc["candere_coach"]
    assert same["same_pick"] and same["p_welch"] == 1.0 and same["p_asha_above"] == 0.5
    text = (folders["out"] / "early_stopping.md").read_text()
    assert "**Verdict: use ASHA.**" in text and "| Deep COACH | `deep_coach-pick` |" in text


def test_a_costly_asha_search_is_named_in_the_verdict_line(folders, capsys, tmp_path):
    asha = _search(tmp_path / "costly", ASHA, steps=12000, cpu=50.0)  # 0.8 of the steps
    race = _race(tmp_path / "costly", "race", ASHA, {"deep_coach": {"actor_lr": 0.0003},
                                                     "candere_coach": {"actor_lr": 0.0002}})
    assert main(_argv(folders, asha=asha, asha_race=race)) == 0
    assert capsys.readouterr().out == ("verdict: search without ASHA | failed: steps: ASHA / full "
                                       "environment steps = 48000 / 60000 = 0.8 > 0.6\n")


@pytest.mark.parametrize("change, message", [
    ({"full": "empty"}, "--full {empty}: not a search folder"),
    ({"asha": "empty"}, "--asha {empty}: not a search folder"),
    ({"asha": "full"}, "--asha {full}: not run with --scheduler asha"),
    ({"full": "asha", "asha": "asha"}, "--full {asha}: run with --scheduler asha"),
    ({"full_race": "empty"}, "--full-race {empty}: no race_table.json"),
    ({"asha_race": "full_race"}, f"--asha-race {{full_race}}: races the search {FULL}, not --asha"),
    ({"fresh": "empty"}, "--fresh: no results found in {empty}"),
])
def test_bad_input_is_one_line_naming_the_value_and_exit_2(folders, capsys, change, message):
    with pytest.raises(SystemExit) as exit_info:
        main(_argv(folders, **{key: folders[value] for key, value in change.items()}))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert message.format(**{key: str(value) for key, value in folders.items()}) in err


@pytest.mark.parametrize("make, message", [
    (lambda root: _search(root, ASHA, noise=0.3), "different panels: candere_coach at noise=0.4 against"),
    (lambda root: _search(root, ASHA, algorithms=("deep_coach",)), "search different algorithms"),
    (lambda root: _search(root, FULL.replace("trials4", "trials8") + "-asha"),
     "ran different --trials: 4 against 8"),
])
def test_two_searches_of_another_panel_algorithms_or_trial_count_are_refused(folders, capsys, tmp_path,
                                                                            make, message):
    with pytest.raises(SystemExit) as exit_info:
        main(_argv(folders, asha=make(tmp_path / "other")))
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and message in err


def test_a_last_frac_outside_0_1_is_refused(folders, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*_argv(folders), "--last-frac", "0"])
    assert exit_info.value.code == 2
    assert "--last-frac 0.0: expected a fraction in (0, 1]" in capsys.readouterr().err
