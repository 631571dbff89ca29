"""References without feedback: what the clean pretraining set alone is worth as a policy.

Two policies built from the pretraining pairs only (the teacher is never asked afterwards),
evaluated like every learner (greedy and sampled, ``Run.evaluate``):

- :class:`ClassifierPolicy`: the pretrained feedback classifier acting alone,
  ``argmax_a P(+1 | s, a)``; sampled actions follow ``P(+1 | s, a) / sum_a' P(+1 | s, a')``;
- :func:`behaviour_clone`: the COACH actor trained by cross entropy on the expert's actions of
  the pretraining states (the pairs labelled +1), with the classifier's pretraining recipe
  (epochs, Adam learning rate, minibatch size), so both references see the data the same way.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from candere.feedback.buffer import FeedbackBatch
from candere.learners.base import UpdateResult
from candere.learners.coach import act_rows


class PairClassifier(Protocol):
    """What :class:`ClassifierPolicy` needs of a feedback classifier
    (:class:`candere.filters.classifier.FeedbackClassifier` is one): logits ``(n, 2)`` of the
    labels -1 / +1 for ``(states (n, obs_dim), actions (n,))``, its action count and weights.
    Declared here so that a learner imports no filter module."""

    n_actions: int

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> object: ...


class ClassifierPolicy:
    """The policy ``argmax_a P(+1 | s, a)`` of a (pretrained, frozen) feedback classifier.

    It has the acting and evaluation interface of the learners (``act``, ``greedy``,
    ``sample``, ``action_probabilities``, ``state_dict``); it never updates.
    """

    def __init__(self, classifier: PairClassifier):
        self.classifier = classifier
        self.n_actions = classifier.n_actions

    @torch.no_grad()
    def positive_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """``P(+1 | s, a)`` for observations ``(n, obs_dim)`` and every action: ``(n, n_actions)``."""
        obs = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        n = len(obs)
        states = obs.repeat_interleave(self.n_actions, dim=0)
        actions = torch.arange(self.n_actions).repeat(n)
        logits = self.classifier(states, actions)
        return torch.softmax(logits, dim=1)[:, 1].reshape(n, self.n_actions).numpy()

    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """``P(+1 | s, a) / sum_a' P(+1 | s, a')`` for observations ``(n, obs_dim)``: ``(n, n_actions)``
        (uniform where every action's ``P(+1)`` is 0)."""
        positive = self.positive_probabilities(obs).astype(np.float64)
        total = positive.sum(axis=1, keepdims=True)
        return np.where(total > 0, positive / np.where(total > 0, total, 1.0), 1.0 / self.n_actions)

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a P(+1 | s, a)`` for observations ``(n, obs_dim)``: ``(n,)`` (first on ties)."""
        return self.positive_probabilities(obs).argmax(axis=1)

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One action per observation ``(n, obs_dim)`` drawn from :meth:`action_probabilities`
        with one uniform draw of ``rng`` per row (inverse CDF): ``(n,)`` int64."""
        cumulative = np.cumsum(self.action_probabilities(obs), axis=1)
        draws = rng.random(len(cumulative))[:, None]
        return np.minimum((draws >= cumulative).sum(axis=1), self.n_actions - 1).astype(np.int64)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """A sampled action for one observation ``(obs_dim,)`` and its log-probability."""
        actions, log_probs = act_rows(self.action_probabilities(obs[None]), [rng])
        return int(actions[0]), float(log_probs[0])

    def update(self, batch: FeedbackBatch, current_obs: np.ndarray | None = None) -> UpdateResult:
        """Never called (a reference receives no feedback); an error if it is."""
        raise RuntimeError("the classifier reference does not learn from feedback")

    def state_dict(self) -> dict:
        """The classifier's weights."""
        return {"classifier": self.classifier.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.classifier.load_state_dict(state["classifier"])


def behaviour_clone(network: nn.Module, states: np.ndarray, actions: np.ndarray,
                    labels: np.ndarray, rng: np.random.Generator, *, epochs: int, lr: float,
                    batch_size: int) -> list[float]:
    """Fit ``network`` (observations ``(n, obs_dim)`` -> action logits) by cross entropy on the
    pairs labelled +1 of the pretraining set (``states`` ``(n, obs_dim)``, ``actions`` ``(n,)``,
    ``labels`` ``(n,)`` in {-1, +1}): each such pair is a state and the expert's action. Adam at
    ``lr``, ``epochs`` passes in shuffled minibatches of ``batch_size`` (shuffles from ``rng``).
    Returns the mean loss of each epoch."""
    if int(epochs) != epochs or epochs < 0:
        raise ValueError(f"cloning epochs must be an integer >= 0, got {epochs}")
    if int(batch_size) != batch_size or batch_size < 1:
        raise ValueError(f"cloning batch_size must be an integer >= 1, got {batch_size}")
    positive = np.asarray(labels) > 0
    if not positive.any():
        raise ValueError("behaviour cloning needs at least one pair labelled +1")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32)[positive])
    y = torch.as_tensor(np.asarray(actions, dtype=np.int64)[positive])
    optimizer = torch.optim.Adam(network.parameters(), lr=lr, foreach=True)
    history = []
    for _ in range(int(epochs)):
        order = torch.as_tensor(rng.permutation(len(y)))
        total = 0.0
        for start in range(0, len(y), batch_size):
            idx = order[start:start + batch_size]
            loss = F.cross_entropy(network(x[idx]), y[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        history.append(total / len(y))
    return history
