"""The learner of an algorithm (:attr:`candere.algorithms.AlgorithmSpec.learner`): the Deep
COACH actor or the Deep TAMER H-model, sized and set from a run's config."""

from __future__ import annotations

from typing import TYPE_CHECKING

from candere.algorithms import get_algorithm
from candere.learners.coach import CoachLearner
from candere.learners.tamer import TamerLearner

if TYPE_CHECKING:
    from candere.config import RunConfig
    from candere.environments.domains import Domain


def build_learner(config: RunConfig, domain: Domain,
                  input_dim: int | None = None) -> CoachLearner | TamerLearner:
    """The learner of the (resolved) config's algorithm (COACH actor or TAMER H-model).

    ``input_dim``: length of the learner's input (default: the domain's observation size).
    """
    spec = get_algorithm(config.algorithm)
    input_dim = domain.obs_dim if input_dim is None else input_dim
    if spec.learner == "coach":
        return CoachLearner(
            input_dim, domain.n_actions, config.actor_hidden, config.actor_lr,
            config.window, config.trace_decay, config.actor_optimizer,
            config.entropy_coef, config.entropy_placement,
        )
    return TamerLearner(
        input_dim, domain.n_actions, config.actor_hidden, config.actor_lr,
        config.window, config.trace_decay, config.tamer_epsilon, config.actor_optimizer,
    )
