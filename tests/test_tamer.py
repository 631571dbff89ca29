"""Deep TAMER and CANDERE-TAMER: H regression, credit formula, shared filter, run contract."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from candere.config import RunConfig
from candere.feedback.buffer import FeedbackBatch
from candere.filters.noise_filter import NoiseFilter, PassThroughFilter
from candere.learners import TamerLearner
from candere.runs.run import Run
from tests.test_learning import steps_to_reach
from tests.test_run import SMALL, assert_restore_continues_exactly


def test_h_regression_fits_hand_made_dataset():
    torch.manual_seed(0)
    learner = TamerLearner(obs_dim=2, n_actions=2, hidden=(32,), lr=1e-2, window=1)
    states = np.array([[1, 0], [0, 1], [1, 1], [-1, 0.5]], dtype=np.float32)
    # Hand-made feedback: +1 for action 0 in the first two states, action 1 in the others.
    pairs = [(s, a, 1 if (a == 0) == (i < 2) else -1) for i, s in enumerate(states) for a in (0, 1)]
    batch = FeedbackBatch(
        np.stack([p[0] for p in pairs])[:, None], np.array([[p[1]] for p in pairs]),
        np.zeros((8, 1), np.float32), np.ones((8, 1), bool), np.array([p[2] for p in pairs]),
    )
    for _ in range(400):
        learner.update(batch)
    values = learner.values(states)
    np.testing.assert_allclose(values, [[1, -1], [1, -1], [-1, 1], [-1, 1]], atol=0.05)
    np.testing.assert_array_equal(learner.greedy(states), [0, 0, 1, 1])


def test_credit_weighted_gradient_by_hand():
    torch.manual_seed(1)
    learner = TamerLearner(obs_dim=3, n_actions=2, hidden=(), window=3, trace_decay=0.35)
    layer = learner.network[0]
    weight, bias = layer.weight.detach().numpy().astype(np.float64), layer.bias.detach().numpy()
    states = np.random.default_rng(0).normal(size=(1, 3, 3)).astype(np.float32)
    actions, label = np.array([[1, 0, 1]]), 1
    batch = FeedbackBatch(states, actions, np.zeros((1, 3), np.float32), np.ones((1, 3), bool),
                          np.array([label]))
    learner.loss(batch).backward()
    grad_w = np.zeros_like(weight)
    for j in range(3):
        k, s, a = 2 - j, states[0, j].astype(np.float64), actions[0, j]
        h = weight[a] @ s + bias[a]
        grad_w[a] += 0.35**k * 2 * (h - label) * s
    np.testing.assert_allclose(layer.weight.grad.numpy(), grad_w, rtol=1e-4, atol=1e-6)


def test_epsilon_greedy_exploration_rate():
    learner = TamerLearner(obs_dim=2, n_actions=4, hidden=(8,), epsilon=0.2)
    rng = np.random.default_rng(0)
    obs = np.zeros(2, np.float32)
    greedy = int(learner.greedy(obs[None])[0])
    actions = np.array([learner.act(obs, rng)[0] for _ in range(4000)])
    # P(greedy) = 1 - eps + eps / 4 = 0.85
    assert abs(np.mean(actions == greedy) - 0.85) < 0.02


@pytest.mark.parametrize("algorithm", ["candere_tamer", "candere_coach", "candere_tamer_no_ar"])
def test_the_filter_is_the_shared_one(algorithm):
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": algorithm}))
    assert type(run.noise_filter) is NoiseFilter
    assert run.noise_filter.relabel == (not algorithm.endswith("no_ar"))


def test_candere_tamer_save_restore_continue(tmp_path):
    config = RunConfig.from_dict({**SMALL, "algorithm": "candere_tamer", "seed": 4})
    assert_restore_continues_exactly(config, tmp_path)


def test_deep_tamer_preload_puts_pairs_in_buffer():
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_tamer_preload"}))
    assert len(run.buffer) == 10 * 2 and type(run.noise_filter) is PassThroughFilter


@pytest.mark.integration
def test_deep_tamer_clean_feedback_learns_cartpole_narrow():
    config = RunConfig.from_dict({
        "algorithm": "deep_tamer", "noise": 0.0, "budget": None, "pretrain_size": 0,
        "actor_hidden": (64, 64), "batch_size": 64, "eval_every": 500, "eval_episodes": 5,
    })
    assert steps_to_reach(config, 900, max_steps=8000) is not None


@pytest.mark.slow
def test_deep_tamer_clean_feedback_learns_cartpole_paper_width():
    config = RunConfig.from_dict({
        "algorithm": "deep_tamer", "noise": 0.0, "budget": None, "pretrain_size": 0,
        "eval_every": 500, "eval_episodes": 5,
    })
    assert steps_to_reach(config, 900, max_steps=10_000) is not None
