"""Deep TAMER (Warnell et al. 2018): regress a model H(s, a) of the teacher's feedback.

H is an MLP giving one value per action (the appendix's "Q function" rows: 2 x 1024,
ReLU). The agent acts greedily on H, with epsilon-greedy exploration during training; at
evaluation it acts greedily, or, with ``eval_policy="sample"``, by its epsilon-greedy policy.
Credit: a feedback event with label ``f`` is spread over the
steps of its eligibility window with the same trace weights as Deep COACH, ``lambda^k``
for the step ``k`` steps before the queried one (``k = 0`` newest, weight 1), so that
TAMER and COACH see the same credit assignment (Warnell et al. spread credit with a
delay distribution over recent steps; the exponential window is the discrete stand-in,
see docs/reading.md). The loss of a minibatch is

    L = (1 / m) * sum_events sum_k lambda^k * (H(s_k, a_k) - f)^2 .
"""

from __future__ import annotations

import numpy as np
import torch

from candere.config import RunConfig
from candere.feedback.buffer import FeedbackBatch
from candere.learners.base import UpdateResult, WindowLearner


class TamerLearner(WindowLearner):
    """H-model trained by weighted squared error on feedback events, acting epsilon-greedily.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden widths of H (paper: 2 x 1024, ReLU).
        lr: Adam learning rate.
        window, trace_decay: credit window and its decay (as Deep COACH).
        epsilon: probability of a uniformly random action during training.
        optimizer: ``"adam"`` or ``"sgd"``.

    Deep COACH's entropy bonus has no counterpart here (H is a regression model, its policy
    argmax H), so ``RunConfig.entropy_coef`` is not used by TAMER.
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = RunConfig.actor_hidden,
        lr: float = RunConfig.actor_lr,
        window: int = RunConfig.window,
        trace_decay: float = RunConfig.trace_decay,
        epsilon: float = RunConfig.tamer_epsilon,
        optimizer: str = RunConfig.actor_optimizer,
    ):
        super().__init__(obs_dim, n_actions, hidden, lr, window, trace_decay, optimizer)
        self.epsilon = float(epsilon)

    @torch.no_grad()
    def values(self, obs: np.ndarray) -> np.ndarray:
        """H(s, .) for observations ``(n, obs_dim)``: shape ``(n, n_actions)``."""
        return self.network(torch.as_tensor(obs)).numpy()

    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """The epsilon-greedy policy on H for observations ``(n, obs_dim)``: ``(n, n_actions)``."""
        return self.probabilities_from_values(self.values(obs))

    def probabilities_from_values(self, values: np.ndarray) -> np.ndarray:
        """The epsilon-greedy policy of H values ``(n, n_actions)``: ``(n, n_actions)``."""
        probs = np.full(values.shape, self.epsilon / self.n_actions)
        probs[np.arange(len(values)), values.argmax(axis=1)] += 1.0 - self.epsilon
        return probs

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Epsilon-greedy action for one observation; returns it and its log-probability."""
        return self.act_from_values(self.values(obs[None])[0], rng)

    def act_from_values(self, values: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Epsilon-greedy action on H(s, .) ``(n_actions,)``; returns it and its log-probability."""
        greedy = int(values.argmax())
        explore = self.epsilon / self.n_actions
        if rng.random() < self.epsilon:
            action = int(rng.integers(self.n_actions))
        else:
            action = greedy
        prob = (1.0 - self.epsilon + explore) if action == greedy else explore
        return action, float(np.log(prob))

    def loss(self, batch: FeedbackBatch) -> torch.Tensor:
        """The credit-weighted squared error of a batch (a scalar tensor)."""
        rows = self.window_rows(batch)
        predicted = self.network(rows.states).gather(1, rows.actions[:, None]).squeeze(1)
        return (rows.weights * (predicted - rows.labels) ** 2).sum() / len(batch.labels)

    def update(self, batch: FeedbackBatch, current_obs: np.ndarray | None = None) -> UpdateResult:
        """One optimiser step on ``batch``; its loss, entropy NaN (``current_obs`` is unused)."""
        loss = self.loss(batch)
        self.step_optimizer(loss)
        return UpdateResult(loss.item(), float("nan"))
