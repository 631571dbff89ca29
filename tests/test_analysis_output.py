"""What ``python -m analysis`` shows a newcomer: only the figures the results hold, honest
axes and bands, smoke runs marked, claims that say why they are missing, one warning per bad
file, and bad input that creates nothing."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.claims.checks import ClaimData, check_claims
from analysis.claims.paper import paper_claims
from analysis.draw.figures import (
    FIGURE_FUNCTIONS,
    hue_colors,
    ordered_color,
    plot_figure,
)
from analysis.draw.labels import labels_with_results
from analysis.draw.redraw import main as redraw_main
from analysis.draw.redraw import read_curves
from analysis.load.results import load_results
from analysis.synthetic import write_experiment_files, write_trial
from candere.metrics import METRICS
from tune_configs.figures import FIGURES, NOISES
from tune_configs.variants import DEFAULT_VARIANT

STEPS = (100, 200, 300)


def _rows(values) -> list[dict]:
    rows = []
    for step, value in zip(STEPS, values, strict=True):
        row = {key: math.nan for key in METRICS}
        row.update({"env/steps": step, "eval/return_mean": float(value)})
        rows.append(row)
    return rows


def _exp1_experiment(root: Path, name: str, seeds=(0,), value=lambda noise, seed: 9.0) -> Path:
    """fig:exp1's ten conditions, each with ``seeds``; a constant return per trial."""
    exp = root / name
    write_experiment_files(exp)
    index = 0
    for panel in FIGURES["fig:exp1"].panels:
        for condition in panel.conditions():
            for seed in seeds:
                config = {**condition, "seed": seed, "steps": STEPS[-1], "eval_every": 100}
                write_trial(exp, index, config, _rows([value(condition["noise"], seed)] * 3))
                index += 1
    return exp


def _curves(values: dict[float, float], n_seeds: int = 1, domain: str = "cartpole",
            budget: float = math.nan) -> pd.DataFrame:
    """A curve frame of Deep COACH at the given noise levels (constant ``values``)."""
    rows = []
    for noise, value in values.items():
        for step in STEPS:
            band = math.nan if n_seeds < 2 else 0.0
            rows.append({"domain": domain, "algorithm": "deep_coach", "noise": noise,
                         "budget": budget, "pretrain_size": 0, "pretrain_noise": 0.0,
                         "variant": DEFAULT_VARIANT,
                         "metric": "eval/return_mean", "step": step, "n_seeds": n_seeds,
                         "mean": value, "mean_low": value - band, "mean_high": value + band,
                         "iqm": value, "iqm_low": value - band, "iqm_high": value + band})
    return pd.DataFrame(rows)


@pytest.mark.integration
def test_smoke_job_draws_its_one_figure_marked_and_claims_missing_too_few_seeds(tmp_path, capsys):
    exp = _exp1_experiment(tmp_path / "results", "fig_exp1-smoke")
    out = tmp_path / "figures"
    assert main([str(exp), "--out", str(out), "--formats", "png", "--n-resamples", "50"]) == 0
    printed = capsys.readouterr().out
    # not 17 figures: its one, and the return against teacher bits that every analysis draws
    assert sorted(p.name for p in out.glob("*.png")) == ["fig_exp1.png", "teacher_information.png"]
    assert "figures: 1 (fig:exp1); claims of these figures: 5 missing: too few seeds" in printed
    assert "smoke runs are not results" in printed and "0/0" not in printed
    claims = pd.read_csv(out / "claims.csv")
    assert set(claims["source"]) == {"fig:exp1"}
    assert (claims["status"] == "missing").all()
    assert claims["evidence"].str.contains("too few seeds").all()
    assert not claims["evidence"].str.contains("nan").any()


@pytest.mark.integration
def test_labels_option_names_the_figures(tmp_path, capsys):
    exp = _exp1_experiment(tmp_path / "results", "fig_exp1-local")
    out = tmp_path / "figures"
    assert main([str(exp), "--out", str(out), "--formats", "png", "--n-resamples", "50",
                 "--labels", "fig_exp1,fig:budget_study"]) == 0
    assert sorted(p.name for p in out.glob("fig_*.png")) == ["fig_budget_study.png", "fig_exp1.png"]
    assert "smoke" not in capsys.readouterr().out
    assert labels_with_results(pd.read_csv(out / "curves.csv")) == ["fig:exp1"]


@pytest.mark.integration
def test_one_seed_noise_claims_are_missing_not_inconclusive(tmp_path):
    exp = _exp1_experiment(tmp_path, "exp", value=lambda noise, seed: 9.0)
    data = ClaimData(load_results(str(exp)).wide)
    claims = check_claims([c for c in paper_claims() if c.id.startswith("exp1_noise")], data)
    assert list(claims["status"]) == ["missing", "missing"]
    assert claims["evidence"].str.startswith("too few seeds").all()
    # with three seeds the same check is decided (here: scores fall with noise)
    exp3 = _exp1_experiment(tmp_path, "exp3", seeds=(0, 1, 2),
                            value=lambda noise, seed: 1000 - 2000 * noise + seed)
    data = ClaimData(load_results(str(exp3)).wide)
    claims = check_claims([c for c in paper_claims() if c.id.startswith("exp1_noise")], data)
    assert list(claims["status"]) == ["supported", "supported"]


@pytest.mark.integration
def test_return_axis_spans_the_domains_range_unless_asked():
    curves = _curves(dict.fromkeys(NOISES, 9.0))
    fig, axes = FIGURE_FUNCTIONS["fig:exp1"](curves)
    low, high = axes[0].get_ylim()
    assert low <= 0 and 1000 <= high <= 1050
    fig, axes = FIGURE_FUNCTIONS["fig:exp1"](curves, y_range="data")
    low, high = axes[0].get_ylim()
    assert 8 < low < 9 < high < 10
    lunar = _curves({0.0: -150.0, 0.4: -100.0}, domain="lunarlander")
    fig, axes = FIGURE_FUNCTIONS["fig:exp1_ll"](lunar)
    assert axes[0].get_ylim()[1] > 200  # the success line is in view
    assert any(t.get_text() == "success 200" for t in axes[0].texts)


def test_one_seed_curves_say_no_band_and_coinciding_curves_are_named():
    fig, axes = FIGURE_FUNCTIONS["fig:exp1"](_curves(dict.fromkeys(NOISES, 9.0)))
    labels = [line.get_label() for line in axes[0].get_lines() if line.get_label()[0] != "_"]
    assert labels == [f"{n:.0%} (n = 1: no band)" for n in NOISES]
    notes = " ".join(t.get_text() for t in axes[0].texts).replace("\n", " ")
    assert "0%, 10%, 20%, 30%, 40%: identical curves" in notes
    fig, axes = FIGURE_FUNCTIONS["fig:exp1"](_curves({0.0: 9.0, 0.1: 50.0}, n_seeds=3))
    labels = [line.get_label() for line in axes[0].get_lines()]
    assert "0% (n=3)" in labels and not any("identical" in t.get_text() for t in axes[0].texts)


def test_a_smoke_note_is_written_on_the_figure():
    fig, _ = plot_figure(FIGURES["fig:exp1"], _curves({0.0: 9.0}), note="Smoke preset: not results")
    texts = [t.get_text() for t in fig.texts] + [fig._suptitle.get_text()]
    assert any("SMOKE RUN: NOT A RESULT" in t for t in texts)
    assert any("Smoke preset: not results" in t for t in texts)
    fig, _ = plot_figure(FIGURES["fig:exp1"], _curves({0.0: 9.0}))
    assert not any("SMOKE" in t.get_text() for t in fig.texts)


def test_ordered_conditions_have_distinct_ordered_colours_fixed_across_figures():
    colours = [ordered_color("noise", n) for n in NOISES]
    for a, b in itertools.pairwise(colours):
        assert np.abs(np.subtract(a[:3], b[:3])).sum() > 0.3, (a, b)  # neighbours differ
    lightness = [np.mean(mcolors.to_rgb(c)) for c in colours]
    assert lightness == sorted(lightness)  # ordered: dark (0 %) to light (40 %)
    # 20 % noise has one colour in every figure that varies noise
    by_figure = [dict(zip(p.hue_values, hue_colors(p), strict=True))
                 for f in FIGURES.values() for p in f.panels if p.hue == "noise"]
    assert len({tuple(d[0.2]) for d in by_figure if 0.2 in d}) == 1


def test_one_random_bytes_result_file_is_one_warning(tmp_path):
    exp = _exp1_experiment(tmp_path, "exp")
    bad = sorted(exp.glob("CandereTrainable_*"))[0] / "result.json"
    rng = np.random.default_rng(0)
    bad.write_bytes(bytes(rng.integers(0, 256, 4000, dtype=np.uint8)) + b"\n" * 56)
    (bad.parent / "progress.csv").unlink()  # candere's trials write none (docs/orchestration.md)
    results = load_results(str(exp))
    about = [w for w in results.warnings if str(bad.parent) in w]
    assert len(about) == 1 and "not a JSON-lines result file" in about[0], about
    assert results.wide["trial_id"].nunique() == 9


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--labels", "fig:nope"], "--labels: unknown figure label 'fig:nope'; known: all, fig:exp1"),
        (["--last-frac", "0"], r"--last-frac 0.0: expected a fraction in \(0, 1\]"),
        (["--formats", "gif"], "--formats 'gif': expected comma-separated formats from png, pdf"),
        (["--smooth", "0"], "--smooth 0: expected an integer >= 1"),
        (["--y-range", "tight"], "argument --y-range: invalid choice: 'tight'"),
    ],
)
def test_bad_options_exit_2_in_one_line_and_create_nothing(tmp_path, capsys, argv, message):
    exp = _exp1_experiment(tmp_path / "results", "exp")
    out = tmp_path / "figures"
    with pytest.raises(SystemExit) as exit_info:
        main([str(exp), "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert re.search(message, err), err
    assert not out.exists()


def test_no_results_exit_2_and_create_no_out_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "figures"
    assert main([str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no results found" in capsys.readouterr().err
    assert not out.exists()
    afile = tmp_path / "a_file"
    afile.write_text("x")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "empty"), "--out", str(afile)])
    assert "--out" in capsys.readouterr().err and afile.read_text() == "x"


@pytest.mark.integration
def test_redraw_from_curves_csv_draws_the_same_curves(tmp_path, capsys):
    exp = _exp1_experiment(tmp_path / "results", "exp", seeds=(0, 1),
                           value=lambda noise, seed: 500 * (1 - noise) + seed)
    out = tmp_path / "full"
    assert main([str(exp), "--out", str(out), "--formats", "png", "--n-resamples", "50"]) == 0
    again = tmp_path / "again"
    assert redraw_main([str(out / "curves.csv"), "--out", str(again), "--formats", "png"]) == 0
    assert sorted(p.name for p in again.iterdir()) == ["fig_exp1.png"]
    curves = read_curves(out / "curves.csv")
    _, axes = FIGURE_FUNCTIONS["fig:exp1"](curves)
    top = next(line for line in axes[0].get_lines() if line.get_label().startswith("0% "))
    assert list(top.get_ydata()) == [500.5] * 3  # the mean of seeds 0 and 1
    old = tmp_path / "old_curves.csv"  # written before the variant key existed (docs/results)
    pd.read_csv(out / "curves.csv").drop(columns="variant").to_csv(old, index=False)
    assert read_curves(old)["variant"].eq(DEFAULT_VARIANT).all()
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit) as exit_info:
        redraw_main([str(tmp_path / "bad.csv"), "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2 and "not a curves.csv" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
