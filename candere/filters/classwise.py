"""Class-wise small-loss selection: the low-loss share kept within each label class.

CANDERE's filter ranks the whole minibatch by the classifier's loss and keeps the lowest
``ceil((1 - p) m)``. A classifier that leans to one label fills that share with it: on
CartPole the filtered batches held 75-80 % +1 labels while only about 60 % were right, and on
DoorKey (one +1 action of 7) the pretrained classifier rejects the +1 labels, so the actor
hardly ever hears "this was the expert's action" (docs/reproduction.md, "Why the 40 %
CartPole claims fail here" and "What is left"). Ranked within each class, the share kept is
``ceil((1 - p) m_c)`` of the ``m_c`` pairs labelled ``c`` in {-1, +1}, so the labels' mix
survives the filter; symmetric noise flips each class's labels at the same rate ``p``, which
is what makes a per-class remember rate of ``1 - p`` the right one. With relabelling the
``round(R' p m_c)`` highest-loss pairs of each class are flipped.
"""

from __future__ import annotations

import numpy as np

from candere.filters.noise_filter import NoiseFilter, Selection, selection_sizes

LABEL_CLASSES = (1, -1)
"""The label classes, in the order their selections are made."""


def class_wise_sizes(labels: np.ndarray, noise_rate: float, relabel_rate: float
                     ) -> dict[int, tuple[int, int]]:
    """``{class: (kept, flipped)}`` for the labels ``(m,)``:
    :func:`candere.filters.noise_filter.selection_sizes` of each class's count ``m_c`` (a class
    absent from the batch keeps and flips nothing)."""
    labels = np.asarray(labels)
    if not np.isin(labels, LABEL_CLASSES).all():
        raise ValueError(f"labels must be -1 or +1, got {sorted(set(np.unique(labels).tolist()) - {-1, 1})}")
    out = {}
    for value in LABEL_CLASSES:
        count = int(np.sum(labels == value))
        out[value] = selection_sizes(count, noise_rate, relabel_rate) if count else (0, 0)
    return out


class ClassWiseFilter(NoiseFilter):
    """Small-loss selection within each label class (``classwise_coach``); the arguments are
    :class:`candere.filters.noise_filter.NoiseFilter`'s (the algorithm's classifier is frozen: ``online``
    False, no relabelling)."""

    def select(self, states: np.ndarray, actions: np.ndarray, labels: np.ndarray) -> Selection:
        """Rank pairs ``(m, obs_dim)``, ``(m,)`` of labels ``(m,)`` by loss within each class."""
        losses, predicted = self.ranking(states, actions, labels)
        return self.rank(losses, labels, predicted)

    def rank(self, losses: np.ndarray, labels: np.ndarray, predicted: np.ndarray) -> Selection:
        """The selection from per-pair losses ``(m,)``, labels ``(m,)`` and predictions ``(m,)``:
        ``clean`` = each class's lowest-loss share, merged lowest loss first; ``flipped`` =
        each class's highest-loss pairs (with relabelling), merged highest loss first."""
        labels = np.asarray(labels)
        sizes = class_wise_sizes(labels, self.noise_rate, self.relabel_rate)
        order = np.argsort(losses, kind="stable")
        kept = np.zeros(len(labels), dtype=bool)
        flip = np.zeros(len(labels), dtype=bool)
        for value, (n_clean, n_flip) in sizes.items():
            members = order[labels[order] == value]  # this class, lowest loss first
            kept[members[:n_clean]] = True
            if self.relabel and n_flip:
                flip[members[::-1][:n_flip]] = True
        clean = order[kept[order]]
        flipped = order[::-1][flip[order[::-1]]]
        return Selection(clean, flipped, np.concatenate([labels[clean], -labels[flipped]]),
                         predicted, np.asarray(losses))

