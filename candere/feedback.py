"""The feedback channel: when the teacher speaks, what it says, and how much it may say.

At every ``frequency``-th environment step (steps ``frequency - 1``, ``2 * frequency - 1``,
... counted from 0, so that a full eligibility window precedes the first query) the channel
asks the teacher about the agent's (state, action): the true label is +1 if the action is
the expert's deterministic action and -1 otherwise, and the noise model turns it into the
noisy label the agent sees. One query spends one unit of ``budget``; when the budget is
spent the channel stays silent. The first ``clean_first`` labels are passed noise-free (the
paper's Deep COACH baseline).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from candere.noise import NoiseModel, margin_uncertainty


@dataclass(frozen=True)
class Feedback:
    """One labelled query. ``true_label`` is for metrics only: no learning code may read it."""

    step: int
    """Environment step (from 0) at which the query was made."""
    noisy_label: int
    """The label the agent receives, in {-1, +1}."""
    true_label: int
    """The teacher's noise-free label, in {-1, +1}."""


def check_budget(budget: int | None) -> int | None:
    """``budget`` as an int, or ``None`` for unlimited; a negative budget is an error."""
    if budget is None:
        return None
    if int(budget) != budget or budget < 0:
        raise ValueError(f"budget must be None (unlimited) or an integer >= 0, got {budget}")
    return int(budget)


class FeedbackChannel:
    """Scripted teacher + noise model + schedule + budget, with its own seeded generator.

    Call :meth:`step` once per environment step with the observation the agent acted on
    (shape ``(obs_dim,)``) and its action; it returns a :class:`Feedback` on query steps and
    ``None`` otherwise.
    """

    def __init__(
        self,
        teacher,
        noise: NoiseModel,
        rng: np.random.Generator,
        frequency: int = 10,
        budget: int | None = None,
        clean_first: int = 0,
    ):
        if int(frequency) != frequency or frequency < 1:
            raise ValueError(f"frequency must be an integer >= 1, got {frequency}")
        if int(clean_first) != clean_first or clean_first < 0:
            raise ValueError(f"clean_first must be an integer >= 0, got {clean_first}")
        self.teacher = teacher
        self.noise = noise
        self.rng = rng
        self.frequency = int(frequency)
        self.budget = check_budget(budget)
        self.clean_first = int(clean_first)
        self.steps_seen = 0
        self.used = 0

    @property
    def exhausted(self) -> bool:
        """True once the budget is spent (never for an unlimited budget)."""
        return self.budget is not None and self.used >= self.budget

    @property
    def remaining(self) -> int | None:
        """Queries left, or ``None`` for an unlimited budget."""
        return None if self.budget is None else self.budget - self.used

    def is_query_step(self, step: int) -> bool:
        """Whether environment step ``step`` (from 0) is one at which the teacher is asked."""
        return step % self.frequency == self.frequency - 1

    def step(self, obs: np.ndarray, action: int) -> Feedback | None:
        """Advance one environment step; a :class:`Feedback` if the teacher is asked now."""
        step = self.steps_seen
        self.steps_seen += 1
        if not self.is_query_step(step) or self.exhausted:
            return None
        true_label = 1 if int(action) == int(self.teacher.act(obs)) else -1
        if self.used < self.clean_first:
            noisy_label = true_label
        else:
            uncertainty = None
            if self.noise.needs_uncertainty:
                uncertainty = margin_uncertainty(self.teacher.action_probabilities(obs))
            noisy_label = int(self.noise(np.array([true_label]), self.rng, uncertainty)[0])
        self.used += 1
        return Feedback(step=step, noisy_label=noisy_label, true_label=true_label)

    def state_dict(self) -> dict:
        """Counters and generator state, enough to continue exactly."""
        return {
            "steps_seen": self.steps_seen,
            "used": self.used,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.steps_seen = int(state["steps_seen"])
        self.used = int(state["used"])
        self.rng.bit_generator.state = state["rng"]
