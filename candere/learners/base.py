"""What Deep COACH and Deep TAMER share: an MLP over observations, Adam, the trace window."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from candere.buffer import FeedbackBatch
from candere.classifier import mlp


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


class WindowLearner:
    """Base of the learners: ``network`` maps ``(n, obs_dim)`` to ``(n, n_actions)`` outputs.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden layer widths (ReLU).
        lr: Adam learning rate.
        window: eligibility window length ``W``.
        trace_decay: ``lambda``; window slot ``j`` (oldest first) has weight ``lambda^(W-1-j)``.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...], lr: float,
                 window: int, trace_decay: float):
        self.n_actions = n_actions
        self.network = mlp((obs_dim, *hidden, n_actions))
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=lr, foreach=True)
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

    def step_optimizer(self, loss: torch.Tensor) -> None:
        """One Adam step on ``loss``."""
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
