"""Pretraining datasets: a few expert-labelled states, augmented to every action.

Each of the ``n_states`` states drawn from the domain's pretraining distribution gives one
positive pair (the expert's action, +1) and ``n_actions - 1`` negative pairs (every other
action, -1): the paper's augmentation, which makes the classes imbalanced where there are
more than two actions (hence focal loss in DoorKey and LunarLander). The pairs are shuffled.
An optional ``label_noise`` flips each pair's label with that probability (the paper's
"noisy pretraining dataset" study); ``true_labels`` keeps the clean ones for metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from candere.environments.domains import Domain, Expert
from candere.feedback.noise import SymmetricNoise


@dataclass(frozen=True)
class LabelledPairs:
    """(state, action, label) pairs. ``true_labels`` is for metrics only."""

    states: np.ndarray
    """Shape ``(n, obs_dim)`` float32."""
    actions: np.ndarray
    """Shape ``(n,)`` int64."""
    labels: np.ndarray
    """Shape ``(n,)`` int64 in {-1, +1}: what learning code may use."""
    true_labels: np.ndarray
    """Shape ``(n,)`` int64 in {-1, +1}: the noise-free labels."""

    def __post_init__(self):
        n = len(self.actions)
        if not (len(self.states) == len(self.labels) == len(self.true_labels) == n):
            raise ValueError("states, actions, labels and true_labels must have equal lengths")

    def __len__(self) -> int:
        return len(self.actions)


def label_every_action(states: np.ndarray, teacher: Expert, n_actions: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every action of every state with the teacher's label (the paper's augmentation).

    ``states`` ``(n, obs_dim)`` -> pair states ``(n * n_actions, obs_dim)``, actions
    ``(n * n_actions,)`` int64 (0..n_actions-1 for each state in turn) and labels ``(n *
    n_actions,)`` int64: +1 for the expert's action, -1 for the others.
    """
    expert = np.asarray(teacher.act(states)).reshape(len(states))
    pair_states = np.repeat(states, n_actions, axis=0)
    pair_actions = np.tile(np.arange(n_actions, dtype=np.int64), len(states))
    truth = np.where(pair_actions == np.repeat(expert, n_actions), 1, -1).astype(np.int64)
    return pair_states, pair_actions, truth


def build_pretraining_dataset(
    domain: Domain,
    teacher: Expert,
    n_states: int,
    rng: np.random.Generator,
    label_noise: float = 0.0,
    sampler: str = "appendix",
) -> LabelledPairs:
    """``n_states * domain.n_actions`` shuffled pairs labelled by ``teacher``.

    States come from ``domain.sample_pretrain_states`` (``sampler``: a sampler name there);
    labels are +1 for the expert's action and -1 otherwise, then flipped with probability
    ``label_noise`` (symmetric, from ``rng``).
    """
    noise = SymmetricNoise(label_noise)  # validates the rate before any work
    if n_states < 1:
        raise ValueError(f"pretrain_size must be >= 1 state, got {n_states}")
    states = domain.sample_pretrain_states(n_states, rng, teacher, sampler)
    pair_states, pair_actions, truth = label_every_action(states, teacher, domain.n_actions)
    order = rng.permutation(len(truth))
    pair_states, pair_actions, truth = pair_states[order], pair_actions[order], truth[order]
    labels = noise(truth, rng) if label_noise > 0 else truth.copy()
    return LabelledPairs(pair_states.astype(np.float32), pair_actions, labels, truth)
