"""The feedback channel: when the teacher speaks, what it says, and how much it may say.

At every ``frequency``-th environment step (steps ``frequency - 1``, ``2 * frequency - 1``,
... counted from 0, so that a full eligibility window precedes the first query) the channel
asks the teacher about the agent's (state, action): the true label is +1 if the action is
the expert's deterministic action and -1 otherwise, and the noise model turns it into the
noisy label the agent sees. One query spends one unit of ``budget``; when the budget is
spent the channel stays silent. The first ``clean_first`` labels are passed noise-free (the
paper's Deep COACH baseline).

A teacher that decides itself when to speak (a person at the web page of
:mod:`candere.teach`, or a recorded teaching run replayed by :mod:`candere.teachers.record`)
is a :class:`FeedbackSource` given to the same channel: it is shown every step's
(state, action) and returns a label or ``None`` ("nothing this step"); the channel keeps the
budget, asks the scripted teacher's expert for the reference label (metrics only) and returns
the same :class:`Feedback`. Its labels are already the person's, so no noise model or clean
start applies to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from candere.feedback.noise import NoiseModel, margin_uncertainty


@dataclass(frozen=True)
class Feedback:
    """One labelled query. ``true_label`` is for metrics only: no learning code may read it."""

    step: int
    """Environment step (from 0) at which the query was made."""
    noisy_label: int
    """The label the agent receives, in {-1, +1}."""
    true_label: int
    """The teacher's noise-free label, in {-1, +1}."""


class ScriptedTeacher(Protocol):
    """What the channel and the state-dependent noise model need of a scripted teacher: its
    action and its action distribution. :class:`candere.teachers.Teacher` (the PPO expert)
    is one; so is any scripted policy with both methods (it is then a
    :class:`candere.environments.domains.Expert` too)."""

    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """An ``int`` for one observation ``(obs_dim,)``, ``(n,)`` ints for a batch."""
        ...

    def action_probabilities(self, obs: np.ndarray) -> np.ndarray:
        """Shape ``(n_actions,)`` for one observation, ``(n, n_actions)`` for a batch."""
        ...


@runtime_checkable
class FeedbackSource(Protocol):
    """A teacher that chooses when to label: a person, or a recorded teaching run."""

    def label(self, step: int, obs: np.ndarray, action: int, accepting: bool) -> int | None:
        """The label in {-1, +1} for step ``step`` (from 0) of the run, or ``None``.

        Called at every environment step with the observation ``(obs_dim,)`` the agent acted
        on and its action. ``accepting`` is False once the budget is spent: the channel then
        discards any label (a person's page shows that the budget is used up).
        """
        ...


def check_label(label: object, step: int) -> int:
    """``label`` as an int in {-1, +1}; anything else is an error naming the step."""
    if label not in (-1, 1) or isinstance(label, bool):
        raise ValueError(f"a feedback label must be -1 or +1, got {label!r} at step {step}")
    return int(label)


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
    ``None`` otherwise. The first ``clean_first`` labels skip the noise model (Deep COACH's
    clean start); ``clean_flip`` flips each of them with that probability instead (0: they
    are noise-free). With a ``source`` (:class:`FeedbackSource`), the source decides at
    every step whether there is a label and which; ``teacher`` then gives only the reference
    (true) label, for metrics.
    """

    def __init__(
        self,
        teacher: ScriptedTeacher,
        noise: NoiseModel,
        rng: np.random.Generator,
        frequency: int = 10,
        budget: int | None = None,
        clean_first: int = 0,
        source: FeedbackSource | None = None,
        clean_flip: float = 0.0,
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
        if not 0.0 <= clean_flip < 0.5:
            raise ValueError(f"clean_flip must be in [0, 0.5), got {clean_flip}")
        self.clean_flip = float(clean_flip)
        if source is not None and not isinstance(source, FeedbackSource):
            raise TypeError(f"source must have a label(step, obs, action, accepting) method, got {source!r}")
        self.source = source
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

    @property
    def asks_now(self) -> bool:
        """Whether the next :meth:`step` asks the scripted teacher (no ``source``)."""
        return self.source is None and self.is_query_step(self.steps_seen) and not self.exhausted

    def step(self, obs: np.ndarray, action: int, expert_action: int | None = None) -> Feedback | None:
        """Advance one environment step; a :class:`Feedback` if the teacher is asked now.

        ``expert_action``: the teacher's action on ``obs`` where the caller has already asked
        for it (a seed-batched run asks once for every seed's observation, :attr:`asks_now`);
        by default the channel asks the teacher itself."""
        step = self.steps_seen
        self.steps_seen += 1
        if self.source is not None:
            label = self.source.label(step, obs, int(action), not self.exhausted)
            if label is None or self.exhausted:
                return None
            label = check_label(label, step)
            true_label = 1 if int(action) == int(self.teacher.act(obs)) else -1  # metrics only
            self.used += 1
            return Feedback(step=step, noisy_label=label, true_label=true_label)
        if not self.is_query_step(step) or self.exhausted:
            return None
        expert = self.teacher.act(obs) if expert_action is None else expert_action
        true_label = 1 if int(action) == int(expert) else -1
        if self.used < self.clean_first:
            # drawn only when flipping can happen, so the noise-free start draws nothing
            flipped = self.clean_flip > 0 and self.rng.random() < self.clean_flip
            noisy_label = -true_label if flipped else true_label
        else:
            uncertainty = None
            if self.noise.needs_uncertainty:
                uncertainty = margin_uncertainty(self.teacher.action_probabilities(obs))
            noisy_label = int(self.noise(np.array([true_label]), self.rng, uncertainty)[0])
        self.used += 1
        return Feedback(step=step, noisy_label=noisy_label, true_label=true_label)

    def state_dict(self) -> dict:
        """Counters and generator state, enough to continue exactly."""
        state = {
            "steps_seen": self.steps_seen,
            "used": self.used,
            "rng": self.rng.bit_generator.state,
        }
        if hasattr(self.source, "state_dict"):
            state["source"] = self.source.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.steps_seen = int(state["steps_seen"])
        self.used = int(state["used"])
        self.rng.bit_generator.state = state["rng"]
        if hasattr(self.source, "load_state_dict"):
            self.source.load_state_dict(state["source"])
