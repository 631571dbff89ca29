"""analysis/: loading with Tune's quirks, hand-checkable statistics, figures, summary, CLI.

Every test writes its own small fake Tune results into ``tmp_path`` (no committed data).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.claims.checks import ClaimData, check_claims, outperforms
from analysis.claims.paper import paper_claims
from analysis.claims.summary import summary_comparisons, summary_table, verdict
from analysis.draw.figures import ALGORITHM_COLORS, FIGURE_FUNCTIONS
from analysis.draw.labels import paper_figure_labels
from analysis.load.results import NoResultsError, load_results, select_condition
from analysis.scores.curves import aggregate_curves
from analysis.scores.per_seed import final_performance
from analysis.scores.stats import bootstrap_ci, iqm
from analysis.synthetic import write_experiment_files, write_trial
from candere.metrics import METRICS
from tune_configs.figures import FIGURES, SUMMARY_BASELINES, SUMMARY_VARIANTS

STEPS = list(range(100, 1001, 100))
"""Ten reports per trial: the final 10% window is the last report only (step 1000)."""


def rows_for(values: list[float], pure: float = math.nan) -> list[dict]:
    """One report per step of :data:`STEPS` with ``eval/return_mean`` from ``values``."""
    rows = []
    for step, value in zip(STEPS, values, strict=True):
        row = {key: math.nan for key in METRICS}
        row.update({"env/steps": step, "eval/return_mean": float(value),
                    "filter/pure_ratio": pure})
        rows.append(row)
    return rows


def summary_panel_conditions(domain: str = "doorkey", noise: float = 0.3) -> dict[str, dict]:
    """``{algorithm: condition}`` of the tab:summary panel for one domain and noise."""
    panel = next(p for p in FIGURES["tab:summary"].panels
                 if p.fixed["domain"] == domain and p.fixed["noise"] == noise)
    return {c["algorithm"]: c for c in panel.conditions()}


def config_of(condition: dict, seed: int) -> dict:
    return {**condition, "seed": seed, "steps": STEPS[-1], "eval_every": 100,
            "actor_hidden": [64, 64]}


def write_summary_experiment(root: Path, effect: float, name: str = "summary") -> Path:
    """DoorKey 30%: baselines end at 0.1-0.2, the variants at that plus ``effect``."""
    exp = root / name
    write_experiment_files(exp)
    index = 0
    for algorithm, condition in summary_panel_conditions().items():
        lift = effect if algorithm in SUMMARY_VARIANTS else 0.0
        for seed, base in enumerate((0.10, 0.15, 0.20)):
            write_trial(exp, index, config_of(condition, seed), rows_for([base + lift] * 10))
            index += 1
    return exp


@pytest.fixture
def messy_root(tmp_path: Path) -> Path:
    """A storage root with two experiments and every quirk the loader must survive."""
    root = tmp_path / "storage"
    exp = root / "exp_a"
    write_experiment_files(exp, dates=("2026-12-12_19-30-00", "2026-12-12_21-00-00"))
    cond = FIGURES["fig:exp1"].panels[1].conditions()[0]  # Deep COACH, 0% noise, budget 1000
    finals = (100.0, 200.0, 600.0)
    for seed, final in enumerate(finals):
        rows = rows_for([final / 2] * 9 + [final])
        extra: list[str] = []
        if seed == 0:  # resumed: iteration 10 reported twice, the last one wins
            stale = {**rows[-1], "eval/return_mean": -5.0}
            rows = rows[:-1] + [stale] + [{**rows[-1], "training_iteration": 10}]
        if seed == 1:  # crash mid-write
            extra = ['{"env/steps": 1100, "eval/return_mean": 12']
        write_trial(exp, seed, config_of(cond, seed), rows, trial_id=f"aaaaa_0000{seed}",
                    extra_lines=extra)
    # the same trial in a second folder with fewer iterations: ignored
    write_trial(exp, 0, config_of(cond, 0), rows_for([1.0] * 10)[:4], trial_id="aaaaa_00000",
                date="2026-12-12_21-00-00")
    # a trial whose metrics are all NaN
    nan_cond = FIGURES["fig:exp1"].panels[1].conditions()[1]
    write_trial(exp, 7, config_of(nan_cond, 0), rows_for([math.nan] * 10),
                trial_id="aaaaa_00007")
    # a trial that has not reported yet
    folder = write_trial(exp, 8, config_of(nan_cond, 1), [], trial_id="aaaaa_00008")
    (folder / "result.json").unlink()
    # the same condition + seed in another experiment, shorter: counted once (exp_a wins)
    exp_b = root / "exp_b"
    write_experiment_files(exp_b)
    write_trial(exp_b, 0, config_of(cond, 2), rows_for([999.0] * 10)[:5], trial_id="bbbbb_00000")
    # an experiment folder with nothing in it yet
    write_experiment_files(root / "exp_empty")
    return root


# --- loading ---------------------------------------------------------------------------------


def test_equal_copies_of_a_seed_in_two_experiments_give_no_difference_warning(tmp_path: Path) -> None:
    cond = FIGURES["fig:exp1"].panels[1].conditions()[0]
    rows = rows_for([10.0 * i for i in range(10)])
    for name, count in (("exp_a", 10), ("exp_b", 6)):
        write_experiment_files(tmp_path / name)
        timed = [{**row, "time/steps_per_second": 100.0 + count} for row in rows[:count]]
        write_trial(tmp_path / name, 0, config_of(cond, 0), timed, trial_id=f"{name}_0")
    results = load_results([str(tmp_path / "exp_a"), str(tmp_path / "exp_b")])
    assert (results.trials["status"] == "duplicate seed").sum() == 1
    assert not [w for w in results.warnings if "common steps differ" in w]  # time/* may differ
    # one value changed at one common step: the copy is reported
    changed = [dict(row) for row in rows[:6]]
    changed[3]["filter/pure_ratio"] = 0.5
    write_trial(tmp_path / "exp_b", 0, config_of(cond, 0), changed, trial_id="exp_b_0")
    results = load_results([str(tmp_path / "exp_a"), str(tmp_path / "exp_b")])
    differ = [w for w in results.warnings if "common steps differ" in w]
    assert len(differ) == 1
    assert "1 of" in differ[0] and "filter/pure_ratio at step 400: 0.5 here, nan counted" in differ[0]


def test_load_applies_dedup_rules_and_reports_bad_files(messy_root: Path) -> None:
    results = load_results(str(messy_root))
    wide = results.wide
    assert not wide.duplicated(["trial_id", "training_iteration"]).any()
    # duplicated iteration: last report kept
    seed0 = wide[wide["trial_id"] == "aaaaa_00000"]
    assert len(seed0) == 10
    assert seed0.loc[seed0["training_iteration"] == 10, "eval/return_mean"].item() == 100.0
    # duplicate trial folder and duplicate condition+seed each counted once
    status = results.trials.set_index("path")["status"]
    assert (status == "duplicate trial").sum() == 1
    assert (status == "duplicate seed").sum() == 1
    assert set(wide["experiment"]) == {"exp_a"}
    assert sorted(wide.loc[wide["algorithm"] == "deep_coach", "seed"].unique()) == [0, 1, 2]
    # truncated line skipped, the rest of that trial kept
    assert len(wide[wide["trial_id"] == "aaaaa_00001"]) == 10
    text = "\n".join(results.warnings)
    assert "aaaaa_00001" in text and "result.json: last line is not valid JSON" in text
    assert "aaaaa_00007_7" in text and "eval/return_mean is NaN (or absent) in every row" in text
    assert "no result rows yet" in text and "exp_empty" in text
    # exp_b's copy of seed 2 reports 999 where exp_a's reports 300: a warning names both
    differ = [w for w in results.warnings if "common steps differ" in w]
    assert len(differ) == 1 and "exp_b" in differ[0].split(":")[0] and "exp_a" in differ[0]
    assert "5 of" in differ[0] and "eval/return_mean at step 100: 999 here, 300 counted" in differ[0]
    # tidy long frame
    long = results.long
    assert list(long.columns) == ["experiment", "trial_id", "domain", "algorithm", "noise",
                                  "budget", "pretrain_size", "pretrain_noise", "variant", "overrides", "seed",
                                  "step", "metric", "value"]
    # results written before variants existed ran the defaults
    assert set(long["variant"]) == {"default"}
    assert long["value"].notna().all()


def test_budget_none_matches_unlimited(messy_root: Path) -> None:
    wide = load_results(str(messy_root)).wide
    limited = FIGURES["fig:exp1"].panels[1].conditions()[0]
    assert len(select_condition(wide, limited)) == 30
    assert select_condition(wide, {**limited, "budget": None}).empty


def test_no_results_raise_and_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    write_experiment_files(tmp_path / "exp")
    with pytest.raises(NoResultsError, match="no trial folders"):
        load_results(str(tmp_path / "exp"))
    assert main([str(tmp_path / "exp"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no results found" in err


# --- statistics ------------------------------------------------------------------------------


def test_hand_checkable_aggregates(messy_root: Path) -> None:
    wide = load_results(str(messy_root)).wide
    curves = aggregate_curves(wide, ["eval/return_mean"], n_resamples=200)
    cond = FIGURES["fig:exp1"].panels[1].conditions()[0]
    last = select_condition(curves, cond).set_index("step").loc[1000]
    assert last["n_seeds"] == 3
    assert last["mean"] == pytest.approx(300.0)  # (100 + 200 + 600) / 3
    assert last["iqm"] == pytest.approx(300.0)  # n = 3: nothing trimmed
    assert last["mean_low"] <= 300.0 <= last["mean_high"]
    finals = final_performance(wide)
    got = select_condition(finals, cond).sort_values("seed")["final"].tolist()
    assert got == [100.0, 200.0, 600.0]


def test_iqm_and_bootstrap_edge_cases() -> None:
    assert iqm(np.array([1.0, 2.0, 3.0, 10.0])) == pytest.approx(2.5)  # mean of 2 and 3
    assert iqm(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])) == pytest.approx(3.5)
    point, low, high = bootstrap_ci(np.array([[5.0]]))
    assert point[0] == 5.0 and math.isnan(low[0]) and math.isnan(high[0])
    point, low, high = bootstrap_ci(np.array([[7.0, 7.0, 7.0]]), "iqm")
    assert (point[0], low[0], high[0]) == (7.0, 7.0, 7.0)
    data = np.array([[1.0, 5.0, 9.0, 2.0], [3.0, 3.0, 4.0, 8.0]])
    first, second = bootstrap_ci(data, n_resamples=300), bootstrap_ci(data, n_resamples=300)
    np.testing.assert_array_equal(first[1], second[1])  # fixed seed: reproducible
    assert np.all(first[1] <= first[0]) and np.all(first[0] <= first[2])


def test_smoothing_is_a_rolling_mean_and_off_by_default(messy_root: Path) -> None:
    wide = load_results(str(messy_root)).wide
    cond = FIGURES["fig:exp1"].panels[1].conditions()[0]
    raw = select_condition(aggregate_curves(wide, n_resamples=50), cond).set_index("step")
    smooth = select_condition(aggregate_curves(wide, smooth=2, n_resamples=50), cond)
    smooth = smooth.set_index("step")
    assert raw.loc[1000, "mean"] == pytest.approx(300.0)
    # per seed (final/2 + final)/2 -> mean 0.75 * 300
    assert smooth.loc[1000, "mean"] == pytest.approx(225.0)


# --- summary and claims ----------------------------------------------------------------------


def test_summary_verdict_flips_when_effect_removed(tmp_path: Path) -> None:
    for effect, expected in ((0.5, "Outperform with pretrain size 12"),
                             (0.0, "Fail with pretrain size 12")):
        exp = write_summary_experiment(tmp_path / f"e{effect}", effect)
        finals = final_performance(load_results(str(exp)).wide)
        table = summary_table(summary_comparisons(finals))
        cells = table[(table["domain"] == "doorkey") & (table["noise"] == 0.3)]
        assert set(cells["ours"]) == {expected}
        other = table[table["domain"] == "cartpole"]
        assert set(other["ours"]) == {"missing"}


def test_verdict_rule() -> None:
    assert verdict({20: "fail", 25: "outperform", 30: "outperform"})[0] == (
        "Outperform with pretrain size 25")
    assert verdict({20: "fail", 25: "fail"})[0] == "Fail with pretrain size 25"
    assert verdict({20: "fail", 25: "missing"}) == ("missing", "no data for size 25")


def test_claims_are_decided_from_data(tmp_path: Path) -> None:
    exp = write_summary_experiment(tmp_path, effect=0.5)
    data = ClaimData(load_results(str(exp)).wide)
    conds = summary_panel_conditions()
    check = outperforms(conds["candere_coach"], [conds[b] for b in SUMMARY_BASELINES])
    assert check(data).status == "supported"
    check = outperforms(conds["deep_coach"], [conds["candere_coach"]])
    assert check(data).status == "contradicted"
    # A condition against itself: significant in neither direction.
    check = outperforms(conds["deep_coach"], [conds["deep_coach"]])
    assert check(data).status == "inconclusive"
    table = check_claims(paper_claims(), data)
    assert set(table["status"]) <= {"supported", "contradicted", "inconclusive", "missing"}
    assert (table.set_index("id").loc["cp30_candere", "status"]) == "missing"


# --- figures, report, command line -----------------------------------------------------------


def test_every_figure_has_an_entry_point_and_fixed_colours() -> None:
    assert list(FIGURE_FUNCTIONS) == paper_figure_labels()
    curves = pd.DataFrame({
        "domain": "cartpole", "algorithm": ["candere_coach", "deep_coach"], "noise": 0.3,
        "budget": 1000.0, "pretrain_size": 30, "pretrain_noise": 0.0, "variant": "default",
        "metric": "eval/return_mean", "step": 100, "n_seeds": 1, "mean": [1.0, 2.0],
        "mean_low": math.nan, "mean_high": math.nan, "iqm": [1.0, 2.0], "iqm_low": math.nan,
        "iqm_high": math.nan,
    })
    for label in ("fig:all_plot", "fig:n20"):
        fig, axes = FIGURE_FUNCTIONS[label](curves)
        names = {ln.get_label().split(" (n")[0].split(": no results")[0]: ln.get_color()
                 for ln in axes[0].get_lines()}
        assert names["Deep COACH"] == ALGORITHM_COLORS["deep_coach"]
        assert names["CANDERE-COACH"] == ALGORITHM_COLORS["candere_coach"]
        assert "no results" in [t.get_text() for t in axes[1].texts]  # Door Key: empty panel


@pytest.mark.integration
def test_command_writes_every_figure_table_and_report(messy_root: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    write_summary_experiment(messy_root, effect=0.5)
    shutil.copytree(messy_root / "summary", tmp_path / "extra" / "summary")
    out = tmp_path / "out"
    code = main([str(messy_root), str(tmp_path / "extra"), "--out", str(out),
                 "--n-resamples", "100", "--formats", "png", "--labels", "all"])
    assert code == 0
    captured = capsys.readouterr()
    assert "not valid JSON" in captured.err
    for label in paper_figure_labels():
        png = out / f"{label.replace(':', '_')}.png"
        assert png.exists() and png.stat().st_size > 1000, png
    report = (out / "report.md").read_text()
    assert "fig_all_plot.png" in report and "summary.tex" in report
    assert "result.json: last line is not valid JSON" in report
    assert "Outperform with pretrain size 12" in (out / "summary.md").read_text()
    assert "\\checkmark" in (out / "summary.tex").read_text()
    claims = pd.read_csv(out / "claims.csv")
    assert len(claims) == len(paper_claims())
    from analysis.claims.beside import CLAIM_COLUMNS

    assert list(claims.columns) == ["id", "source", "text", "status", "evidence", *CLAIM_COLUMNS]
    assert (out / "claim_tests.csv").exists() and (out / "fig_all_plot_profiles.png").exists()
    assert "Beside the rule" in report and "fig_all_plot_profiles.png" in report
    coverage = pd.read_csv(out / "coverage.csv")
    nan_row = coverage[(coverage["algorithm"] == "deep_coach") & (coverage["noise"] == 0.1)]
    assert nan_row[["seeds_found", "seeds_expected"]].values.tolist() == [[1, 3]]
    assert nan_row["missing_seeds"].astype(str).tolist() == ["1, 2"]


def test_an_experiment_that_mixes_code_versions_is_warned_about() -> None:
    from analysis.load.dedup import mixed_commit_warnings

    trials = pd.DataFrame({"experiment": ["a", "a", "b", "b"],
                           "commits": [["c1" * 20], ["c1" * 20, "c2" * 20], ["c3" * 20], []]})
    warnings = mixed_commit_warnings(trials)
    assert len(warnings) == 1
    assert warnings[0].startswith("experiment a mixes 2 versions of the code (c1c1c1c1c1c1, c2c2c2c2c2c2)")



def test_report_names_folders_under_the_working_directory_relative_to_it(tmp_path: Path,
                                                                         monkeypatch) -> None:
    """A committed report names ``results/...``, not one machine's folders."""
    from analysis.report.document import relative_to_cwd

    monkeypatch.chdir(tmp_path)
    inside = f"{tmp_path.resolve()}/results/exp/trial_a: same condition and seed as " \
             f"{tmp_path.resolve()}/results/other/trial_b"
    assert relative_to_cwd(inside) == ("results/exp/trial_a: same condition and seed as "
                                       "results/other/trial_b")
    assert relative_to_cwd("/elsewhere/results/x") == "/elsewhere/results/x"


def write_horizon(experiment: Path, horizon: int, final: float) -> None:
    """fig:all_plot's CartPole 40 % Deep COACH, seeds 0-2, planned for ``horizon`` steps:
    ten reports, every one at ``final``."""
    condition = next(c for c in FIGURES["fig:all_plot"].panels[3].conditions()
                     if c["algorithm"] == "deep_coach")
    write_experiment_files(experiment)
    for seed in range(3):
        rows = []
        for step in range(horizon // 10, horizon + 1, horizon // 10):
            row = {key: math.nan for key in METRICS}
            row.update({"env/steps": step, "eval/return_mean": final})
            rows.append(row)
        config = {**condition, "seed": seed, "steps": horizon, "eval_every": horizon // 10,
                  "actor_hidden": [64, 64], "batch_size": 64}
        write_trial(experiment, seed, config, rows, trial_id=f"{experiment.name}_{seed}")


@pytest.mark.integration
def test_two_horizons_of_one_seed_are_two_runs_and_the_report_takes_one(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # The same condition and seeds at the smoke horizon (300 steps) and the local one (15k):
    # neither copy replaces the other, the report refuses to pool them, --preset picks one,
    # and the size ladder keeps both rungs.
    write_horizon(tmp_path / "short", 300, 100.0)
    write_horizon(tmp_path / "long", 15_000, 900.0)
    paths = [str(tmp_path / "short"), str(tmp_path / "long")]
    results = load_results(paths)
    assert list(results.trials["status"]) == ["used"] * 6
    out = tmp_path / "out"
    assert main([*paths, "--out", str(out), "--formats", "png"]) == 2
    error = capsys.readouterr().err
    assert "several horizons (cartpole 300, 15000 steps)" in error and "--preset" in error
    assert not out.exists()
    assert main([*paths, "--out", str(out), "--formats", "png", "--preset", "local"]) == 0
    finals = pd.read_csv(out / "final_returns.csv")
    assert list(finals["final"]) == [900.0] * 3
    ladder = pd.read_csv(out / "size_ladder.csv")
    assert sorted(zip(ladder["steps"], ladder["mean"], strict=True)) == [(300, 100.0), (15000, 900.0)]
    found = pd.read_csv(out / "coverage.csv")  # one row per horizon, each complete
    assert sorted(zip(found["target_steps"], found["seeds_found"], found["max_last_step"],
                      strict=True)) == [(300, 3, 300.0), (15000, 3, 15000.0)]
    assert "2 of 2 conditions have every expected seed" in (out / "report.md").read_text()
    assert main([*paths, "--out", str(out), "--preset", "paper"]) == 2
    assert "--preset paper: no trial at its horizons" in capsys.readouterr().err


def test_the_preset_choices_are_the_presets() -> None:
    from analysis.__main__ import build_parser
    from tune_configs.presets import presets

    action = next(a for a in build_parser()._actions if a.dest == "preset")
    assert tuple(action.choices) == tuple(presets())


@pytest.mark.integration
def test_the_report_counts_trials_cut_off_before_their_planned_steps(tmp_path: Path) -> None:
    # The DoorKey panel's finished trials and one that stopped at step 500 of 1000: the report
    # says so and which outputs leave it out; the same grid without it gets no such note.
    from analysis.pipeline import run_analysis
    from analysis.settings import Settings

    settings = Settings(formats=("png",), n_resamples=100, labels=())
    whole = write_summary_experiment(tmp_path, effect=0.5, name="whole")
    run_analysis([str(whole)], tmp_path / "out_whole", settings)
    assert "planned step" not in (tmp_path / "out_whole" / "report.md").read_text()
    cut = write_summary_experiment(tmp_path, effect=0.5, name="cut")
    condition = next(iter(summary_panel_conditions().values()))
    write_trial(cut, 99, config_of(condition, 3), rows_for([0.9] * 10)[:5])
    run_analysis([str(cut)], tmp_path / "out_cut", settings)
    report = (tmp_path / "out_cut" / "report.md").read_text()
    n = len(load_results([str(cut)]).trials)
    assert f"1 of {n} trials have not run every planned step" in report
    assert ("own last 10% of steps; the size ladder, reading study and teacher information "
            "leave them out") in report
