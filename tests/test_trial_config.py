"""A trial's config is completed and validated in one place, without Ray or torch; the presets
hand out complete configs, and every reader of a trial (cost model, progress line, trainable)
takes ``steps`` / ``report_every`` / ``actor_hidden`` from it."""

from __future__ import annotations

import json
from dataclasses import fields

import pytest

from candere.config import RunConfig
from candere.trials.configs import RUN_DEFAULTS, complete_trial, planned_steps, split_config
from candere.tune.cost import trial_seconds
from tests.import_probe import run_fresh
from tune_configs.grids import get_grid
from tune_configs.presets import presets


def test_validating_a_trial_dict_imports_neither_ray_nor_torch():
    code = (
        "from candere.trials.configs import split_config\n"
        "from candere.tune.cli import resolve_trials\n"
        "split_config({'domain': 'doorkey', 'algorithm': 'candere_tamer', 'noise': 0.2})\n"
        "resolve_trials('fig:exp1', 'smoke')\n"
        "try:\n"
        "    split_config({'noise': 0.7})\n"
        "except ValueError as error:\n"
        "    print('refused:', error)\n"
    )
    printed, loaded = run_fresh(code, ("ray", "torch"))
    assert printed[0] == "refused: noise must be in [0, 0.5), got 0.7"
    assert loaded == []


@pytest.mark.parametrize("preset", ["smoke", "local", "paper"])
def test_presets_hand_out_complete_trials(preset):
    trials = get_grid("fig:all_plot").trials(presets()[preset])
    for trial in trials:
        assert set(RUN_DEFAULTS) <= set(trial) and "report_every" in trial
        assert complete_trial(trial) == trial
        assert json.loads(json.dumps(trial)) == trial  # JSON as Tune stores it
        run_config, orchestration = split_config(trial)
        assert run_config.steps == trial["steps"] == planned_steps(trial)
        assert orchestration["report_every"] == trial["report_every"] == trial["eval_every"]


def test_a_partial_trial_is_completed_with_run_config_defaults():
    trial = complete_trial({"domain": "cartpole", "eval_every": 250, "actor_hidden": (32,)})
    assert list(trial)[:3] == ["domain", "eval_every", "actor_hidden"]  # given keys first
    assert trial["actor_hidden"] == [32] and trial["report_every"] == 250
    defaults = RunConfig()
    assert all(trial[f.name] == RUN_DEFAULTS[f.name] for f in fields(RunConfig)
               if f.name not in ("domain", "eval_every", "actor_hidden"))
    assert trial["steps"] == defaults.steps == planned_steps({})
    run_config, orchestration = split_config({"noise": 0.1})
    assert run_config == RunConfig(noise=0.1)
    assert orchestration == {"report_every": defaults.eval_every, "device": "cpu"}


def test_the_cost_model_reads_the_trial():
    short = {"domain": "cartpole", "steps": 1000, "actor_hidden": [64, 64]}
    assert trial_seconds(short) < trial_seconds({**short, "steps": 2000})
    assert trial_seconds(short) < trial_seconds({**short, "actor_hidden": [1024, 1024]})
    assert trial_seconds({"domain": "cartpole"}) == trial_seconds(
        {"domain": "cartpole", "steps": RunConfig().steps, "actor_hidden": list(RunConfig().actor_hidden)})


def test_a_run_config_is_valid_by_construction():
    with pytest.raises(ValueError, match="noise must be in"):
        RunConfig(noise=0.6)
    with pytest.raises(ValueError, match="unknown run setting"):
        RunConfig.from_dict({"nosie": 0.1})
