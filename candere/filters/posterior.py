"""The posterior label weight: every label kept, weighted by its expected true value.

CANDERE's filter turns the classifier's judgement into hard decisions (keep the low-loss
share, flip the highest-loss pairs, drop the rest). Where the classifier is wrong it is wrong
in whole regions of the state space, and keep / flip teaches the actor the wrong action there
every time (docs/reproduction.md, "Why the 40 % CartPole claims fail here", point 2). The
posterior filter keeps every label and weighs it by what the label and the classifier say
together. With ``c`` the classifier's probability of the observed label ``f`` and ``p`` the
noise rate (a label is flipped with probability ``p``, independently of the classifier)::

    P(correct) = (1 - p) c / ((1 - p) c + p (1 - c))
    E[true label] = f * (2 P(correct) - 1)

and the actor's update weighs the event by ``E[true label]`` (a real number in [-1, 1])
instead of ``f``. A classifier at chance (``c = 1/2``) gives ``f (1 - 2p)``: Deep COACH's
update scaled by ``1 - 2p``, so an uninformative classifier costs nothing; a confident one
that disagrees with the label (``c < p``) turns it round. The classifier is frozen (no online
training). ``p`` is assumed known (``assumed_noise``) or estimated online
(``assumed_noise="estimate"``, :mod:`candere.filters.noise_estimate`).
"""

from __future__ import annotations

import numpy as np

from candere.filters.classifier import FeedbackClassifier
from candere.filters.noise_estimate import NoiseRateEstimator
from candere.filters.noise_filter import NoiseFilter, Selection


def correct_probability(c: np.ndarray, p: float) -> np.ndarray:
    """``P(correct) = (1 - p) c / ((1 - p) c + p (1 - c))`` for the classifier's probabilities
    ``c`` ``(m,)`` of the observed labels and a noise rate ``p`` in [0, 0.5); float64 ``(m,)``.
    Where the denominator is 0 (``c = 0`` and ``p = 0``) the label is right: 1."""
    c = np.asarray(c, dtype=np.float64)
    if not 0.0 <= p < 0.5:
        raise ValueError(f"noise rate p must be in [0, 0.5), got {p}")
    if np.any((c < 0.0) | (c > 1.0)):
        raise ValueError(f"classifier probabilities must be in [0, 1], got values in "
                         f"[{c.min()}, {c.max()}]")
    right, flipped = (1.0 - p) * c, p * (1.0 - c)
    total = right + flipped
    return np.where(total > 0, right / np.where(total > 0, total, 1.0), 1.0)


def expected_labels(labels: np.ndarray, c: np.ndarray, p: float) -> np.ndarray:
    """``f (2 P(correct) - 1)`` for observed labels ``f`` ``(m,)`` in {-1, +1}: the expected
    true label given the label and the classifier, float64 ``(m,)`` in [-1, 1]."""
    labels = np.asarray(labels)
    if not np.isin(labels, (-1, 1)).all():
        raise ValueError(f"labels must be -1 or +1, got {sorted(set(np.unique(labels).tolist()) - {-1, 1})}")
    return labels * (2.0 * correct_probability(c, p) - 1.0)


class PosteriorFilter(NoiseFilter):
    """The frozen classifier's posterior in front of the learner (``posterior_coach``).

    Args:
        classifier: the pretrained :class:`FeedbackClassifier` (not trained further).
        noise_rate: the assumed rate ``p`` in [0, 0.5), or a :class:`NoiseRateEstimator`.
    """

    def __init__(self, classifier: FeedbackClassifier, noise_rate: float | NoiseRateEstimator):
        super().__init__(classifier, noise_rate, relabel_rate=0.0, relabel=False, online=False)

    def select(self, states: np.ndarray, actions: np.ndarray, labels: np.ndarray) -> Selection:
        """Weigh every pair ``(m, obs_dim)``, ``(m,)`` of labels ``(m,)`` (:meth:`rank`)."""
        losses, predicted = self.ranking(states, actions, labels)
        return self.rank(losses, labels, predicted)

    def rank(self, losses: np.ndarray, labels: np.ndarray, predicted: np.ndarray) -> Selection:
        """The selection from the classifier's cross entropies ``(m,)`` of the labels ``(m,)``
        (``c = exp(-loss)``) and its predictions ``(m,)``: every pair, with its expected true
        label; ``clean`` = the pairs with ``P(correct) >= 1/2`` (lowest loss first),
        ``flipped`` = those below (highest loss first), whose weight's sign opposes the label."""
        losses = np.asarray(losses)
        weights = expected_labels(labels, np.exp(-losses.astype(np.float64)), self.noise_rate)
        agrees = weights * labels >= 0
        order = np.argsort(losses, kind="stable")
        clean = order[agrees[order]]
        flipped = order[::-1][~agrees[order[::-1]]]
        return Selection(clean, flipped, np.concatenate([weights[clean], weights[flipped]]),
                         predicted, losses)
