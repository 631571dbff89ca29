"""Deep COACH as published: entropy bonus, plain SGD step, sampled evaluation, frozen features."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from candere.config import RunConfig
from candere.environments.domains import get_domain
from candere.environments.inputs import LearnerInput
from candere.feedback.buffer import FeedbackBatch
from candere.learners import CoachLearner
from candere.runs.run import Run
from tests.test_coach import linear_softmax_grad_log_pi
from tests.test_run import SMALL, assert_restore_continues_exactly


def softmax(logits: np.ndarray) -> np.ndarray:
    z = np.exp(logits - logits.max())
    return z / z.sum()


def entropy_grad_by_hand(weight, bias, s):
    """dH/d(W, b) of pi = softmax(W s + b), H = -sum_a pi_a log pi_a.

    dH/dz_j = -pi_j (log pi_j + H) for logits z; then dz/dW = s^T, dz/db = 1.
    """
    pi = softmax(weight @ s + bias)
    entropy = -(pi * np.log(pi)).sum()
    dz = -pi * (np.log(pi) + entropy)
    return np.outer(dz, s), dz


def one_event_batch(rng):
    states = rng.normal(size=(1, 2, 3)).astype(np.float32)
    actions = np.array([[1, 0]])
    log_old = np.log(np.array([[0.4, 0.55]], dtype=np.float32))
    return FeedbackBatch(states, actions, log_old, np.ones((1, 2), bool), np.array([1]))


def coach_grad_by_hand(weight, bias, batch, decay):
    grad_w, grad_b = np.zeros_like(weight), np.zeros_like(bias)
    window = batch.states.shape[1]
    for j in range(window):
        k = window - 1 - j
        s = batch.states[0, j].astype(np.float64)
        g_w, g_b, pi_a = linear_softmax_grad_log_pi(weight, bias, s, batch.actions[0, j])
        ratio = pi_a / np.exp(batch.log_behaviour[0, j])
        grad_w += -batch.labels[0] * decay**k * ratio * g_w
        grad_b += -batch.labels[0] * decay**k * ratio * g_b
    return grad_w, grad_b


def linear_learner(**kwargs) -> CoachLearner:
    torch.manual_seed(0)
    return CoachLearner(obs_dim=3, n_actions=3, hidden=(), window=2, trace_decay=0.35, **kwargs)


def weights(learner):
    layer = learner.network[0]
    return layer.weight.detach().numpy().astype(np.float64), layer.bias.detach().numpy().astype(np.float64)


def test_entropy_bonus_at_current_state_adds_minus_beta_grad_h():
    rng = np.random.default_rng(0)
    learner = linear_learner(entropy_coef=1.5, entropy_placement="current")
    batch, current = one_event_batch(rng), rng.normal(size=3).astype(np.float32)
    weight, bias = weights(learner)
    loss, _ = learner.loss(batch, current)
    loss.backward()
    coach_w, coach_b = coach_grad_by_hand(weight, bias, batch, 0.35)
    h_w, h_b = entropy_grad_by_hand(weight, bias, current.astype(np.float64))
    layer = learner.network[0]
    np.testing.assert_allclose(layer.weight.grad.numpy(), coach_w - 1.5 * h_w, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(layer.bias.grad.numpy(), coach_b - 1.5 * h_b, rtol=1e-4, atol=1e-6)
    assert np.abs(h_w).max() > 1e-3  # the bonus is not negligible here


def test_entropy_bonus_over_batch_rows_is_their_mean():
    rng = np.random.default_rng(1)
    learner = linear_learner(entropy_coef=0.3, entropy_placement="batch")
    batch = one_event_batch(rng)
    weight, bias = weights(learner)
    loss, _ = learner.loss(batch)
    loss.backward()
    coach_w, coach_b = coach_grad_by_hand(weight, bias, batch, 0.35)
    rows = [entropy_grad_by_hand(weight, bias, batch.states[0, j].astype(np.float64)) for j in range(2)]
    h_w = (rows[0][0] + rows[1][0]) / 2
    h_b = (rows[0][1] + rows[1][1]) / 2
    layer = learner.network[0]
    np.testing.assert_allclose(layer.weight.grad.numpy(), coach_w - 0.3 * h_w, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(layer.bias.grad.numpy(), coach_b - 0.3 * h_b, rtol=1e-4, atol=1e-6)


def test_sgd_update_is_theta_plus_alpha_times_e_bar():
    """The published step: theta <- theta + alpha * (e_bar / m + beta grad H(s_t))."""
    rng = np.random.default_rng(2)
    alpha, beta = 0.05, 1.5
    learner = linear_learner(lr=alpha, optimizer="sgd", entropy_coef=beta)
    batch, current = one_event_batch(rng), rng.normal(size=3).astype(np.float32)
    weight, bias = weights(learner)
    coach_w, coach_b = coach_grad_by_hand(weight, bias, batch, 0.35)  # = -e_bar / m
    h_w, h_b = entropy_grad_by_hand(weight, bias, current.astype(np.float64))
    learner.update(batch, current)
    new_w, new_b = weights(learner)
    np.testing.assert_allclose(new_w, weight + alpha * (-coach_w + beta * h_w), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(new_b, bias + alpha * (-coach_b + beta * h_b), rtol=1e-5, atol=1e-6)


def test_current_placement_without_current_state_is_refused():
    learner = linear_learner(entropy_coef=1.0)
    with pytest.raises(ValueError, match="entropy_placement 'current' needs the current observation"):
        learner.loss(one_event_batch(np.random.default_rng(3)))


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"actor_optimizer": "rmsprop"}, "actor_optimizer must be one of adam, sgd, got 'rmsprop'"),
        ({"entropy_coef": -0.1}, "entropy_coef must be >= 0, got -0.1"),
        ({"entropy_placement": "next"}, "entropy_placement must be one of current, batch, got 'next'"),
        ({"eval_policy": "argmax"}, "eval_policy must be one of greedy, sample, got 'argmax'"),
        ({"observation": "cnn5"}, "unknown observation 'cnn5' for domain cartpole; allowed: raw"),
        ({"domain": "doorkey", "observation": "pixels"}, "allowed: raw, cnn5, cnn64"),
        ({"actor_lr": 0.0}, "actor_lr must be > 0, got 0.0"),
    ],
)
def test_bad_published_settings_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        RunConfig.from_dict(values)


def test_both_evaluation_policies_are_reported_and_the_configured_one_is_the_main_key():
    for policy in ("greedy", "sample"):
        run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "eval_policy": policy, "seed": 4}))
        metrics = run.advance(200)
        main = metrics["eval/greedy_return_mean" if policy == "greedy" else "eval/sampled_return_mean"]
        assert metrics["eval/return_mean"] == main


def test_sampled_evaluation_is_deterministic_per_seed_and_differs_across_seeds():
    def sampled(seed):
        run = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "seed": seed,
                                       "eval_policy": "sample", "eval_episodes": 5}))
        return [run._episode_returns("sample").tolist() for _ in range(2)]

    first = sampled(6)
    assert first == sampled(6)
    assert first[0] != first[1]  # the second evaluation draws fresh actions from the stream
    assert first != sampled(7)


@pytest.mark.integration
def test_sampled_evaluation_and_entropy_survive_save_restore_bit_for_bit(tmp_path):
    config = RunConfig.from_dict({**SMALL, "algorithm": "candere_coach", "seed": 8, "eval_policy": "sample",
                                  "entropy_coef": 1.5, "actor_optimizer": "sgd", "actor_lr": 0.01,
                                  "eval_every": 100})
    assert_restore_continues_exactly(config, tmp_path)


def test_no_gradient_reaches_the_frozen_feature_extractor(monkeypatch):
    import candere.runs.run as run_module
    from candere.teachers.features import FrozenFeatures

    torch.manual_seed(0)
    module = torch.nn.Linear(4, 3)  # a stand-in feature extractor: 4 CartPole numbers -> 3
    features = FrozenFeatures(module)
    before = [p.detach().clone() for p in module.parameters()]
    cartpole = get_domain("cartpole")
    featured = LearnerInput(3, "test features", lambda: features)
    domain = dataclasses.replace(cartpole, learner_inputs={"f3": featured}, default_input="f3")
    monkeypatch.setattr(run_module, "get_domain", lambda name: domain)
    monkeypatch.setattr("candere.config.get_domain", lambda name: domain)
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": "candere_coach", "entropy_coef": 0.3, "seed": 2}))
    assert run.learner.network[0].in_features == 3
    assert run.buffer.obs_dim == 3
    metrics = run.advance(400)
    assert metrics["learner/updates"] > 0
    assert all(not p.requires_grad and p.grad is None for p in module.parameters())
    for old, new in zip(before, module.parameters(), strict=True):
        assert torch.equal(old, new)
    stored = run.buffer.batch(np.arange(len(run.buffer))).states
    assert stored.shape[-1] == 3


def test_doorkey_learner_inputs_are_declared_by_the_domain():
    domain = get_domain("doorkey")
    assert domain.input_names() == ["raw", "cnn5", "cnn64"] and domain.default_input == "cnn64"
    assert domain.learner_input("raw").dim == 75
    assert domain.learner_input("cnn64").dim == 64 and domain.learner_input("cnn5").dim == 5
    assert RunConfig(domain="doorkey").resolved().observation == domain.default_input


def test_doorkey_features_come_from_hash_checked_experts_and_feed_a_run():
    from candere.teachers.expert import read_manifest
    from candere.teachers.features import frozen_features

    assert {"doorkey", "doorkey_features5"} <= set(read_manifest())
    grid = get_domain("doorkey").make_env().reset(seed=0)[0]
    assert frozen_features("doorkey_features5")(grid).shape == (5,)
    assert frozen_features("doorkey")(np.stack([grid, grid])).shape == (2, 64)
    run = Run(RunConfig.from_dict({**SMALL, "domain": "doorkey", "algorithm": "candere_coach",
                                   "pretrain_size": 4, "seed": 1}))
    assert run.config.observation == "cnn64" and run.learner.network[0].in_features == 64
    metrics = run.advance(200)
    assert metrics["learner/updates"] > 0 and np.isfinite(metrics["eval/sampled_return_mean"])
