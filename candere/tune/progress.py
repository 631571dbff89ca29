"""One live progress line per experiment: trials done / running / pending and an ETA.

The ETA divides the environment steps still to run (from every trial's planned ``steps``)
by the rate of the last :data:`RATE_WINDOW` seconds of this driver's run (since its start
until then), so it follows the current speed and a resumed experiment estimates from its
own. On a terminal the line is rewritten in place and fitted to the terminal's width (shorter
wordings first, then cut from the left, so the ETA stays visible and a line never wraps);
otherwise (a log, ``ray job submit``) a full line is printed every ``interval`` seconds.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from collections import deque
from collections.abc import Callable
from typing import TextIO

from ray import tune
from ray.tune.experiment import Trial

from candere.trials.configs import planned_steps, reached_last_step

RATE_WINDOW = 300.0
"""Seconds of recent progress the ETA's rate is measured over."""


def format_duration(seconds: float | None) -> str:
    """``1h02m``, ``3m05s``, ``42s``; ``?`` when unknown."""
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


def trial_finished(trial: Trial) -> bool:
    """Terminated after its last planned step. A trial Tune stopped on Ctrl-C is terminated
    too, but its last result is not ``done``: it resumes on the next run."""
    return trial.status == Trial.TERMINATED and reached_last_step(trial.last_result)


def trial_steps_done(trial: Trial) -> int:
    """Environment steps a trial has done (all of them once it finished)."""
    if trial_finished(trial):
        return planned_steps(trial.config)
    return int((trial.last_result or {}).get("env/steps", 0) or 0)


def format_progress(name: str, done: int, total: int, running: int, pending: int,
                    errored: int, percent: float, elapsed: float | None, eta: float | None,
                    width: int | None = None) -> str:
    """The progress line, fitted to ``width`` columns (``None``: no limit, the full wording).

    The longest wording that fits in ``width - 1`` columns (the last column would make some
    terminals wrap) is used; if even the shortest does not fit, it is cut from the left, so
    the ETA at its end stays visible. ``candere.tune.cli.PROGRESS_HELP`` explains the fields.
    """
    pct = f"{percent:.0f}%"
    took, left = format_duration(elapsed), format_duration(eta)
    wordings = [
        f"{name}: {done}/{total} done, {running} running, {pending} pending, {errored} errored"
        f" | {pct} of env steps | {took} elapsed, ETA {left}",
        f"{name}: {done}/{total} done, {running} run, {pending} wait, {errored} err | {pct} | "
        f"{took}, ETA {left}",
        f"{done}/{total} done, {running} run, {pending} wait, {errored} err | {pct} | {took}, "
        f"ETA {left}",
        f"{done}/{total} done{f', {errored} err' if errored else ''} | {pct} | ETA {left}",
    ]
    if width is None:
        return wordings[0]
    room = max(1, width - 1)
    for text in wordings:
        if len(text) <= room:
            return text
    return wordings[-1][-room:]


def terminal_width(stream: TextIO) -> int:
    """Columns of the terminal ``stream`` writes to (80 if it cannot be told)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, ValueError, OSError):
        return shutil.get_terminal_size((80, 24)).columns


class ProgressLine(tune.Callback):
    """Prints ``name: D/N done, R running, P pending, E errored | S% of env steps | ETA``.

    Args:
        name: the experiment's name.
        total_trials: trials in the grid (also those Tune has not created yet).
        total_steps: environment steps of all trials together.
        interval: seconds between lines when the output is not a terminal.
        stream: where the line goes (default: ``sys.stderr`` at the time of writing).
        clock: the time source (tests pass a fake one).
        rate_window: seconds of recent progress the ETA's rate is measured over.
    """

    def __init__(self, name: str, total_trials: int, total_steps: int, interval: float = 30.0,
                 stream: TextIO | None = None, clock: Callable[[], float] = time.monotonic,
                 rate_window: float = RATE_WINDOW):
        self.name = name
        self.total_trials = total_trials
        self.total_steps = max(1, total_steps)
        self.interval = interval
        self.stream = stream
        self.clock = clock
        self.rate_window = rate_window
        self._start = clock()
        self._samples: deque[tuple[float, int]] = deque()
        self._last_print = float("-inf")

    def setup(self, **info) -> None:
        """Start the clock (also after a resume)."""
        self._start = self.clock()
        self._samples.clear()
        self._last_print = float("-inf")

    def _rate(self, now: float, steps: int) -> float:
        """Steps per second over the last ``rate_window`` seconds (since the start until then)."""
        if not self._samples:
            self._samples.append((self._start, steps))
        self._samples.append((now, steps))
        while len(self._samples) > 2 and now - self._samples[1][0] >= self.rate_window:
            self._samples.popleft()
        then, steps_then = self._samples[0]
        return (steps - steps_then) / (now - then) if now > then else 0.0

    def line(self, trials: list[Trial], width: int | None = None) -> str:
        """The progress line for the current state of ``trials``, fitted to ``width``."""
        done = sum(trial_finished(t) for t in trials)
        running = sum(t.status == Trial.RUNNING for t in trials)
        errored = sum(t.status == Trial.ERROR for t in trials)
        pending = max(0, self.total_trials - done - running - errored)
        steps = sum(trial_steps_done(t) for t in trials)
        now = self.clock()
        rate = self._rate(now, steps)
        eta = (self.total_steps - steps) / rate if rate > 0 else None
        if steps >= self.total_steps:
            eta = 0.0
        return format_progress(self.name, done, self.total_trials, running, pending, errored,
                               100 * steps / self.total_steps, now - self._start, eta, width)

    def _emit(self, trials: list[Trial], final: bool = False) -> None:
        stream = self.stream or sys.stderr
        tty = stream.isatty()
        now = self.clock()
        if not final and now - self._last_print < (1.0 if tty else self.interval):
            return
        self._last_print = now
        if tty:
            width = terminal_width(stream)
            text = self.line(trials, width)
            # Padded to the width so a shorter line leaves no remnant of the one before.
            stream.write("\r" + text.ljust(max(1, width - 1)) + ("\n" if final else ""))
        else:
            stream.write(self.line(trials) + "\n")
        stream.flush()

    def on_step_end(self, iteration: int, trials: list[Trial], **info) -> None:
        """Refresh the line (throttled)."""
        self._emit(trials)

    def on_experiment_end(self, trials: list[Trial], **info) -> None:
        """The final line."""
        self._emit(trials, final=True)
