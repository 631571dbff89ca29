"""The run object: save/restore equals an uninterrupted run; the truth is never learnt from."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from candere.config import RunConfig
from candere.feedback.channel import Feedback, FeedbackChannel
from candere.filters.noise_filter import NoiseFilter
from candere.metrics import METRICS, without_time
from candere.runs.run import Run

SMALL = {"actor_hidden": (32,), "batch_size": 16, "eval_every": 200, "eval_episodes": 2,
         "classifier_pretrain_epochs": 5, "pretrain_size": 10, "noise": 0.3}


def parameters(run: Run) -> list[torch.Tensor]:
    tensors = [p.detach().clone() for p in run.learner.network.parameters()]
    if isinstance(run.noise_filter, NoiseFilter):
        tensors += [p.detach().clone() for p in run.noise_filter.classifier.parameters()]
    return tensors


def assert_same_parameters(a: Run, b: Run) -> None:
    for x, y in zip(parameters(a), parameters(b), strict=True):
        assert torch.equal(x, y)


def assert_restore_continues_exactly(config: RunConfig, tmp_path, first: int = 150, then: int = 250) -> None:
    """Run ``first + then`` steps straight, and ``first`` / save / restore / ``then``: same result."""
    straight = Run(config)
    straight.advance(first)
    expected = straight.advance(then)
    interrupted = Run(config)
    interrupted.advance(first)
    interrupted.save(tmp_path / "state.pt")
    resumed = Run(config)
    resumed.restore(tmp_path / "state.pt")
    got = resumed.advance(then)
    assert_same_parameters(straight, resumed)
    expected, got = without_time(expected), without_time(got)
    assert json.dumps(expected, sort_keys=True) == json.dumps(got, sort_keys=True)
    assert straight.steps == resumed.steps == first + then


@pytest.mark.parametrize(
    ("domain", "algorithm"),
    [("cartpole", "candere_coach"), ("cartpole", "deep_coach_preload"), ("lunarlander", "candere_coach")],
)
@pytest.mark.integration
def test_save_restore_continue_equals_uninterrupted(tmp_path, domain, algorithm):
    config = RunConfig.from_dict({**SMALL, "domain": domain, "algorithm": algorithm, "seed": 3})
    assert_restore_continues_exactly(config, tmp_path)


@pytest.mark.integration
def test_same_seed_same_curve_other_seed_other_curve():
    def curve(seed):
        run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "seed": seed}))
        return [run.advance(200)["learner/loss"] for _ in range(3)]

    assert curve(1) == curve(1)
    assert curve(1) != curve(2)


class ScrambledTruthChannel(FeedbackChannel):
    """Passes the same noisy labels, with the true label replaced by a random one."""

    def __init__(self, *args, scramble_rng, **kwargs):
        super().__init__(*args, **kwargs)
        self.scramble_rng = scramble_rng

    def step(self, obs, action, expert_action=None):
        fb = super().step(obs, action, expert_action)
        if fb is None:
            return None
        return Feedback(fb.step, fb.noisy_label, int(self.scramble_rng.choice([-1, 1])))


PUBLISHED = {"entropy_coef": 1.5, "actor_optimizer": "sgd", "actor_lr": 0.01, "eval_policy": "sample"}


@pytest.mark.parametrize(("algorithm", "settings"), [
    ("candere_coach", {}), ("deep_coach", {}), ("deep_coach_preload", {}),
    ("candere_coach", PUBLISHED),
])
@pytest.mark.integration
def test_permuting_the_truth_leaves_training_identical(algorithm, settings):
    config = RunConfig.from_dict({**SMALL, "algorithm": algorithm, "seed": 5, **settings})
    honest = Run(config)
    scrambled = Run(config)
    c = scrambled.channel
    scrambled.channel = ScrambledTruthChannel(
        c.teacher, c.noise, c.rng, c.frequency, c.budget, c.clean_first,
        scramble_rng=np.random.default_rng(99),
    )
    # Permute the truth of whatever is already stored (the preloaded pairs).
    n = len(scrambled.buffer)
    scrambled.buffer._truth[:n] = np.random.default_rng(7).permutation(scrambled.buffer._truth[:n])
    m_honest = honest.advance(500)
    m_scrambled = scrambled.advance(500)
    assert_same_parameters(honest, scrambled)
    assert m_honest["learner/loss"] == m_scrambled["learner/loss"]
    assert m_honest["filter/pure_ratio"] != m_scrambled["filter/pure_ratio"]


def test_report_keys_are_documented():
    metrics = Run(RunConfig.from_dict({**SMALL, "algorithm": "candere_coach"})).advance(400)
    assert set(metrics) == set(METRICS)
    assert metrics["env/steps"] == 400 and metrics["feedback/used"] == 40
    assert metrics["feedback/remaining"] == 1000 - 40


def test_budget_spent_then_training_goes_on_from_buffer():
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "budget": 30}))
    metrics = run.advance(600)
    assert metrics["feedback/used"] == 30 and metrics["feedback/remaining"] == 0
    assert metrics["buffer/size"] == 30
    assert metrics["learner/updates"] == 600 - 160 + 1  # from the step the 16th label arrived


def test_deep_coach_clean_start_counts_labelled_pairs():
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "noise": 0.45, "budget": None}))
    assert run.channel.clean_first == 10 * 2  # pretrain_size states x 2 actions
    run.advance(200)
    assert run.labels_wrong == 0  # the first 20 labels are noise-free


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"noise": 0.5}, r"noise must be in \[0, 0.5\), got 0.5"),
        ({"budget": -1}, r"budget must be None \(unlimited\) or an integer >= 0, got -1"),
        ({"frequency": 0}, "frequency must be an integer >= 1, got 0"),
        ({"domain": "pong"}, "unknown domain 'pong'; known domains: cartpole, doorkey, lunarlander"),
        ({"algorithm": "coach"}, "unknown algorithm 'coach'; known algorithms: deep_coach"),
        ({"lr": 0.1}, "unknown run setting.s. lr; known settings:"),
        ({"algorithm": "candere_coach", "pretrain_size": 0}, "needs a pretraining dataset"),
        ({"pretrain_sampler": "grid"}, "unknown pretrain_sampler 'grid'; allowed: appendix"),
        ({"domain": "doorkey", "pretrain_sampler": "uniform_box"}, "doorkey has none"),
    ],
)
def test_bad_config_is_refused_before_any_work(values, message):
    with pytest.raises(ValueError, match=message):
        RunConfig.from_dict(values)


@pytest.mark.integration
def test_cli_writes_json_lines(tmp_path):
    out = tmp_path / "run.jsonl"
    cmd = [sys.executable, "-m", "candere.runs", "--steps", "400", "--eval-every", "200",
           "--actor-hidden", "16", "--set", "batch_size=8", "--set", "eval_episodes=1",
           "--set", "classifier_pretrain_epochs=2", "--out", str(out), "--no-progress"]
    subprocess.run(cmd, check=True, timeout=120)
    header, *rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert header["config"]["steps"] == 400
    assert [row["env/steps"] for row in rows] == [200, 400]
    bad = subprocess.run([sys.executable, "-m", "candere.runs", "--noise", "0.7"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "noise must be in [0, 0.5), got 0.7" in bad.stderr
