"""One home for every fact: algorithms and domains are described once and read everywhere.

The algorithm records (label, colour) live in ``candere.algorithms``; the domain records
(label, returns, run defaults) in ``candere.environments.domains``. These tests check that every record is
complete, that the figures, runs and analysis read those records instead of keeping copies,
and that no module starts a new per-domain or per-algorithm table unnoticed.
"""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from analysis import synthetic
from analysis.claims import summary
from analysis.draw import figures as analysis_figures
from candere import config
from candere.algorithms import ALGORITHM_COLORS, ALGORITHM_LABELS, ALGORITHMS
from candere.config import RunConfig
from candere.environments import domains
from candere.environments.domains import (
    Domain,
    DomainDefaults,
    Expert,
    domain_names,
    get_domain,
    register_domain,
    uniform_box_sampler,
)
from tests.import_probe import run_fresh
from tune_configs import figures as tune_figures

ROOT = Path(__file__).resolve().parents[1]
PAPER_DOMAINS = ("cartpole", "doorkey", "lunarlander")


# --- algorithms -------------------------------------------------------------------------------


def test_every_algorithm_has_a_label_and_a_colour():
    labels = [spec.label for spec in ALGORITHMS.values()]
    colors = [spec.color for spec in ALGORITHMS.values()]
    assert all(labels) and len(set(labels)) == len(ALGORITHMS)
    assert all(re.fullmatch(r"#[0-9a-f]{6}", c) for c in colors) and len(set(colors)) == len(ALGORITHMS)
    assert ALGORITHM_LABELS == {name: spec.label for name, spec in ALGORITHMS.items()}
    assert ALGORITHM_COLORS == {name: spec.color for name, spec in ALGORITHMS.items()}


def test_a_new_algorithm_cannot_leave_out_its_label_or_colour():
    with pytest.raises(TypeError, match="label"):
        ALGORITHMS["deep_coach"].__class__("coach", color="#000000")  # type: ignore[call-arg]


def test_figures_and_analysis_read_the_algorithm_records():
    assert tune_figures.ALGORITHM_LABELS is ALGORITHM_LABELS
    assert analysis_figures.ALGORITHM_COLORS is ALGORITHM_COLORS
    panel = tune_figures.Panel("all", {"domain": "cartpole"}, "algorithm", tuple(ALGORITHMS))
    assert analysis_figures.hue_colors(panel) == [spec.color for spec in ALGORITHMS.values()]
    assert [analysis_figures.hue_label("algorithm", a) for a in ALGORITHMS] == [
        spec.label for spec in ALGORITHMS.values()]
    assert set(synthetic.SKILL) == set(ALGORITHMS)


def test_every_figure_draws_registered_algorithms_and_domains():
    for figure in tune_figures.FIGURES.values():
        for condition in figure.conditions():
            assert condition["algorithm"] in ALGORITHMS, (figure.label, condition)
            assert condition["domain"] in PAPER_DOMAINS, (figure.label, condition)


# --- domains ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PAPER_DOMAINS)
def test_every_domain_default_is_read_from_its_record(name):
    domain = get_domain(name)
    defaults = dataclasses.asdict(domain.defaults)
    assert config.DOMAIN_HYPERPARAMETERS[name] == defaults
    assert tune_figures.domain_defaults(name) == {k: defaults[k] for k in ("budget", "pretrain_size")}
    assert tune_figures.DOMAIN_DEFAULTS[name] == tune_figures.domain_defaults(name)
    assert tune_figures.DOMAIN_LABELS[name] == domain.label
    assert summary.success_returns([name]) == {name: domain.success_return}
    resolved = RunConfig(domain=name).resolved()
    assert {key: getattr(resolved, key) for key in defaults} == defaults


def test_paper_values_of_the_domain_records():
    # The values the paper gives (appendix tables, summary table); one place to read them.
    expected = {"cartpole": (1000, 30, None, 1000.0), "doorkey": (500, 12, None, 1.0),
                "lunarlander": (5000, 150, 200.0, None)}
    for name, (budget, size, success, top) in expected.items():
        domain = get_domain(name)
        assert (domain.defaults.budget, domain.defaults.pretrain_size) == (budget, size)
        assert (domain.success_return, domain.max_return) == (success, top)
    assert tune_figures.SUMMARY_PRETRAIN_SIZES["doorkey"] == (12,)
    assert tune_figures.SUMMARY_PRETRAIN_SIZES["lunarlander"] == (150,)


def test_unknown_domain_in_resolved_is_a_one_line_error():
    expected = re.escape("unknown domain 'atari'; known domains: cartpole, doorkey, lunarlander")
    with pytest.raises(ValueError, match=f"^{expected}") as error:
        RunConfig(domain="atari").resolved()
    assert "\n" not in str(error.value)


def test_a_domain_registered_by_one_function_brings_its_own_defaults(monkeypatch):
    monkeypatch.setattr(domains, "_REGISTRY", dict(domains._REGISTRY))  # undone after the test
    own = DomainDefaults(budget=700, pretrain_size=7, classifier_online_lr=0.005, relabel_rate=0.5,
                         pretrain_loss="focal", entropy_coef=0.1, eval_policy="sample")

    @register_domain("facts_mountaincar")
    def _mountaincar() -> Domain:
        return Domain(name="facts_mountaincar", label="Mountain Car", env_id="MountainCar-v0",
                      make_env=lambda: domains.gym_make("MountainCar-v0"), obs_dim=2, n_actions=3,
                      state_sampler=uniform_box_sampler, defaults=own,
                      extra={"state_low": (-1.2, -0.07), "state_high": (0.6, 0.07)})

    assert "facts_mountaincar" in domain_names()
    resolved = RunConfig(domain="facts_mountaincar").resolved()
    assert {k: getattr(resolved, k) for k in dataclasses.asdict(own)} == dataclasses.asdict(own)
    assert tune_figures.domain_defaults("facts_mountaincar") == {"budget": 700, "pretrain_size": 7}
    assert summary.success_returns(["facts_mountaincar"]) == {"facts_mountaincar": None}


def test_samplers_take_any_expert(threshold_teacher, rng):
    assert isinstance(threshold_teacher, Expert)
    assert get_domain("lunarlander").sample_pretrain_states(3, rng, threshold_teacher).shape == (3, 8)


@pytest.mark.integration
def test_reading_facts_imports_no_environment_library_and_no_teacher():
    # The analysis of stored results reads labels and success returns from the domain records
    # without gymnasium, and candere.environments.domains does not import the teachers (torch).
    _, loaded = run_fresh("import candere.environments.domains, candere.config, tune_configs.figures, "
                          "analysis.claims.summary, analysis.draw.figures",
                          ("gymnasium", "torch", "candere.teachers"))
    assert loaded == []


# --- no second tables -------------------------------------------------------------------------

OTHER_PER_DOMAIN_TABLES = {
    "candere/environments/domains.py": "the domain records themselves",
    "candere/tune/cost.py": "seconds per step measured on this machine, not paper facts",
    "candere/teachers/hyperparameters.py": "the PPO recipe that trains each expert teacher",
    "tune_configs/presets.py": "each preset's horizon per domain (a fact of the preset)",
    "analysis/claims/paper.py": "thresholds of the claim checks (how much of a drop is unlearning)",
    "analysis/synthetic.py": "made-up curve shapes of fake results for tests",
}
"""Modules allowed a dict keyed by domain names, and why it is not a second home of a fact."""
OTHER_PER_ALGORITHM_TABLES = {
    "candere/algorithms.py": "the algorithm records themselves",
    "analysis/draw/figures.py": "line styles of the baselines (dashed) and references (dotted), a "
                           "rule of the figures",
    "analysis/synthetic.py": "made-up skills of fake results for tests",
}
"""Modules allowed a dict keyed by algorithm names, and why."""


def _keyed_dict_literals(names: set[str]) -> set[str]:
    found = set()
    for folder in ("candere", "tune_configs", "analysis"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Dict):
                    keys = {k.value for k in node.keys if isinstance(k, ast.Constant)}
                    if len(keys & names) >= 2:
                        found.add(path.relative_to(ROOT).as_posix())
    return found


def test_no_module_keeps_a_second_per_domain_or_per_algorithm_table():
    assert _keyed_dict_literals(set(PAPER_DOMAINS)) <= set(OTHER_PER_DOMAIN_TABLES)
    assert _keyed_dict_literals(set(ALGORITHMS)) <= set(OTHER_PER_ALGORITHM_TABLES)


def test_fake_results_take_the_domain_maximum():
    assert synthetic.max_return("cartpole") == 1000.0 and synthetic.max_return("doorkey") == 1.0
    curves = synthetic.plausible_curve({"domain": "doorkey", "algorithm": "candere_tamer_no_ar_no_ot",
                                        "noise": 0.3, "budget": 500}, 0, np.arange(1.0, 11.0))
    assert set(curves) == {"eval/return_mean", "filter/pure_ratio"}
