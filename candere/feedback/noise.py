"""Noise models: turn the teacher's true labels (+1/-1) into the noisy labels the agent sees.

One verb, ``model(true_labels, rng, uncertainty=None) -> noisy_labels``. Every draw comes from
the ``np.random.Generator`` passed in; a model holds no random state of its own.

- :class:`SymmetricNoise`: the paper's static, symmetric noise (each label flipped with p).
- :class:`AsymmetricNoise`: separate flip rates for +1 and -1 labels (paper: future work).
- :class:`StateDependentNoise`: flips more where the expert is least certain (future work).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from scipy.optimize import brentq


def _check_rate(name: str, value: float) -> float:
    value = float(value)
    if not (0.0 <= value < 0.5) or not np.isfinite(value):
        raise ValueError(f"{name} must be in [0, 0.5), got {value}")
    return value


class NoiseModel(ABC):
    """Flips binary labels in {-1, +1} independently, each with its own probability."""

    needs_uncertainty: bool = False
    """Whether ``flip_probabilities`` reads the expert's uncertainty at each state."""

    @property
    @abstractmethod
    def mean_rate(self) -> float:
        """Expected share of flipped labels (for the paper's symmetric noise: p_noise)."""

    @abstractmethod
    def flip_probabilities(
        self, true_labels: np.ndarray, uncertainty: np.ndarray | None = None
    ) -> np.ndarray:
        """Probability of flipping each label, shape ``(n,)``, from labels of shape ``(n,)``.

        ``uncertainty`` (shape ``(n,)``, in [0, 1]) is the expert's uncertainty at each
        labelled state, used only by state-dependent models.
        """

    def __call__(
        self,
        true_labels: np.ndarray,
        rng: np.random.Generator,
        uncertainty: np.ndarray | None = None,
    ) -> np.ndarray:
        """Noisy copy of ``true_labels`` (shape ``(n,)``, values in {-1, +1})."""
        labels = np.asarray(true_labels)
        flips = rng.random(labels.shape) < self.flip_probabilities(labels, uncertainty)
        return np.where(flips, -labels, labels).astype(labels.dtype)


class SymmetricNoise(NoiseModel):
    """Each label flipped with probability ``p`` in [0, 0.5), whatever its value (the paper's)."""

    def __init__(self, p: float):
        self.p = _check_rate("p_noise", p)

    @property
    def mean_rate(self) -> float:
        return self.p

    def flip_probabilities(
        self, true_labels: np.ndarray, uncertainty: np.ndarray | None = None
    ) -> np.ndarray:
        return np.full(np.shape(true_labels), self.p)

    def __repr__(self) -> str:
        return f"SymmetricNoise(p={self.p})"


class AsymmetricNoise(NoiseModel):
    """+1 labels flipped with ``p_positive``, -1 labels with ``p_negative``, each in [0, 0.5).

    ``mean_rate`` assumes equally many labels of each sign; the realised rate depends on
    the label mix.
    """

    def __init__(self, p_positive: float, p_negative: float):
        self.p_positive = _check_rate("p_positive", p_positive)
        self.p_negative = _check_rate("p_negative", p_negative)

    @property
    def mean_rate(self) -> float:
        return 0.5 * (self.p_positive + self.p_negative)

    def flip_probabilities(
        self, true_labels: np.ndarray, uncertainty: np.ndarray | None = None
    ) -> np.ndarray:
        return np.where(np.asarray(true_labels) > 0, self.p_positive, self.p_negative)

    def __repr__(self) -> str:
        return f"AsymmetricNoise(p_positive={self.p_positive}, p_negative={self.p_negative})"


def margin_uncertainty(action_probabilities: np.ndarray) -> np.ndarray:
    """Expert uncertainty 1 - (p_top1 - p_top2) in [0, 1] from probabilities ``(n, n_actions)``."""
    probs = np.sort(np.atleast_2d(action_probabilities), axis=1)
    return 1.0 - (probs[:, -1] - probs[:, -2])


class StateDependentNoise(NoiseModel):
    """Flip probability ``0.5 * u ** beta`` at a state of expert uncertainty ``u`` in [0, 1].

    Labels where the expert is torn between actions (``u`` near 1) are close to coin flips;
    labels where it is sure (``u`` near 0) are rarely flipped. ``beta`` is solved so that the
    mean flip probability over ``reference_uncertainty`` (uncertainties of states drawn from
    the distribution the labels will come from) equals ``mean_rate``.
    """

    needs_uncertainty = True

    def __init__(self, mean_rate: float, reference_uncertainty: np.ndarray):
        self._mean_rate = _check_rate("mean_rate", mean_rate)
        reference = np.clip(np.asarray(reference_uncertainty, dtype=np.float64), 0.0, 1.0)
        if reference.size == 0:
            raise ValueError("reference_uncertainty must hold at least one value")
        if self._mean_rate == 0.0:
            self.beta = np.inf
            return
        attainable = 0.5 * float(np.mean(reference > 0))
        if self._mean_rate >= attainable:
            raise ValueError(
                f"mean_rate {self._mean_rate} is not attainable: at most {attainable:.4f} on "
                "this reference, where the expert is certain (uncertainty 0) on "
                f"{np.mean(reference == 0):.1%} of the states"
            )

        def excess(log_beta: float) -> float:
            return 0.5 * float(np.mean(reference ** np.exp(log_beta))) - self._mean_rate

        self.beta = float(np.exp(brentq(excess, -30.0, 30.0, xtol=1e-12)))

    @property
    def mean_rate(self) -> float:
        return self._mean_rate

    def flip_probabilities(
        self, true_labels: np.ndarray | None, uncertainty: np.ndarray | None = None
    ) -> np.ndarray:
        if uncertainty is None:
            raise ValueError("StateDependentNoise needs the expert's uncertainty at each state")
        u = np.clip(np.asarray(uncertainty, dtype=np.float64), 0.0, 1.0)
        if np.isinf(self.beta):
            return np.zeros_like(u)
        return 0.5 * u**self.beta

    def __repr__(self) -> str:
        return f"StateDependentNoise(mean_rate={self._mean_rate}, beta={self.beta:.4g})"


NOISE_KINDS = ("symmetric", "asymmetric", "state_dependent")
