"""Deep COACH (Arumugam et al. 2019): policy gradient with feedback as the advantage.

Each feedback event carries the eligibility window of the ``W`` steps that led to it. For an
event with label ``f`` and window steps ``k = 0..W-1`` counted back from the queried step
(``k = 0`` newest), the loss is

    L = -f * sum_k  lambda^k * pi(a_k | s_k) / pi_old(a_k | s_k)

whose gradient is ``-f * sum_k lambda^k * ratio_k * grad log pi(a_k | s_k)``, with
``ratio_k`` the importance ratio against the behaviour probability stored when ``a_k`` was
taken (the trace of Arumugam et al.). A minibatch loss is the mean over its events.
Preloaded pairs (no behaviour policy) enter with ratio 1.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from candere.buffer import FeedbackBatch
from candere.classifier import mlp


class CoachLearner:
    """Softmax policy ``pi_theta`` (an MLP) trained on feedback events with Adam.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden layer widths (the paper: 2 x 1024, ReLU).
        lr: Adam learning rate (paper: 5e-5).
        window: eligibility window length ``W`` (paper: 10).
        trace_decay: ``lambda`` (paper: 0.35).
    """

    uses_trace = True

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = (1024, 1024),
        lr: float = 5e-5,
        window: int = 10,
        trace_decay: float = 0.35,
    ):
        self.n_actions = n_actions
        self.network = mlp((obs_dim, *hidden, n_actions))
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=lr, foreach=True)
        # Window slots run oldest -> newest, so slot j has k = W - 1 - j.
        self.trace_weights = torch.tensor(
            trace_decay ** np.arange(window - 1, -1, -1), dtype=torch.float32
        )

    @torch.no_grad()
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """pi(.|s) for observations ``(n, obs_dim)``: shape ``(n, n_actions)``."""
        return torch.softmax(self.network(torch.as_tensor(obs)), dim=-1).numpy()

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Sample an action for one observation ``(obs_dim,)``; returns it and log pi(a|s)."""
        probs = self.action_probabilities(obs[None])[0].astype(np.float64)
        action = int(rng.choice(self.n_actions, p=probs / probs.sum()))
        return action, float(np.log(max(probs[action], 1e-30)))

    @torch.no_grad()
    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """Most likely action for each observation ``(n, obs_dim)``: shape ``(n,)``."""
        return self.network(torch.as_tensor(obs)).argmax(dim=-1).numpy()

    def loss(self, batch: FeedbackBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """The COACH loss of a batch (a scalar tensor) and the mean policy entropy (nats)."""
        mask = torch.as_tensor(batch.mask)
        states = torch.as_tensor(batch.states)[mask]
        actions = torch.as_tensor(batch.actions)[mask]
        log_old = torch.as_tensor(batch.log_behaviour)[mask]
        labels = torch.as_tensor(batch.labels, dtype=torch.float32)[:, None].expand_as(mask)[mask]
        weights = self.trace_weights[None, :].expand_as(mask)[mask]
        log_probs_all = F.log_softmax(self.network(states), dim=-1)
        log_probs = log_probs_all.gather(1, actions[:, None]).squeeze(1)
        log_old = torch.where(torch.isnan(log_old), log_probs.detach(), log_old)
        ratios = torch.exp(log_probs - log_old)
        loss = -(labels * weights * ratios).sum() / len(batch.labels)
        entropy = -(log_probs_all.exp() * log_probs_all).sum(dim=1).mean()
        return loss, entropy.detach()

    def update(self, batch: FeedbackBatch) -> dict[str, float]:
        """One Adam step on ``batch``; returns ``{"loss", "entropy"}``."""
        loss, entropy = self.loss(batch)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {"loss": loss.item(), "entropy": entropy.item()}

    def state_dict(self) -> dict:
        """Network weights and optimiser state."""
        return {"network": self.network.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
