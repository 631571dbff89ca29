"""Deep COACH (Arumugam et al. 2019): policy gradient with feedback as the advantage.

Each feedback event carries the eligibility window of the ``W`` steps that led to it. For an
event with label ``f`` and window steps ``k = 0..W-1`` counted back from the queried step
(``k = 0`` newest), the loss is

    L = -f * sum_k  lambda^k * pi(a_k | s_k) / pi_old(a_k | s_k)

whose gradient is ``-f * sum_k lambda^k * ratio_k * grad log pi(a_k | s_k)``, with
``ratio_k`` the importance ratio against the behaviour probability stored when ``a_k`` was
taken (the trace of Arumugam et al.). A minibatch loss is the mean over its events.
Preloaded pairs, never acted on, carry the uniform policy's probability 1/|A| as their
behaviour probability (see ``candere.feedback.buffer``).

Entropy regularisation (Algorithm 1 of Arumugam et al.: ``e_bar <- e_bar / m + beta * grad
H(pi(.|s_t))``, then ``theta <- theta + alpha * e_bar``) subtracts ``beta * H`` from the loss,
with ``H`` the policy's entropy (nats) either at the agent's current state ``s_t``
(``placement="current"``, as published) or averaged over the minibatch's window rows
(``placement="batch"``). With ``optimizer="sgd"`` the step is exactly the published one.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from candere.config import ENTROPY_PLACEMENTS, RunConfig
from candere.feedback.buffer import FeedbackBatch
from candere.learners.base import UpdateResult, WindowLearner


def softmax_entropy(log_probs: torch.Tensor) -> torch.Tensor:
    """Entropy (nats) of each row of log-probabilities ``(n, n_actions)``: shape ``(n,)``."""
    return -(log_probs.exp() * log_probs).sum(dim=1)


CHOICE_ATOL = 1e-9
"""Largest ``|sum(p) - 1|`` of a normalised row that :func:`act_rows` samples itself: well
inside ``Generator.choice``'s tolerance ``sqrt(eps)`` (1.5e-8), so every row it takes is one
``choice`` would accept; other rows go to ``choice`` (and its error)."""


def _row_sums(values: np.ndarray) -> np.ndarray:
    """``(n,)`` sums of the rows of ``values`` ``(n, k)``, each bit for bit ``row.sum()``.

    numpy sums a 1-D array of fewer than 8 entries left to right, as a row-wise reduction
    does; from 8 entries on a 1-D sum is pairwise, so such rows are summed one by one.
    """
    if values.shape[1] < 8:
        return values.sum(axis=1)
    return np.array([row.sum() for row in values])


def act_rows(probs: np.ndarray, rngs: list[np.random.Generator]) -> tuple[np.ndarray, np.ndarray]:
    """One action per row of pi(.|s) ``(n, n_actions)``, row ``i`` drawn from ``rngs[i]``,
    exactly as ``rngs[i].choice(n_actions, p=q)`` draws it, ``q`` the row in float64 divided
    by its sum; returns the actions ``(n,)`` int64 and log pi(a|s) ``(n,)`` float64 (of the
    float64 row before normalising, floored at 1e-30).

    ``Generator.choice`` with ``p`` checks ``p``, then takes ``cdf = cumsum(q)``,
    ``cdf /= cdf[-1]`` and returns ``searchsorted(cdf, random(), side="right")``: the number
    of ``cdf`` entries ``<= u`` (``cdf`` is non-decreasing). The same arithmetic here is
    vectorised over the rows, with one ``random()`` per row: the same draw, the same action,
    without ``choice``'s per-call argument checks (about 10 us).
    """
    probs = np.asarray(probs).astype(np.float64)
    q = probs / _row_sums(probs)[:, None]
    valid = np.isfinite(q).all(axis=1) & (q >= 0.0).all(axis=1) & (
        np.abs(_row_sums(q) - 1.0) <= CHOICE_ATOL)
    if valid.all():
        cdf = np.cumsum(q, axis=1)
        cdf /= cdf[:, -1:]
        draws = np.array([rng.random() for rng in rngs])  # (n,) in row order, as choice draws
        actions = np.count_nonzero(cdf <= draws[:, None], axis=1).astype(np.int64)
    else:  # choice itself, row by row: it raises its error on the invalid row
        actions = np.array([rng.choice(q.shape[1], p=row) for row, rng in zip(q, rngs, strict=True)],
                           dtype=np.int64)
    log_probs = np.log(np.maximum(probs[np.arange(len(q)), actions], 1e-30))
    return actions, log_probs


class CoachLearner(WindowLearner):
    """Softmax policy ``pi_theta`` (an MLP) trained on feedback events.

    Args:
        obs_dim, n_actions: sizes of the observation vector and the action set.
        hidden: hidden layer widths (the paper: 2 x 1024, ReLU).
        lr: learning rate (paper: 5e-5).
        window: eligibility window length ``W`` (paper: 10).
        trace_decay: ``lambda`` (paper: 0.35).
        optimizer: ``"adam"`` or ``"sgd"`` (the published plain step).
        entropy_coef: ``beta`` of the entropy bonus (0: none; published implementations 1.5).
        entropy_placement: ``"current"`` or ``"batch"`` (:data:`ENTROPY_PLACEMENTS`).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = RunConfig.actor_hidden,
        lr: float = RunConfig.actor_lr,
        window: int = RunConfig.window,
        trace_decay: float = RunConfig.trace_decay,
        optimizer: str = RunConfig.actor_optimizer,
        entropy_coef: float = 0.0,
        entropy_placement: str = RunConfig.entropy_placement,
    ):
        if entropy_placement not in ENTROPY_PLACEMENTS:
            raise ValueError(f"unknown entropy_placement {entropy_placement!r}; "
                             f"allowed: {', '.join(ENTROPY_PLACEMENTS)}")
        if not entropy_coef >= 0.0:
            raise ValueError(f"entropy_coef must be >= 0, got {entropy_coef}")
        super().__init__(obs_dim, n_actions, hidden, lr, window, trace_decay, optimizer)
        self.entropy_coef = float(entropy_coef)
        self.entropy_placement = entropy_placement

    @torch.no_grad()
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """pi(.|s) for observations ``(n, obs_dim)``: shape ``(n, n_actions)``."""
        return torch.softmax(self.network(torch.as_tensor(obs)), dim=-1).numpy()

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Sample an action for one observation ``(obs_dim,)``; returns it and log pi(a|s)."""
        return self.act_from_probabilities(self.action_probabilities(obs[None])[0], rng)

    def act_from_probabilities(self, probs: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
        """Sample an action from pi(.|s) ``(n_actions,)``; returns it and log pi(a|s)."""
        actions, log_probs = act_rows(probs[None], [rng])
        return int(actions[0]), float(log_probs[0])

    def loss(self, batch: FeedbackBatch, current_obs: np.ndarray | None = None
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """The regularised COACH loss of a batch (scalar) and the batch rows' mean entropy.

        ``current_obs`` ``(obs_dim,)``: the agent's current state, needed when the entropy
        bonus is on and placed at ``"current"``. The returned entropy (nats, detached) is
        the metric ``learner/entropy``: the mean over the batch's window rows.
        """
        rows = self.window_rows(batch)
        at_current = self.entropy_coef > 0.0 and self.entropy_placement == "current"
        states = rows.states
        if at_current:
            if current_obs is None:
                raise ValueError("entropy_placement 'current' needs the current observation")
            # One forward pass for the rows and the current state together.
            current = torch.as_tensor(np.asarray(current_obs, dtype=np.float32).reshape(1, -1))
            states = torch.cat([states, current])
        log_probs_all = F.log_softmax(self.network(states), dim=-1)
        if at_current:
            log_probs_all, log_probs_current = log_probs_all[:-1], log_probs_all[-1:]
        log_probs = log_probs_all.gather(1, rows.actions[:, None]).squeeze(1)
        ratios = torch.exp(log_probs - rows.log_behaviour)
        loss = -(rows.labels * rows.weights * ratios).sum() / len(batch.labels)
        batch_entropy = softmax_entropy(log_probs_all).mean()
        if at_current:
            loss = loss - self.entropy_coef * softmax_entropy(log_probs_current)[0]
        elif self.entropy_coef > 0.0:
            loss = loss - self.entropy_coef * batch_entropy
        return loss, batch_entropy.detach()

    def update(self, batch: FeedbackBatch, current_obs: np.ndarray | None = None) -> UpdateResult:
        """One optimiser step on ``batch``; its loss and the batch rows' mean entropy."""
        loss, entropy = self.loss(batch, current_obs)
        self.step_optimizer(loss)
        return UpdateResult(loss.item(), entropy.item())
