"""Deep COACH (Arumugam et al. 2019): policy gradient with feedback as the advantage.

Each feedback event carries the eligibility window of the ``W`` steps that led to it. For an
event with label ``f`` and window steps ``k = 0..W-1`` counted back from the queried step
(``k = 0`` newest), the loss is

    L = -f * sum_k  lambda^k * pi(a_k | s_k) / pi_old(a_k | s_k)

whose gradient is ``-f * sum_k lambda^k * ratio_k * grad log pi(a_k | s_k)``, with
``ratio_k`` the importance ratio against the behaviour probability stored when ``a_k`` was
taken (the trace of Arumugam et al.). A minibatch loss is the mean over its events.
Preloaded pairs, never acted on, carry the uniform policy's probability 1/|A| as their
behaviour probability (see ``candere.buffer``).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from candere.buffer import FeedbackBatch
from candere.learners.base import WindowLearner


class CoachLearner(WindowLearner):
    """Softmax policy ``pi_theta`` (an MLP) trained on feedback events with Adam.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden layer widths (the paper: 2 x 1024, ReLU).
        lr: Adam learning rate (paper: 5e-5).
        window: eligibility window length ``W`` (paper: 10).
        trace_decay: ``lambda`` (paper: 0.35).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = (1024, 1024),
        lr: float = 5e-5,
        window: int = 10,
        trace_decay: float = 0.35,
    ):
        super().__init__(obs_dim, n_actions, hidden, lr, window, trace_decay)

    @torch.no_grad()
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """pi(.|s) for observations ``(n, obs_dim)``: shape ``(n, n_actions)``."""
        return torch.softmax(self.network(torch.as_tensor(obs)), dim=-1).numpy()

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Sample an action for one observation ``(obs_dim,)``; returns it and log pi(a|s)."""
        probs = self.action_probabilities(obs[None])[0].astype(np.float64)
        action = int(rng.choice(self.n_actions, p=probs / probs.sum()))
        return action, float(np.log(max(probs[action], 1e-30)))

    def loss(self, batch: FeedbackBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """The COACH loss of a batch (a scalar tensor) and the mean policy entropy (nats)."""
        rows = self.window_rows(batch)
        log_probs_all = F.log_softmax(self.network(rows.states), dim=-1)
        log_probs = log_probs_all.gather(1, rows.actions[:, None]).squeeze(1)
        ratios = torch.exp(log_probs - rows.log_behaviour)
        loss = -(rows.labels * rows.weights * ratios).sum() / len(batch.labels)
        entropy = -(log_probs_all.exp() * log_probs_all).sum(dim=1).mean()
        return loss, entropy.detach()

    def update(self, batch: FeedbackBatch) -> dict[str, float]:
        """One Adam step on ``batch``; returns ``{"loss", "entropy"}``."""
        loss, entropy = self.loss(batch)
        self.step_optimizer(loss)
        return {"loss": loss.item(), "entropy": entropy.item()}
