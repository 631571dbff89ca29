"""Feedback channel: schedule, exact budget, clean start, seeding, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from candere.feedback.channel import FeedbackChannel
from candere.feedback.noise import SymmetricNoise


def run_channel(channel, n_steps, rng):
    """Feed ``n_steps`` random (obs, action) pairs; return the list of Feedback objects."""
    out = []
    for _ in range(n_steps):
        obs = rng.normal(size=4)
        fb = channel.step(obs, int(rng.integers(2)))
        if fb is not None:
            out.append(fb)
    return out


def test_queries_every_frequency_th_step(threshold_teacher, rng):
    channel = FeedbackChannel(threshold_teacher, SymmetricNoise(0.0), rng, frequency=10)
    steps = [fb.step for fb in run_channel(channel, 100, np.random.default_rng(0))]
    assert steps == list(range(9, 100, 10))


def test_true_label_is_plus_one_for_expert_action(threshold_teacher, rng):
    channel = FeedbackChannel(threshold_teacher, SymmetricNoise(0.0), rng, frequency=1)
    assert channel.step(np.array([1.0, 0, 0, 0]), 1).true_label == 1
    assert channel.step(np.array([1.0, 0, 0, 0]), 0).true_label == -1
    assert channel.step(np.array([-1.0, 0, 0, 0]), 0).true_label == 1


@pytest.mark.parametrize("budget", [0, 1, 7, 50])
def test_budget_is_honoured_exactly(threshold_teacher, rng, budget):
    channel = FeedbackChannel(threshold_teacher, SymmetricNoise(0.3), rng, frequency=3, budget=budget)
    feedback = run_channel(channel, 1000, np.random.default_rng(1))
    assert len(feedback) == budget == channel.used
    assert channel.exhausted and channel.remaining == 0


def test_unlimited_budget(threshold_teacher, rng):
    channel = FeedbackChannel(threshold_teacher, SymmetricNoise(0.3), rng, frequency=2, budget=None)
    assert len(run_channel(channel, 1000, np.random.default_rng(1))) == 500
    assert not channel.exhausted and channel.remaining is None


def test_clean_first_labels_are_noise_free(threshold_teacher, rng):
    channel = FeedbackChannel(
        threshold_teacher, SymmetricNoise(0.45), rng, frequency=1, budget=None, clean_first=300
    )
    feedback = run_channel(channel, 2000, np.random.default_rng(2))
    first, rest = feedback[:300], feedback[300:]
    assert all(fb.noisy_label == fb.true_label for fb in first)
    flip_rate = np.mean([fb.noisy_label != fb.true_label for fb in rest])
    assert 0.40 < flip_rate < 0.50


def test_clean_flip_flips_the_clean_start_at_its_rate_and_draws_nothing_at_zero(threshold_teacher):
    """2000 clean-start labels flipped with probability 0.2: Binomial(2000, 0.2) flips, mean
    400, standard deviation sqrt(2000 * 0.2 * 0.8) = 17.9, so within 400 +- 72 (4 sd). At 0 the
    start is noise-free and the labels after it are the default channel's, draw for draw."""
    def channel(flip):
        return FeedbackChannel(threshold_teacher, SymmetricNoise(0.3), np.random.default_rng(4),
                               frequency=1, clean_first=2000, clean_flip=flip)

    start = run_channel(channel(0.2), 2000, np.random.default_rng(5))
    flips = sum(fb.noisy_label != fb.true_label for fb in start)
    assert 328 <= flips <= 472
    default = FeedbackChannel(threshold_teacher, SymmetricNoise(0.3), np.random.default_rng(4),
                              frequency=1, clean_first=2000)
    assert (run_channel(channel(0.0), 2500, np.random.default_rng(6))
            == run_channel(default, 2500, np.random.default_rng(6)))


def test_same_seed_same_labels(threshold_teacher):
    def labels(seed):
        channel = FeedbackChannel(
            threshold_teacher, SymmetricNoise(0.3), np.random.default_rng(seed), frequency=1
        )
        return [fb.noisy_label for fb in run_channel(channel, 500, np.random.default_rng(3))]

    assert labels(11) == labels(11)
    assert labels(11) != labels(12)


def test_state_dict_round_trip_continues_identically(threshold_teacher):
    def make():
        return FeedbackChannel(threshold_teacher, SymmetricNoise(0.3), np.random.default_rng(5),
                               frequency=2, budget=100)

    a = make()
    run_channel(a, 50, np.random.default_rng(9))
    b = make()
    b.load_state_dict(a.state_dict())
    rest_a = run_channel(a, 300, np.random.default_rng(10))
    rest_b = run_channel(b, 300, np.random.default_rng(10))
    assert rest_a == rest_b


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frequency": 0}, "frequency must be an integer >= 1, got 0"),
        ({"budget": -5}, r"budget must be None \(unlimited\) or an integer >= 0, got -5"),
        ({"clean_first": -1}, "clean_first must be an integer >= 0, got -1"),
        ({"clean_flip": 0.5}, r"clean_flip must be in \[0, 0.5\), got 0.5"),
    ],
)
def test_bad_channel_arguments(threshold_teacher, rng, kwargs, message):
    with pytest.raises(ValueError, match=message):
        FeedbackChannel(threshold_teacher, SymmetricNoise(0.1), rng, **kwargs)
