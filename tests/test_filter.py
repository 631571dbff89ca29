"""Noise filter: B_c / B_n selection and flips on a hand-computed batch; focal vs CE."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from candere.filters.classifier import cross_entropy_per_sample, focal_loss_per_sample
from candere.filters.noise_filter import NoiseFilter, PassThroughFilter, selection_metrics, selection_sizes


class FixedLogitClassifier(nn.Module):
    """P(+1 | s, a) = sigmoid(s[0]): logits (0, s[0]); a parameter so online training runs."""

    def __init__(self):
        super().__init__()
        self.scale = nn.Parameter(torch.ones(()))

    def forward(self, states, actions):
        return torch.stack([torch.zeros(len(states)), self.scale * states[:, 0]], dim=1)


def test_selection_sizes_by_hand():
    assert selection_sizes(256, 0.3, 0.6) == (180, 46)  # ceil(179.2), round(46.08)
    assert selection_sizes(10, 0.3, 0.6) == (7, 2)  # ceil(7.0) stays 7; round(1.8) = 2
    assert selection_sizes(256, 0.4, 0.8) == (154, 82)  # ceil(153.6); round(81.92)
    assert selection_sizes(100, 0.0, 0.6) == (100, 0)


def test_clean_and_flipped_sets_on_hand_computed_batch():
    # Ten pairs; P(+1) = sigmoid(z). The loss of label +1 is -log sigmoid(z), of -1 is
    # -log sigmoid(-z); so the loss grows with -z*label. Ranking by -z*label:
    z = np.array([3.0, 2.0, 1.0, 0.5, -0.5, -1.0, -2.0, -3.0, 0.2, -0.1], dtype=np.float32)
    labels = np.array([1, 1, 1, 1, 1, 1, 1, 1, -1, -1])
    # -z*label: [-3, -2, -1, -0.5, 0.5, 1, 2, 3, 0.2, -0.1]
    # ascending: idx 0, 1, 2, 3, 9, 8, 4, 5, 6, 7
    states = np.stack([z, np.zeros(10, np.float32)], axis=1)
    filt = NoiseFilter(FixedLogitClassifier(), noise_rate=0.3, relabel_rate=0.6)
    selection = filt.select(states, np.zeros(10, dtype=np.int64), labels)
    np.testing.assert_array_equal(selection.clean, [0, 1, 2, 3, 9, 8, 4])  # 7 = ceil(0.7 * 10)
    np.testing.assert_array_equal(selection.flipped, [7, 6])  # 2 = round(0.6 * 0.3 * 10)
    np.testing.assert_array_equal(selection.labels, [1, 1, 1, 1, -1, -1, 1, -1, -1])
    np.testing.assert_array_equal(selection.index, [0, 1, 2, 3, 9, 8, 4, 7, 6])
    np.testing.assert_array_equal(selection.predicted, np.where(z > 0, 1, -1))
    expected_losses = np.log1p(np.exp(-z * labels))
    np.testing.assert_allclose(selection.losses, expected_losses, rtol=1e-6)

    # Suppose the truth is: 6 and 7 were wrong, and 9 was wrong too (kept unflipped).
    truth = labels.copy()
    truth[[6, 7, 9]] *= -1
    metrics = selection_metrics(selection, labels, truth)
    assert metrics["filter/pure_ratio"] == pytest.approx(8 / 9)
    assert metrics["filter/raw_pure_ratio"] == pytest.approx(7 / 10)
    assert metrics["filter/flip_precision"] == 1.0
    assert metrics["filter/flip_recall"] == pytest.approx(2 / 3)
    assert metrics["filter/kept_share"] == pytest.approx(0.9)
    # Truth of the chosen pairs [0,1,2,3,9,8,4,7,6]: +1 at 0,1,2,3,9,4 (labelled +1 except 9),
    # -1 at 8,7,6 (all labelled -1).
    assert metrics["filter/pure_ratio_true_positive"] == pytest.approx(5 / 6)
    assert metrics["filter/pure_ratio_true_negative"] == 1.0


def test_without_relabelling_nothing_is_flipped():
    z = np.linspace(-2, 2, 10, dtype=np.float32)
    states = np.stack([z, z], axis=1)
    filt = NoiseFilter(FixedLogitClassifier(), 0.3, 0.6, relabel=False)
    selection = filt.select(states, np.zeros(10, dtype=np.int64), np.ones(10, dtype=np.int64))
    assert len(selection.flipped) == 0 and len(selection.clean) == 7
    np.testing.assert_array_equal(selection.clean, np.arange(9, 2, -1))


def test_online_training_moves_the_classifier_only_when_on():
    z = np.linspace(-2, 2, 8, dtype=np.float32)
    states, actions, labels = np.stack([z, z], 1), np.zeros(8, np.int64), -np.ones(8, np.int64)
    for online, should_move in ((True, True), (False, False)):
        clf = FixedLogitClassifier()
        NoiseFilter(clf, 0.2, 0.6, online=online).train_online(states, actions, labels)
        assert (clf.scale.item() != 1.0) is should_move


def test_focal_equals_cross_entropy_at_gamma_zero_alpha_one():
    generator = torch.Generator().manual_seed(0)
    logits = torch.randn(50, 2, generator=generator)
    labels = torch.where(torch.rand(50, generator=generator) > 0.5, 1, -1)
    focal = focal_loss_per_sample(logits, labels, torch.ones(2), gamma=0.0)
    torch.testing.assert_close(focal, cross_entropy_per_sample(logits, labels))


def test_focal_loss_by_hand():
    logits = torch.tensor([[0.0, np.log(3.0)]])  # P(+1) = 0.75
    alpha = torch.tensor([0.2, 0.8])
    value = focal_loss_per_sample(logits, torch.tensor([1]), alpha, gamma=2.0).item()
    assert value == pytest.approx(-0.8 * 0.25**2 * np.log(0.75), rel=1e-5)


def test_bad_filter_rates():
    with pytest.raises(ValueError, match=r"assumed noise rate must be in \[0, 0.5\), got 0.5"):
        NoiseFilter(FixedLogitClassifier(), 0.5, 0.6)
    with pytest.raises(ValueError, match=r"relabel_rate must be in \[0, 1\], got 1.5"):
        NoiseFilter(FixedLogitClassifier(), 0.3, 1.5)


def test_pass_through_filter_keeps_every_pair_and_reports_the_unfiltered_batch():
    """The algorithms without a filter go through the same update path: every pair kept with
    its label; the filter metrics are the raw batch's, the classifier and flip metrics NaN."""
    stored = np.array([1, -1, -1, 1, 1, -1])
    truth = np.array([1, 1, -1, 1, -1, -1])
    passthrough = PassThroughFilter()
    selection = passthrough.select(np.zeros((6, 3), dtype=np.float32), np.zeros(6, dtype=np.int64), stored)
    assert list(selection.index) == list(range(6)) and list(selection.labels) == list(stored)
    metrics = selection_metrics(selection, stored, truth)
    assert metrics["filter/pure_ratio"] == metrics["filter/raw_pure_ratio"] == 4 / 6
    assert metrics["filter/kept_share"] == 1.0 and metrics["filter/positive_share"] == 0.5
    assert metrics["filter/pure_ratio_true_positive"] == 2 / 3
    for key in ("filter/flip_precision", "filter/flip_recall", "filter/classifier_accuracy"):
        assert np.isnan(metrics[key]), key
    assert passthrough.train_online(None, None, stored) == 0.0 and passthrough.state_dict() is None
