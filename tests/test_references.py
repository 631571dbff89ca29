"""The references without feedback: the classifier acting alone and behaviour cloning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from torch import nn

from candere.config import RunConfig
from candere.learners.references import ClassifierPolicy, behaviour_clone
from candere.networks import actor_network
from candere.runs.run import Run


class LinearPositive(nn.Module):
    """P(+1 | s, a) = sigmoid(w_a . s) with fixed ``w`` ``(n_actions, obs_dim)``."""

    def __init__(self, w):
        super().__init__()
        self.w = torch.as_tensor(np.asarray(w, dtype=np.float32))
        self.n_actions = len(self.w)

    def forward(self, states, actions):
        score = (states * self.w[actions]).sum(dim=1)
        return torch.stack([torch.zeros_like(score), score], dim=1)


def test_classifier_policy_by_hand():
    policy = ClassifierPolicy(LinearPositive([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]))
    obs = np.array([[2.0, 0.0], [0.0, 3.0], [-1.0, -1.0]], dtype=np.float32)
    # P(+1 | s, a) = sigmoid(s0), sigmoid(s1), sigmoid(-s0 - s1)
    sig = lambda x: 1.0 / (1.0 + np.exp(-x))  # noqa: E731
    positive = np.array([[sig(o[0]), sig(o[1]), sig(-o[0] - o[1])] for o in obs])
    np.testing.assert_allclose(policy.positive_probabilities(obs), positive, rtol=1e-6)
    np.testing.assert_array_equal(policy.greedy(obs), [0, 1, 2])
    probs = policy.action_probabilities(obs)
    np.testing.assert_allclose(probs, positive / positive.sum(axis=1, keepdims=True), rtol=1e-6)
    draws = np.random.default_rng(3).random(3)
    expected = [int(np.searchsorted(np.cumsum(row), u, side="right"))
                for row, u in zip(probs, draws, strict=True)]
    np.testing.assert_array_equal(policy.sample(obs, np.random.default_rng(3)), expected)
    action, log_prob = policy.act(obs[0], np.random.default_rng(5))
    assert log_prob == pytest.approx(np.log(probs[0, action]))
    with pytest.raises(RuntimeError, match="does not learn"):
        policy.update(None)


def test_behaviour_cloning_learns_the_plus_one_pairs_only():
    # Two states, two actions; the expert takes action 1 at s = +1 and action 0 at s = -1. The
    # -1 pairs say the other action: a cloner that read them as targets would learn it wrong.
    states = np.array([[1.0], [1.0], [-1.0], [-1.0]], dtype=np.float32)
    actions = np.array([1, 0, 0, 1])
    labels = np.array([1, -1, 1, -1])
    torch.manual_seed(0)
    network = actor_network(1, (8,), 2)
    losses = behaviour_clone(network, states, actions, labels, np.random.default_rng(0),
                             epochs=200, lr=1e-2, batch_size=8)
    assert losses[-1] < 0.05 * losses[0]
    greedy = network(torch.tensor([[1.0], [-1.0]])).argmax(dim=1).tolist()
    assert greedy == [1, 0]
    with pytest.raises(ValueError, match="needs at least one pair labelled"):
        behaviour_clone(network, states, actions, -np.ones(4), np.random.default_rng(0),
                        epochs=1, lr=1e-3, batch_size=8)
    with pytest.raises(ValueError, match="cloning batch_size must be an integer >= 1, got 0"):
        behaviour_clone(network, states, actions, labels, np.random.default_rng(0),
                        epochs=1, lr=1e-3, batch_size=0)


TINY = {"actor_hidden": (16,), "batch_size": 8, "eval_every": 100, "eval_episodes": 1,
        "classifier_pretrain_epochs": 2, "classifier_hidden": (16,), "pretrain_size": 5, "noise": 0.4}


def test_the_classifier_reference_is_the_classifier_the_filter_starts_with(cartpole_teacher):
    reference = Run(RunConfig.from_dict({**TINY, "algorithm": "classifier_policy", "seed": 4}),
                    teacher=cartpole_teacher)
    frozen = Run(RunConfig.from_dict({**TINY, "algorithm": "frozen_mixed_coach", "seed": 4}),
                 teacher=cartpole_teacher)
    for a, b in zip(reference.learner.classifier.parameters(),
                    frozen.noise_filter.classifier.parameters(), strict=True):
        assert torch.equal(a, b)
    metrics = reference.advance(100)
    assert metrics["feedback/used"] == 0 and metrics["learner/updates"] == 0
    assert metrics["buffer/size"] == 0
    # greedy evaluation = rolling the argmax policy out by hand on the run's evaluation seeds
    env = reference.domain.make_env()
    obs, _ = env.reset(seed=reference.eval_seeds[0])
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(int(reference.learner.greedy(obs[None])[0]))
        total, done = total + reward, terminated or truncated
    assert metrics["eval/greedy_return_mean"] == total


def test_the_cloned_actor_differs_from_the_untrained_one_and_asks_nothing(cartpole_teacher):
    config = RunConfig.from_dict({**TINY, "algorithm": "behaviour_cloning", "seed": 2,
                                  "classifier_pretrain_epochs": 20})
    cloned = Run(config, teacher=cartpole_teacher)
    assert cloned.config.pretrain_sampler == "mixed_policy"
    assert len(cloned.pretrain_losses) == 20 and cloned.pretrain_losses[-1] < cloned.pretrain_losses[0]
    untrained = Run(dataclasses.replace(config, algorithm="deep_coach"), teacher=cartpole_teacher)
    assert not torch.equal(next(cloned.learner.network.parameters()),
                           next(untrained.learner.network.parameters()))
    assert cloned.channel.budget == 0
