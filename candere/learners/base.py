"""What Deep COACH and Deep TAMER share: an MLP over observations, its optimiser, the trace window."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
import torch

from candere.config import ACTOR_OPTIMIZERS
from candere.feedback.buffer import FeedbackBatch
from candere.networks import actor_network


class WindowRows(NamedTuple):
    """The real (unmasked) steps of a batch's windows, flattened: ``R`` rows."""

    states: torch.Tensor
    """``(R, obs_dim)``."""
    actions: torch.Tensor
    """``(R,)`` int64."""
    log_behaviour: torch.Tensor
    """``(R,)``: log pi_old(a|s) at acting time (log 1/|A| for preloaded pairs)."""
    labels: torch.Tensor
    """``(R,)`` float: the label of the event each row belongs to."""
    weights: torch.Tensor
    """``(R,)``: trace weight ``lambda^k`` of each row (``k`` steps before its query)."""


class UpdateResult(NamedTuple):
    """What one learner update reports: the metrics ``learner/loss`` and ``learner/entropy``."""

    loss: float
    """The minibatch loss the step descended (regularised, for COACH)."""
    entropy: float
    """Mean policy entropy (nats) over the batch's window rows; NaN for a learner without a
    softmax policy (TAMER)."""


def build_optimizer(name: str, parameters: Iterable[torch.nn.Parameter], lr: float) -> torch.optim.Optimizer:
    """The actor's optimiser ``name`` (one of :data:`ACTOR_OPTIMIZERS`) over ``parameters``."""
    if name == "adam":
        return torch.optim.Adam(parameters, lr=lr, foreach=True)
    if name == "sgd":
        return torch.optim.SGD(parameters, lr=lr, foreach=True)
    raise ValueError(f"unknown actor_optimizer {name!r}; allowed: {', '.join(ACTOR_OPTIMIZERS)}")


ROW_EXACT_WIDTH = 8
"""numpy sums a row of this many entries or more pairwise when it is alone (1-D), left to right
when it is a row of a 2-D array, so :func:`inverse_cdf` is row-independent only below it."""


def inverse_cdf(probs: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling: one action ``(n,)`` int64 per row of pi(.|s) ``(n, n_actions)``,
    row ``i`` by the uniform draw ``draws[i]`` (the action whose cumulative probability, of
    the row in float64 divided by its sum, first exceeds the draw).

    With fewer than :data:`ROW_EXACT_WIDTH` actions a row's action does not depend on the
    other rows (numpy adds rows that short left to right, never pairwise), so the rows of
    several calls may be sampled in one.
    """
    probs = np.asarray(probs).astype(np.float64)
    cumulative = np.cumsum(probs / probs.sum(axis=1, keepdims=True), axis=1)
    chosen = (np.asarray(draws)[:, None] >= cumulative).sum(axis=1)
    return np.minimum(chosen, probs.shape[1] - 1).astype(np.int64)


class WindowLearner(ABC):
    """Base of the learners: ``network`` maps ``(n, obs_dim)`` to ``(n, n_actions)`` outputs.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden layer widths (ReLU).
        lr: learning rate of the optimiser.
        window: eligibility window length ``W``.
        trace_decay: ``lambda``; window slot ``j`` (oldest first) has weight ``lambda^(W-1-j)``.
        optimizer: ``"adam"`` or ``"sgd"`` (:data:`ACTOR_OPTIMIZERS`).
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...], lr: float,
                 window: int, trace_decay: float, optimizer: str = "adam"):
        self.n_actions = n_actions
        self.network = actor_network(obs_dim, hidden, n_actions)
        self.optimizer = build_optimizer(optimizer, self.network.parameters(), lr)
        self.trace_weights = torch.tensor(
            trace_decay ** np.arange(window - 1, -1, -1), dtype=torch.float32
        )

    def window_rows(self, batch: FeedbackBatch) -> WindowRows:
        """Flatten the batch's windows to their real steps, each with its event's label."""
        mask = torch.as_tensor(batch.mask)
        labels = torch.as_tensor(batch.labels, dtype=torch.float32)[:, None].expand_as(mask)
        return WindowRows(
            torch.as_tensor(batch.states)[mask],
            torch.as_tensor(batch.actions)[mask],
            torch.as_tensor(batch.log_behaviour)[mask],
            labels[mask],
            self.trace_weights[None, :].expand_as(mask)[mask],
        )

    @torch.no_grad()
    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """argmax of the network's outputs for each observation ``(n, obs_dim)``: ``(n,)``."""
        return self.network(torch.as_tensor(obs)).argmax(dim=-1).numpy()

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One action per observation ``(n, obs_dim)`` drawn from :meth:`action_probabilities`.

        Inverse-CDF sampling with one uniform draw of ``rng`` per row: ``(n,)`` int64.
        """
        return self.sample_from_probabilities(self.action_probabilities(obs), rng)

    def sample_from_probabilities(self, probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One action per row of pi(.|s) ``(n, n_actions)`` (as :meth:`sample`): ``(n,)`` int64."""
        return inverse_cdf(probs, rng.random(len(probs)))

    @abstractmethod
    def update(self, batch: FeedbackBatch, current_obs: np.ndarray | None = None) -> UpdateResult:
        """One optimiser step on ``batch``; ``current_obs`` ``(obs_dim,)`` is the agent's
        current state (COACH's entropy bonus)."""

    @abstractmethod
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """The behaviour policy's pi(.|s) for observations ``(n, obs_dim)``: ``(n, n_actions)``."""

    def step_optimizer(self, loss: torch.Tensor) -> None:
        """One optimiser step on ``loss``."""
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()

    def state_dict(self) -> dict:
        """Network weights and optimiser state."""
        return {"network": self.network.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
