"""One live progress line per experiment: trials done / running / pending and an ETA.

The ETA divides the environment steps still to run (from every trial's planned ``steps``)
by the rate of steps done since this driver started, so a resumed experiment estimates from
its own speed. On a terminal the line is rewritten in place; otherwise (a log, ``ray job
submit``) a new line is printed every ``interval`` seconds.
"""

from __future__ import annotations

import sys
import time

from ray import tune
from ray.tune.experiment import Trial

from candere.trainable import reached_last_step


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
        return int(trial.config.get("steps", 0))
    return int((trial.last_result or {}).get("env/steps", 0) or 0)


class ProgressLine(tune.Callback):
    """Prints ``name: D/N done, R running, P pending, E errored | S% steps | ETA``.

    Args:
        name: the experiment's name.
        total_trials: trials in the grid (also those Tune has not created yet).
        total_steps: environment steps of all trials together.
        interval: seconds between lines when the output is not a terminal.
    """

    def __init__(self, name: str, total_trials: int, total_steps: int, interval: float = 30.0):
        self.name = name
        self.total_trials = total_trials
        self.total_steps = max(1, total_steps)
        self.interval = interval
        self._start = time.monotonic()
        self._start_steps: int | None = None
        self._last_print = float("-inf")

    def setup(self, **info) -> None:
        """Start the clock (also after a resume)."""
        self._start = time.monotonic()
        self._start_steps = None
        self._last_print = float("-inf")

    def line(self, trials: list[Trial]) -> str:
        """The progress line for the current state of ``trials``."""
        done = sum(trial_finished(t) for t in trials)
        running = sum(t.status == Trial.RUNNING for t in trials)
        errored = sum(t.status == Trial.ERROR for t in trials)
        pending = max(0, self.total_trials - done - running - errored)
        steps = sum(trial_steps_done(t) for t in trials)
        if self._start_steps is None:
            self._start_steps = steps
        elapsed = time.monotonic() - self._start
        rate = (steps - self._start_steps) / elapsed if elapsed > 0 else 0.0
        eta = (self.total_steps - steps) / rate if rate > 0 else None
        return (f"{self.name}: {done}/{self.total_trials} done, {running} running, "
                f"{pending} pending, {errored} errored | {100 * steps / self.total_steps:.0f}% "
                f"of env steps | {format_duration(elapsed)} elapsed, ETA {format_duration(eta)}")

    def _emit(self, trials: list[Trial], final: bool = False) -> None:
        stream = sys.stderr
        tty = stream.isatty()
        now = time.monotonic()
        if not final and now - self._last_print < (1.0 if tty else self.interval):
            return
        self._last_print = now
        text = self.line(trials)
        if tty:
            stream.write("\r" + text.ljust(110) + ("\n" if final else ""))
        else:
            stream.write(text + "\n")
        stream.flush()

    def on_step_end(self, iteration: int, trials: list[Trial], **info) -> None:
        """Refresh the line (throttled)."""
        self._emit(trials)

    def on_experiment_end(self, trials: list[Trial], **info) -> None:
        """The final line."""
        self._emit(trials, final=True)
