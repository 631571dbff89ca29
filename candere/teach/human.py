"""The person as teacher: a :class:`candere.feedback.channel.FeedbackSource` fed by key presses.

The run's thread calls :meth:`HumanTeacher.label` at every environment step. The call shows
the step (the observation the agent acted on and its action) and waits for the step's share
of time (``1 / speed`` seconds; while paused, until the person resumes or asks for one
step); a +1 / -1 pressed for that step in that time is the step's label. Before the label
reaches the run it is written to the teaching record (:mod:`candere.teachers.record`)
with the expert's label of the same (state, action), which serves only the page's
"agreement with the expert" (the person's measured noise rate) and the record: the run
learns from the person's label alone.

The web server's threads call the other methods. Every request names the step it is about
and carries the teacher's token, so a replayed or stale request (a step already labelled or
no longer shown, another page's token) is refused with :class:`TeachError` and changes
nothing. One teacher per run: a second page is refused while the first one is connected;
a page that stops polling for ``heartbeat_timeout`` seconds counts as closed, and closing
the page pauses the run.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from candere.teachers.record import RecordWriter

if TYPE_CHECKING:
    from candere.environments.domains import Expert

MIN_SPEED, MAX_SPEED = 0.25, 60.0
"""Allowed speeds, in environment steps per second."""


class TeachError(Exception):
    """A request the teacher refuses; ``status`` is the HTTP status the server answers with."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Shown:
    """The step on the page."""

    step: int
    """Environment step from 0."""
    obs: np.ndarray
    """The observation the agent acted on, ``(obs_dim,)``."""
    action: int
    """The action the agent took."""
    accepting: bool
    """False once the budget is spent."""


def check_speed(speed: object) -> float:
    """``speed`` (steps per second) as a float in [MIN_SPEED, MAX_SPEED]."""
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not MIN_SPEED <= speed <= MAX_SPEED:
        raise TeachError(400, f"speed must be a number of steps per second in [{MIN_SPEED}, {MAX_SPEED}], "
                              f"got {speed!r}")
    return float(speed)


class HumanTeacher:
    """Key presses of one person at a time, turned into labels of the step shown.

    Args:
        expert: the domain's expert (``act(obs) -> int``), for the reference label only.
        record: where every label is written before it reaches the run (or ``None``).
        window: returns the run's current eligibility window, ``[(obs, action, log_prob), ...]``
            oldest first (for the record).
        speed: environment steps per second while running.
        heartbeat_timeout: seconds without a request from the page after which it counts as closed.
        clock: monotonic clock in seconds (tests pass a fake one).
    """

    def __init__(self, expert: Expert, record: RecordWriter | None = None,
                 window: Callable[[], list] | None = None, speed: float = 4.0,
                 heartbeat_timeout: float = 3.0, clock: Callable[[], float] = time.monotonic):
        self.expert = expert
        self.record = record
        self.window = window or (lambda: [])
        self.speed = check_speed(speed)
        self.heartbeat_timeout = float(heartbeat_timeout)
        self.clock = clock
        self._cond = threading.Condition()
        self.shown: Shown | None = None
        self._pending: tuple[int, float] | None = None
        self._labelled_step: int | None = None
        self.paused = True
        self._step_tokens = 0
        self.stopped = False
        self._token: str | None = None
        self._last_seen = 0.0
        self.labels = 0
        self.agreements = 0
        self.refused = 0

    # --- the run's side ----------------------------------------------------------------------

    def label(self, step: int, obs: np.ndarray, action: int, accepting: bool) -> int | None:
        """Show ``step`` and wait for the person; their label in {-1, +1}, or ``None``."""
        with self._cond:
            self.shown = Shown(int(step), np.array(obs, dtype=np.float32), int(action), bool(accepting))
            self._pending, self._labelled_step = None, None
            self._cond.notify_all()
            deadline = self.clock() + 1.0 / self.speed
            while not self.stopped:
                self._expire_session()
                if self.paused:
                    if self._step_tokens:
                        self._step_tokens -= 1
                        break
                    self._cond.wait(0.05)
                    deadline = self.clock() + 1.0 / self.speed
                    continue
                remaining = deadline - self.clock()
                if remaining <= 0:
                    break
                self._cond.wait(min(remaining, 0.05))
            pending, self._pending = self._pending, None
            if pending is None or not accepting:
                return None
            label, pressed = pending
            expert_label = 1 if int(action) == int(self.expert.act(obs)) else -1  # metrics only
            if self.record is not None:
                window = self.window()
                self.record.write(step=step, time=pressed, state=obs,
                                  window_states=np.stack([w[0] for w in window]) if window else obs[None],
                                  window_actions=[w[1] for w in window] if window else [action],
                                  action=action, label=label, expert_label=expert_label)
            self.labels += 1
            self.agreements += label == expert_label
            return label

    def stop(self) -> None:
        """End teaching: the step being shown takes a label already pressed, later steps none."""
        with self._cond:
            self.stopped = True
            self._cond.notify_all()

    # --- the page's side ---------------------------------------------------------------------

    def _expire_session(self) -> None:
        if self._token is not None and self.clock() - self._last_seen > self.heartbeat_timeout:
            self._token, self.paused = None, True

    def _check_token(self, token: object) -> None:
        self._expire_session()
        valid = isinstance(token, str) and self._token is not None
        if not valid or not secrets.compare_digest(token, self._token):
            raise TeachError(403, "this page is not the run's teacher (connect first, or another "
                                  "page has taken over after this one was closed)")
        self._last_seen = self.clock()

    def count_refusal(self) -> None:
        """One more refused request (shown on the page)."""
        with self._cond:
            self.refused += 1

    def connect(self) -> str:
        """Become the run's teacher; a token for later requests. Refused while another page is."""
        with self._cond:
            self._expire_session()
            if self._token is not None:
                raise TeachError(409, "another teacher is already connected to this run; "
                                      "close that page first (one teacher per run)")
            self._token, self._last_seen = secrets.token_urlsafe(16), self.clock()
            return self._token

    def leave(self, token: object) -> None:
        """The page closed: the seat is free and the run pauses."""
        with self._cond:
            self._check_token(token)
            self._token, self.paused = None, True
            self._cond.notify_all()

    def heartbeat(self, token: object) -> None:
        """The page is still open."""
        with self._cond:
            self._check_token(token)

    def press(self, token: object, step: object, label: object) -> int:
        """The person's +1 / -1 about ``step``, which must be the step shown; returns the step."""
        with self._cond:
            self._check_token(token)
            if label not in (-1, 1) or isinstance(label, bool):
                raise TeachError(400, f"label must be -1 or +1, got {label!r}")
            if isinstance(step, bool) or not isinstance(step, int):
                raise TeachError(400, f"step must be an integer, got {step!r}")
            shown = self.shown
            if shown is None or self.stopped:
                raise TeachError(409, "no step is shown (the run has not started or has ended)")
            if step != shown.step:
                raise TeachError(409, f"step {step} is not the step shown (the run is at step {shown.step}); "
                                      "a label is only for the step on the page")
            if not shown.accepting:
                raise TeachError(409, "the feedback budget is spent; no more labels are taken")
            if self._pending is not None or self._labelled_step == step:
                raise TeachError(409, f"step {step} already has a label; one label per step")
            self._pending, self._labelled_step = (int(label), time.time()), step
            self._cond.notify_all()
            return step

    def control(self, token: object, action: object, speed: object = None) -> None:
        """``pause``, ``resume``, ``step`` (one step while paused) or ``speed`` (steps per second)."""
        with self._cond:
            self._check_token(token)
            if action == "pause":
                self.paused = True
            elif action == "resume":
                self.paused = False
            elif action == "step":
                if not self.paused:
                    raise TeachError(409, "'step' advances one step while paused; the run is not paused")
                self._step_tokens += 1
            elif action == "speed":
                self.speed = check_speed(speed)
            else:
                raise TeachError(400, f"unknown control {action!r}; known: pause, resume, step, speed")
            self._cond.notify_all()

    def wait_for_news(self, after_step: int | None, timeout: float) -> None:
        """Block until the step shown is not ``after_step`` or anything else changed, at most
        ``timeout`` seconds (the page's long poll: it learns of a new step at once)."""
        with self._cond:
            shown = self.shown
            if shown is not None and shown.step == after_step and not self.stopped:
                self._cond.wait(timeout)

    def status(self) -> dict:
        """What the page shows of the teacher: the step, pause, speed, and agreement so far."""
        with self._cond:
            self._expire_session()
            shown = self.shown
            agreement = self.agreements / self.labels if self.labels else None
            return {
                "step": None if shown is None else shown.step,
                "obs": None if shown is None else [float(v) for v in shown.obs],
                "action": None if shown is None else shown.action,
                "accepting": None if shown is None else shown.accepting,
                "labelled": self._labelled_step is not None and shown is not None
                and self._labelled_step == shown.step,
                "paused": self.paused, "speed": self.speed, "connected": self._token is not None,
                "stopped": self.stopped, "labels": self.labels, "agreements": self.agreements,
                "agreement": agreement, "measured_noise": None if agreement is None else 1.0 - agreement,
                "refused": self.refused,
            }
