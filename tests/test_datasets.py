"""Pretraining datasets: the paper's augmentation and optional label noise."""

from __future__ import annotations

import numpy as np
import pytest

from candere.environments.domains import get_domain
from candere.feedback.datasets import build_pretraining_dataset
from candere.filters.classifier import FeedbackClassifier, predicted_labels, pretrain_classifier


def test_each_state_gives_one_positive_and_the_rest_negative(rng, threshold_teacher):
    domain = get_domain("cartpole")
    data = build_pretraining_dataset(domain, threshold_teacher, 30, rng)
    assert len(data) == 60 and np.sum(data.labels == 1) == 30
    expected = np.where(data.actions == threshold_teacher.act(data.states), 1, -1)
    np.testing.assert_array_equal(data.labels, expected)
    np.testing.assert_array_equal(data.labels, data.true_labels)
    # Every state appears once with each action.
    for state in np.unique(data.states, axis=0):
        rows = np.all(data.states == state, axis=1)
        assert sorted(data.actions[rows]) == [0, 1]


def test_label_noise_flips_the_given_share(rng, threshold_teacher):
    data = build_pretraining_dataset(get_domain("cartpole"), threshold_teacher, 5000, rng, label_noise=0.2)
    share = np.mean(data.labels != data.true_labels)
    assert 0.19 < share < 0.21


def test_pretrained_classifier_fits_the_dataset(rng, threshold_teacher):
    data = build_pretraining_dataset(get_domain("cartpole"), threshold_teacher, 30, rng)
    classifier = FeedbackClassifier(4, 2)
    losses = pretrain_classifier(classifier, data.states, data.actions, data.labels, rng, epochs=100)
    assert len(losses) == 100 and losses[-1] < 0.2 * losses[0]
    assert np.mean(predicted_labels(classifier, data.states, data.actions) == data.labels) >= 0.95


def test_bad_label_noise(rng, threshold_teacher):
    with pytest.raises(ValueError, match=r"p_noise must be in \[0, 0.5\), got 0.6"):
        build_pretraining_dataset(get_domain("cartpole"), threshold_teacher, 3, rng, label_noise=0.6)
