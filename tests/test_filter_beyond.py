"""The filters beyond the paper on hand-computed batches: posterior label weights, class-wise
small-loss selection, Co-teaching (docs/beyond.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from candere.feedback.buffer import FeedbackBatch
from candere.filters.classwise import ClassWiseFilter, class_wise_sizes
from candere.filters.coteaching import CoTeachingFilter, remember_rate, remembered
from candere.filters.noise_filter import NoiseFilter, selection_metrics
from candere.filters.posterior import PosteriorFilter, correct_probability, expected_labels
from candere.learners import CoachLearner


class FixedLogitClassifier(nn.Module):
    """P(+1 | s, a) = sigmoid(scale * s[0]); a parameter so that training can move it. Records
    the states it sees while gradients are on (what it was trained on)."""

    def __init__(self):
        super().__init__()
        self.scale = nn.Parameter(torch.ones(()))
        self.trained_on: list[np.ndarray] = []

    def forward(self, states, actions):
        if torch.is_grad_enabled():
            self.trained_on.append(states[:, 0].detach().numpy().copy())
        return torch.stack([torch.zeros(len(states)), self.scale * states[:, 0]], dim=1)


def batch_of(z) -> tuple[np.ndarray, np.ndarray]:
    """Pairs whose first state coordinate is ``z`` (the fixed classifier's logit) and action 0."""
    z = np.asarray(z, dtype=np.float32)
    return np.stack([z, np.zeros_like(z)], axis=1), np.zeros(len(z), dtype=np.int64)


# --- posterior --------------------------------------------------------------------------------


def test_correct_probability_by_hand():
    assert correct_probability(np.array([0.9]), 0.4)[0] == pytest.approx(0.54 / 0.58)
    assert correct_probability(np.array([0.1]), 0.4)[0] == pytest.approx(1 / 7)  # 0.06 / 0.42
    assert correct_probability(np.array([0.5]), 0.3)[0] == pytest.approx(0.7)  # chance: 1 - p
    np.testing.assert_array_equal(correct_probability(np.array([0.0, 0.2, 1.0]), 0.0), [1.0, 1.0, 1.0])
    assert expected_labels(np.array([-1]), np.array([0.1]), 0.4)[0] == pytest.approx(5 / 7)


def test_posterior_filter_weighs_every_label_by_hand():
    # Labels f and the classifier's logit z: c = sigmoid(z f) is its probability of f, and in
    # odds form P(correct) = 1 / (1 + p / (1 - p) * exp(-z f)) (an independent route).
    z, labels, p = [2.0, -2.0, 0.0, 1.0], np.array([1, 1, -1, -1]), 0.3
    states, actions = batch_of(z)
    selection = PosteriorFilter(FixedLogitClassifier(), p).select(states, actions, labels)
    zf = np.array(z) * labels
    expected = labels * (2.0 / (1.0 + p / (1 - p) * np.exp(-zf)) - 1.0)  # [0.890, -0.520, -0.4, 0.076]
    # loss = log(1 + exp(-z f)): -z f = [-2, 2, 0, 1], ascending order 0, 2, 3, 1; pairs 1 and 3
    # (P(correct) 0.24 and 0.46) turn round.
    np.testing.assert_array_equal(selection.clean, [0, 2])
    np.testing.assert_array_equal(selection.flipped, [1, 3])
    np.testing.assert_allclose(selection.labels, expected[[0, 2, 1, 3]], rtol=1e-6)
    np.testing.assert_allclose(selection.losses, np.log1p(np.exp(-zf)), rtol=1e-6)
    # truth: pair 1 and 3 were wrong; weighted pure ratio = (0.890 + 0.4 + 0.520 + 0.076) / sum
    truth = labels * np.array([1, -1, 1, -1])
    metrics = selection_metrics(selection, labels, truth)
    assert metrics["filter/pure_ratio"] == pytest.approx(1.0)
    assert metrics["filter/kept_share"] == 1.0
    assert metrics["filter/flip_precision"] == 1.0 and metrics["filter/flip_recall"] == 1.0
    weights = np.abs(expected)
    assert metrics["filter/positive_share"] == pytest.approx((weights[0] + weights[3]) / weights.sum())


def test_a_classifier_at_chance_gives_deep_coach_scaled_by_one_minus_two_p():
    # c = 1/2 everywhere: every weight is f (1 - 2p), so the COACH loss is (1 - 2p) times the
    # loss on the raw labels (the COACH loss is linear in the labels).
    rng = np.random.default_rng(0)
    labels = rng.choice([-1, 1], size=6)
    states, actions = batch_of(np.zeros(6))
    selection = PosteriorFilter(FixedLogitClassifier(), 0.4).select(states, actions, labels)
    order = selection.index
    np.testing.assert_allclose(selection.labels, 0.2 * labels[order])
    torch.manual_seed(0)
    learner = CoachLearner(3, 2, (8,), 1e-3, 2, 0.5)
    batch = FeedbackBatch(rng.normal(size=(6, 2, 3)).astype(np.float32), rng.integers(2, size=(6, 2)),
                          np.log(np.full((6, 2), 0.5, np.float32)), np.ones((6, 2), bool), labels)
    raw, _ = learner.loss(batch)
    weighted, _ = learner.loss(batch.subset(order).with_labels(selection.labels))
    assert weighted.item() == pytest.approx(0.2 * raw.item(), rel=1e-5)


@pytest.mark.parametrize(("call", "message"), [
    (lambda: correct_probability(np.array([0.5]), 0.5), r"noise rate p must be in \[0, 0.5\), got 0.5"),
    (lambda: correct_probability(np.array([1.5]), 0.2), r"classifier probabilities must be in \[0, 1\]"),
    (lambda: expected_labels(np.array([0, 1]), np.array([0.5, 0.5]), 0.2),
     r"labels must be -1 or \+1, got \[0\]"),
])
def test_posterior_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --- class-wise ------------------------------------------------------------------------------


def test_class_wise_sizes_by_hand():
    labels = np.array([1] * 6 + [-1] * 4)
    assert class_wise_sizes(labels, 0.3, 0.6) == {1: (5, 1), -1: (3, 1)}  # ceil(4.2), ceil(2.8)
    assert class_wise_sizes(np.ones(4, dtype=int), 0.4, 0.0) == {1: (3, 0), -1: (0, 0)}
    with pytest.raises(ValueError, match=r"labels must be -1 or \+1, got \[2\]"):
        class_wise_sizes(np.array([1, 2]), 0.3, 0.0)


def test_class_wise_keeps_each_class_share_where_small_loss_keeps_one_class():
    # A classifier sure of "+1" everywhere (z = 3): every -1 label has a high loss. Ranked over
    # the whole batch (p = 0.3, 7 of 10) the filter keeps all six +1 and one -1; ranked within
    # each class it keeps ceil(0.7 * 6) = 5 of the +1 and ceil(0.7 * 4) = 3 of the -1 (8 pairs).
    z = np.full(10, 3.0) + np.linspace(0, 0.9, 10)  # distinct losses; larger z, surer
    labels = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, 1])
    states, actions = batch_of(z)
    overall = NoiseFilter(FixedLogitClassifier(), 0.3, 0.6, relabel=False).select(states, actions, labels)
    assert sorted(labels[overall.clean].tolist()) == [-1] + [1] * 6
    selection = ClassWiseFilter(FixedLogitClassifier(), 0.3, 0.6, relabel=False,
                                online=False).select(states, actions, labels)
    # +1 losses fall with z (indices 9, 8, 6, 4, 2, 0 by loss); -1 losses rise with z (1, 3, 5, 7)
    np.testing.assert_array_equal(sorted(selection.clean), [1, 2, 3, 4, 5, 6, 8, 9])
    assert len(selection.flipped) == 0
    np.testing.assert_array_equal(selection.labels, labels[selection.clean])
    losses = selection.losses[selection.clean]
    assert np.all(np.diff(losses) >= 0)  # merged lowest loss first


def test_class_wise_relabelling_flips_each_class_highest_loss():
    z = np.linspace(-1.0, 1.0, 10)
    labels = np.array([1] * 6 + [-1] * 4)
    states, actions = batch_of(z)
    filt = ClassWiseFilter(FixedLogitClassifier(), 0.3, 0.6, online=False)
    selection = filt.select(states, actions, labels)
    # +1 at z[0:6] (losses fall with z): highest loss is index 0; -1 at z[6:10] (losses rise
    # with z): highest loss is index 9; round(0.6 * 0.3 * 6) = 1, round(0.6 * 0.3 * 4) = 1
    assert sorted(selection.flipped.tolist()) == [0, 9]
    np.testing.assert_array_equal(selection.labels[-2:], -labels[selection.flipped])
    assert not set(selection.clean) & set(selection.flipped)


# --- co-teaching -----------------------------------------------------------------------------


def test_remember_rate_by_hand():
    assert remember_rate(0, 0.4, 1000) == 1.0
    assert remember_rate(500, 0.4, 1000) == pytest.approx(0.8)
    assert remember_rate(2000, 0.4, 1000) == pytest.approx(0.6)
    assert remember_rate(0, 0.4, 0) == pytest.approx(0.6)
    assert remembered(10, 0.8) == 8 and remembered(64, 0.6) == math.ceil(38.4) == 39
    assert remembered(10, 0.7) == 7  # 0.7 * 10 is 7.000000000000001 in floating point
    with pytest.raises(ValueError, match="warmup must be an integer >= 0, got -1"):
        remember_rate(0, 0.3, -1)
    with pytest.raises(ValueError, match=r"noise rate must be in \[0, 0.5\), got 0.6"):
        remember_rate(0, 0.6, 10)


def coteaching(p: float, warmup: int = 0) -> CoTeachingFilter:
    return CoTeachingFilter(FixedLogitClassifier(), FixedLogitClassifier(), p, warmup, online_lr=0.1)


def test_coteaching_rank_by_hand():
    filt = coteaching(0.4)  # R = 0.6 at once: 3 of 5
    l1 = np.array([0.1, 0.5, 0.2, 0.9, 0.4])
    l2 = np.array([0.8, 0.1, 0.3, 0.2, 0.6])
    selection = filt.rank(np.stack([l1, l2]), np.array([1, -1, 1, -1, 1]), np.ones(5))
    np.testing.assert_array_equal(selection.peers[0], [0, 2, 4])
    np.testing.assert_array_equal(selection.peers[1], [1, 3, 2])
    np.testing.assert_array_equal(selection.clean, [2, 1, 0])  # summed 0.9, 0.6, 0.5, 1.1, 1.0
    np.testing.assert_array_equal(selection.labels, [1, -1, 1])
    assert len(selection.flipped) == 0
    with pytest.raises(ValueError, match=r"two classifiers' losses \(2, m\), got \(3, 4\)"):
        filt.rank(np.zeros((3, 4)), np.ones(4), np.ones(4))
    with pytest.raises(ValueError, match="needs a second classifier of its own .peer., got None"):
        CoTeachingFilter(FixedLogitClassifier(), None, 0.3, 10)


def test_each_coteaching_classifier_trains_on_the_others_choice():
    first, second = FixedLogitClassifier(), FixedLogitClassifier()
    filt = CoTeachingFilter(first, second, 0.25, 0, online_lr=0.1)  # R = 3/4: 3 of 4
    with torch.no_grad():
        second.scale.fill_(-1.0)  # the second classifier ranks the other way round
    z, labels = [2.0, 1.0, -1.0, -2.0], np.array([1, 1, 1, 1])
    states, actions = batch_of(z)
    selection = filt.select(states, actions, labels)
    # first: loss log(1 + exp(-z)) smallest for large z -> [0, 1, 2]; second: -> [3, 2, 1]
    np.testing.assert_array_equal(selection.peers[0], [0, 1, 2])
    np.testing.assert_array_equal(selection.peers[1], [3, 2, 1])
    filt.after_update(states, actions, labels, selection)
    np.testing.assert_array_equal(first.trained_on[-1], np.array(z, np.float32)[[3, 2, 1]])
    np.testing.assert_array_equal(second.trained_on[-1], np.array(z, np.float32)[[0, 1, 2]])
    assert filt.updates == 1
    frozen = CoTeachingFilter(FixedLogitClassifier(), FixedLogitClassifier(), 0.25, 0, cross_training=False)
    frozen.after_update(states, actions, labels, frozen.select(states, actions, labels))
    assert frozen.classifier.scale.item() == 1.0 and frozen.updates == 1


def test_coteaching_state_round_trip():
    filt = coteaching(0.3, warmup=10)
    states, actions = batch_of([1.0, -1.0, 0.5])
    labels = np.array([1, 1, -1])
    for _ in range(3):
        filt.after_update(states, actions, labels, filt.select(states, actions, labels))
    other = coteaching(0.3, warmup=10)
    other.load_state_dict(filt.state_dict())
    assert other.updates == 3 and other.remember == pytest.approx(1 - 0.3 * 0.3)
    assert other.peer.classifier.scale.item() == filt.peer.classifier.scale.item() != 1.0
