"""Noise models: empirical flip rates against their parameters, seeding, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom

from candere.feedback.noise import AsymmetricNoise, StateDependentNoise, SymmetricNoise, margin_uncertainty

N_DRAWS = 20_000


def assert_in_binomial_interval(flips: int, n: int, p: float, level: float = 0.999) -> None:
    tail = (1 - level) / 2
    low, high = binom.ppf(tail, n, p), binom.ppf(1 - tail, n, p)
    assert low <= flips <= high, f"{flips} flips of {n} outside [{low}, {high}] for p={p}"


@pytest.mark.parametrize("p", [0.0, 0.1, 0.2, 0.3, 0.4])
def test_symmetric_flip_rate_matches_p(p, rng):
    labels = rng.choice([-1, 1], size=N_DRAWS)
    noisy = SymmetricNoise(p)(labels, rng)
    assert set(np.unique(noisy)) <= {-1, 1}
    assert_in_binomial_interval(int(np.sum(noisy != labels)), N_DRAWS, p)


def test_symmetric_flips_both_signs_alike(rng):
    labels = np.repeat([-1, 1], N_DRAWS // 2)
    noisy = SymmetricNoise(0.3)(labels, rng)
    for sign in (-1, 1):
        mask = labels == sign
        assert_in_binomial_interval(int(np.sum(noisy[mask] != sign)), int(mask.sum()), 0.3)


def test_asymmetric_flip_rates_per_sign(rng):
    labels = np.repeat([-1, 1], N_DRAWS // 2)
    noisy = AsymmetricNoise(p_positive=0.35, p_negative=0.05)(labels, rng)
    pos, neg = labels == 1, labels == -1
    assert_in_binomial_interval(int(np.sum(noisy[pos] == -1)), int(pos.sum()), 0.35)
    assert_in_binomial_interval(int(np.sum(noisy[neg] == 1)), int(neg.sum()), 0.05)
    assert AsymmetricNoise(0.35, 0.05).mean_rate == pytest.approx(0.2)


@pytest.mark.parametrize("mean_rate", [0.1, 0.3])
def test_state_dependent_mean_rate_matches(mean_rate, rng):
    reference = rng.beta(2.0, 5.0, size=N_DRAWS)
    model = StateDependentNoise(mean_rate, reference)
    uncertainty = rng.beta(2.0, 5.0, size=N_DRAWS)
    labels = rng.choice([-1, 1], size=N_DRAWS)
    noisy = model(labels, rng, uncertainty)
    assert_in_binomial_interval(int(np.sum(noisy != labels)), N_DRAWS, mean_rate)


def test_state_dependent_flips_more_where_expert_is_unsure(rng):
    model = StateDependentNoise(0.2, rng.uniform(size=1000))
    probs = model.flip_probabilities(np.ones(3), np.array([0.0, 0.5, 1.0]))
    assert probs[0] == 0.0 and probs[0] < probs[1] < probs[2] == pytest.approx(0.5)


def test_margin_uncertainty_by_hand():
    probs = np.array([[0.7, 0.2, 0.1], [0.5, 0.5, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(margin_uncertainty(probs), [0.5, 1.0, 0.0])


def test_same_seed_same_labels():
    labels = np.tile([-1, 1], 500)
    a = SymmetricNoise(0.3)(labels, np.random.default_rng(7))
    b = SymmetricNoise(0.3)(labels, np.random.default_rng(7))
    c = SymmetricNoise(0.3)(labels, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


@pytest.mark.parametrize("p", [-0.1, 0.5, 0.7, float("nan")])
def test_symmetric_rejects_rates_outside_range(p):
    with pytest.raises(ValueError, match=r"p_noise must be in \[0, 0.5\), got"):
        SymmetricNoise(p)


def test_asymmetric_rejects_bad_rate():
    with pytest.raises(ValueError, match=r"p_negative must be in \[0, 0.5\), got 0.6"):
        AsymmetricNoise(0.1, 0.6)


def test_state_dependent_rejects_unattainable_rate():
    reference = np.r_[np.zeros(90), np.ones(10)]
    with pytest.raises(ValueError, match="mean_rate 0.3 is not attainable"):
        StateDependentNoise(0.3, reference)
