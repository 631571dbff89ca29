"""An online estimate of the feedback noise rate p, for a filter that is not told p.

The paper's filter keeps the ``ceil((1 - p) m)`` lowest-loss pairs of a minibatch and assumes
p known (its assumption 2). A person as teacher has an unknown p. With a classifier of
accuracy ``a`` (the share of pairs whose predicted label equals the truth) judging labels
whose noise is symmetric and independent of the state, a fresh label disagrees with the
classifier's prediction when exactly one of the two is wrong::

    d = a p + (1 - a)(1 - p)      so      p = (d - (1 - a)) / (2 a - 1)     (a != 1/2)

``d`` is measured online: the share of incoming labels (each judged once, when it arrives,
before the classifier has trained on it) that the classifier disagrees with. ``a`` is
measured once, before any feedback, by k-fold cross-validation on the clean pretraining
pairs (each fold's states held out of a copy of the classifier trained on the others), so
the filter's own classifier is the same one a run told p would use. The estimate is clipped
to ``[0, MAX_ESTIMATE]`` (the filter needs p < 0.5).

Assumptions, and where the estimate is biased:

- noise symmetric and state-independent. Under state-dependent noise the errors concentrate
  where the classifier is also unsure, so the two errors are correlated, ``d`` is no longer
  ``a p + (1 - a)(1 - p)``, and p is under- or over-estimated (docs/human_teacher.md);
- the classifier's accuracy on the states the agent visits equals ``a`` measured on the
  pretraining distribution. Where the visited states differ (CartPole's uniform pretraining
  box, docs/reading.md) the visited-state accuracy is lower and ``p`` is over-estimated;
- the online classifier keeps the accuracy it had at pretraining (online training on
  filtered labels can move it either way).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from candere.filters.classifier import FeedbackClassifier, predicted_labels, pretrain_classifier

MAX_ESTIMATE = 0.49
"""Largest noise rate the estimator reports (the filter needs p < 0.5)."""
MIN_ACCURACY = 0.55
"""The accuracy used is at least this: at a = 1/2 the formula divides by zero, and near it
every sampling error of ``d`` is amplified by ``1 / (2a - 1)``."""
CV_FOLDS = 5
"""Folds of the cross-validation that measures the classifier's accuracy ``a``."""


def noise_rate_from_disagreement(disagreement: float, accuracy: float) -> float:
    """``p = (d - (1 - a)) / (2a - 1)``, clipped to ``[0, MAX_ESTIMATE]``.

    ``disagreement`` d and ``accuracy`` a are shares in [0, 1]; ``accuracy`` below
    :data:`MIN_ACCURACY` is raised to it.
    """
    for name, value in (("disagreement", disagreement), ("accuracy", accuracy)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must be a share in [0, 1], got {value}")
    a = max(float(accuracy), MIN_ACCURACY)
    p = (float(disagreement) - (1.0 - a)) / (2.0 * a - 1.0)
    return float(min(max(p, 0.0), MAX_ESTIMATE))


def cross_validated_accuracy(
    make_classifier: Callable[[], FeedbackClassifier], states: np.ndarray, actions: np.ndarray,
    labels: np.ndarray, rng: np.random.Generator, folds: int = CV_FOLDS, **pretrain_kwargs,
) -> float:
    """Accuracy of the classifier recipe on held-out pretraining pairs (k-fold, by state).

    ``make_classifier()`` builds a fresh :class:`FeedbackClassifier`; each fold's states
    (all pairs of a state go to the same fold, so a held-out pair's state was never seen)
    are held out of one copy trained with :func:`pretrain_classifier` (``pretrain_kwargs``)
    on the rest. Shapes: ``(n, obs_dim)``, ``(n,)``, ``(n,)`` labels in {-1, +1}. Returns the
    share of held-out pairs predicted right, over all folds.
    """
    _, state_of_pair = np.unique(np.asarray(states), axis=0, return_inverse=True)
    state_of_pair = state_of_pair.reshape(-1)
    n_states = int(state_of_pair.max()) + 1
    folds = min(int(folds), n_states)
    if folds < 2:
        raise ValueError(f"cross-validation needs at least 2 distinct pretraining states, got {n_states}")
    fold_of_state = rng.permutation(n_states) % folds
    right = 0
    for fold in range(folds):
        held = fold_of_state[state_of_pair] == fold
        classifier: FeedbackClassifier = make_classifier()
        pretrain_classifier(classifier, states[~held], actions[~held], labels[~held], rng, **pretrain_kwargs)
        right += int(np.sum(predicted_labels(classifier, states[held], actions[held]) == labels[held]))
    return right / len(labels)


class NoiseRateEstimator:
    """Running estimate of p from the classifier's disagreement with incoming labels.

    Args:
        accuracy: the classifier's accuracy ``a`` on held-out clean pairs, in [0, 1].
        prior: the estimate reported before any label arrived.
    """

    def __init__(self, accuracy: float, prior: float = 0.0):
        if not 0.0 <= accuracy <= 1.0:
            raise ValueError(f"classifier accuracy must be a share in [0, 1], got {accuracy}")
        if not 0.0 <= prior <= MAX_ESTIMATE:
            raise ValueError(f"prior noise rate must be in [0, {MAX_ESTIMATE}], got {prior}")
        self.accuracy = float(accuracy)
        self.prior = float(prior)
        self.seen = 0
        self.disagreed = 0

    def observe(self, predicted: np.ndarray, labels: np.ndarray) -> None:
        """Count fresh labels ``(k,)`` against the classifier's predictions ``(k,)`` (both in {-1, +1})."""
        predicted, labels = np.asarray(predicted).reshape(-1), np.asarray(labels).reshape(-1)
        if predicted.shape != labels.shape:
            raise ValueError(f"predicted and labels must have equal lengths, "
                             f"got {predicted.shape} and {labels.shape}")
        self.seen += len(labels)
        self.disagreed += int(np.sum(predicted != labels))

    @property
    def disagreement(self) -> float:
        """``d``: share of the labels seen that the classifier disagreed with (NaN before any)."""
        return self.disagreed / self.seen if self.seen else float("nan")

    @property
    def estimate(self) -> float:
        """The current estimate of p in ``[0, MAX_ESTIMATE]`` (``prior`` before any label)."""
        if not self.seen:
            return self.prior
        return noise_rate_from_disagreement(self.disagreement, self.accuracy)

    def state_dict(self) -> dict:
        """Counts and the accuracy, enough to continue exactly."""
        return {"accuracy": self.accuracy, "prior": self.prior,
                "seen": self.seen, "disagreed": self.disagreed}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.accuracy, self.prior = float(state["accuracy"]), float(state["prior"])
        self.seen, self.disagreed = int(state["seen"]), int(state["disagreed"])
