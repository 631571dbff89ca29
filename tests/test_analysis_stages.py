"""analysis/ by stage: the one number formatter and table helper, the panels a figure draws,
the claims reported as not run with their command, and the studies' registry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.claims.not_run import only_filters, run_command
from analysis.draw.figures import plot_figure
from analysis.draw.labels import panels_with_results
from analysis.report.markdown import interval, number, table
from analysis.scores.curves import aggregate_curves
from analysis.studies.registry import STUDIES
from analysis.synthetic import write_synthetic_experiment
from tune_configs.figures import FIGURES, PURE_RATIO, RETURN


@pytest.mark.parametrize(("value", "text"), [
    (None, "-"), (math.nan, "-"), (math.inf, "-"), (-math.inf, "-"), (np.float64("nan"), "-"),
    (312.4, "312"), (1234.5, "1234"), (-57.2, "-57"), (10.0, "10"), (9.996, "10"),
    (1.234, "1.23"), (0.0123, "0.0123"), (0.95, "0.95"), (0, "0"), (np.int64(7), "7"),
])
def test_one_number_rule_for_every_table(value, text):
    assert number(value) == text


def test_intervals_and_tables():
    assert interval(312.4, 250.1, 371.2) == "312 [250, 371]"
    assert number(800.0, signed=True) == "+800" and number(-0.5, signed=True) == "-0.5"
    assert interval(5.0, math.nan, math.nan) == "5"
    assert interval(math.nan, 1.0, 2.0) == "-"
    text = table(["a", "b|c"], [[1, "x\ny"], ["|", number(0.5)]])
    assert text == "| a | b\\|c |\n|---|---|\n| 1 | x y |\n| \\| | 0.5 |\n"


CARTPOLE = [c for c in FIGURES["fig:all_plot"].conditions() if c["domain"] == "cartpole"]


@pytest.fixture(scope="module")
def cartpole_only(tmp_path_factory) -> Path:
    """fig:all_plot's CartPole conditions alone (the main job), 3 seeds, smoke-free."""
    root = tmp_path_factory.mktemp("main_job")
    write_synthetic_experiment(root / "fig_all_plot-local-only-domain=cartpole", CARTPOLE,
                               steps=tuple(range(1000, 15_001, 1000)))
    return root


def test_a_figure_draws_the_panels_the_results_hold(cartpole_only):
    from analysis.load.results import load_results

    curves = aggregate_curves(load_results([str(cartpole_only)]).wide, (RETURN, PURE_RATIO),
                              n_resamples=20)
    figure = FIGURES["fig:all_plot"]
    held = panels_with_results(figure, curves)
    assert [p.fixed["domain"] for p in held] == ["cartpole", "cartpole"]
    _, axes = plot_figure(figure, curves, panels=held)
    assert len(axes) == 2
    assert all(line.get_xdata().size for ax in axes for line in ax.get_lines()[:1])
    # a figure the curves hold nothing of is drawn whole
    assert len(panels_with_results(FIGURES["fig:exp1"], curves)) == len(FIGURES["fig:exp1"].panels)


def test_the_command_of_conditions_not_run_filters_to_them():
    absent = [c for c in FIGURES["fig:all_plot"].conditions() if c["domain"] == "doorkey"
              and c["algorithm"] != "candere_coach_no_ar"]
    assert only_filters("fig:all_plot", absent) == [
        "domain=doorkey", "algorithm=candere_coach,deep_coach,deep_coach_preload"]
    assert run_command("fig:all_plot", absent, "local") == (
        "python -m candere.tune fig:all_plot --preset local --only domain=doorkey "
        "--only algorithm=candere_coach,deep_coach,deep_coach_preload")


def test_the_main_job_reports_claims_not_run_with_their_command(cartpole_only, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([str(cartpole_only), "--out", str(out), "--n-resamples", "20",
                 "--formats", "png", "--labels", "fig:all_plot"]) == 0  # as scripts/main.sh
    line = capsys.readouterr().out
    claims = pd.read_csv(out / "claims.csv")
    not_run = {"dk_candere", "ll30_success", "ll40_best_below", "candere_always_best"}
    assert set(claims.loc[claims["status"] == "missing", "id"]) == not_run  # the CSV keeps it
    assert "4 not run" in line and "missing" not in line.split("claims of these figures:")[1]
    report = (out / "report.md").read_text()
    assert report.count("⬛ not run") == 4 and "missing: 0, not run: 4" in report
    assert ("`python -m candere.tune fig:all_plot --preset local --only domain=doorkey "
            "--only algorithm=candere_coach,deep_coach,deep_coach_preload`") in report
    assert "--only domain=doorkey,lunarlander`" in report  # candere_always_best
    # the studies that need other results did not run: no reading variant, no learner beyond
    # the paper, no trial that names its actor size (the size ladder's rungs)
    assert not (out / "reading_study.md").exists() and not (out / "beyond.png").exists()
    assert not (out / "size_ladder.md").exists() and not (out / "size_ladder.csv").exists()
    assert (out / "fig_all_plot_profiles.png").exists() and (out / "teacher_information.csv").exists()


def test_every_study_says_what_it_needs():
    names = [s.name for s in STUDIES]
    assert len(set(names)) == len(names)
    assert all(s.needs and callable(s.holds) and callable(s.run) for s in STUDIES)
