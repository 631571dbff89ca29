"""The base of the ``--logger`` callbacks: one series per condition and seed, each iteration
written exactly once (also across a resume), a tool error turning only that logger off
(:mod:`candere.tune.loggers`)."""

from __future__ import annotations

import contextlib
import logging
import sys

from ray.tune.experiment import Trial
from ray.tune.logger import LoggerCallback

from candere.trials.configs import reached_last_step, result_rows
from candere.tune.tracking import ITERATION, Series, one_line, seed_metrics, trial_series

logger = logging.getLogger(__name__)

FINISHED, FAILED, STOPPED = "finished", "failed", "stopped"
"""How a series ends: its trial ran every step, errored, or was stopped (it resumes later)."""


class SeriesLogger(LoggerCallback):
    """Writes each trial's iterations to one tool, one series per seed, each iteration once.

    Subclasses implement :meth:`open_series` (create or reopen a run; returns a handle and the
    iterations the tool already holds), :meth:`write` (one iteration) and
    :meth:`close_series`; :meth:`flush` after each result is optional.

    Args:
        experiment_name: the experiment's folder name (``fig_exp1-smoke``).
        experiment_path: its folder (local path or URI), part of every series' identity.
    """

    tool = ""
    """The ``--logger`` name."""

    def __init__(self, experiment_name: str, experiment_path: str):
        self.experiment_name = experiment_name
        self.experiment_path = experiment_path
        self._reset()

    def _reset(self) -> None:
        self._trials: dict[Trial, list[Series]] = {}
        self._handles: dict[str, object] = {}
        self._logged: dict[str, set[int]] = {}
        self.failure: str | None = None
        """The message of the error that turned this logger off, if one did."""
        self.written = 0
        """Iterations of series written in this run (for tests and measurements)."""

    def __getstate__(self) -> dict:
        """Settings only: clients, open runs and bookkeeping are not pickled (Tune pickles
        callbacks with the experiment)."""
        return {"experiment_name": self.experiment_name, "experiment_path": self.experiment_path,
                **self.settings()}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._reset()

    def settings(self) -> dict:
        """Picklable constructor settings beyond the experiment (subclasses add theirs)."""
        return {}

    # --- the tool ------------------------------------------------------------------------

    def open_series(self, series: Series, trial: Trial) -> tuple[object, set[int]]:
        """Create or reopen the series' run; its handle and the iterations it holds."""
        raise NotImplementedError

    def write(self, handle: object, series: Series, iteration: int, step: int,
              metrics: dict[str, float]) -> None:
        """Write one iteration's metrics at ``step`` (the seed's environment steps)."""
        raise NotImplementedError

    def flush(self, handles: list[object]) -> None:
        """Make the iterations written so far durable (default: nothing to do)."""

    def wait_for_writes(self) -> None:
        """Block until every write sent so far has reached the tool (default: writes are
        synchronous); raises if one failed."""

    def close_series(self, handle: object, series: Series, status: str) -> None:
        """End the series' run in this driver (``status``: finished, failed or stopped)."""

    def abandon(self, handle: object) -> None:
        """Let go of a run after the tool failed (default: close it as stopped)."""
        self.close_series(handle, None, STOPPED)

    def where(self, experiment_dir: str) -> str:
        """Where the runs go, for the line printed at the start."""
        return ""

    # --- Tune's hooks --------------------------------------------------------------------

    def setup(self, *args, **kwargs) -> None:
        """Print where the runs go (one line; a tool that fails here is turned off)."""
        with self._guard("starting"):
            base = self.experiment_path if "://" not in self.experiment_path else "<Tune's copy>"
            print(f"--logger {self.tool}: {self.where(base)}", file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def _guard(self, what: str):
        """Turn any error of the tool into one printed line and this logger off."""
        try:
            yield
        except Exception as error:  # noqa: BLE001 - a logger must never stop the grid
            self.failure = (f"--logger {self.tool}: {what} failed ({one_line(error)}); this "
                            "logger is off for the rest of the run, the grid goes on and "
                            "result.json keeps every row (rerun the command to fill in the "
                            "trials that run again)")
            print(self.failure, file=sys.stderr, flush=True)
            logger.debug("logger %s failed", self.tool, exc_info=True)
            handles, self._handles = self._handles, {}
            for handle in handles.values():
                with contextlib.suppress(Exception):
                    self.abandon(handle)

    def log_trial_start(self, trial: Trial) -> None:
        """Open the trial's series and replay the iterations of its ``result.json`` the tool
        lacks."""
        if self.failure:
            return
        with self._guard(f"opening the runs of trial {trial.trial_id}"):
            series = trial_series(trial.config, self.experiment_name, self.experiment_path,
                                  trial.trial_id)
            self._trials[trial] = series
            for one in series:
                if one.key not in self._handles:
                    handle, logged = self.open_series(one, trial)
                    self._handles[one.key] = handle
                    self._logged[one.key] = set(logged)
            for row in result_rows(trial.local_path):
                self._log_row(trial, row)
            self.flush([self._handles[one.key] for one in series])

    def _log_row(self, trial: Trial, row: dict) -> None:
        iteration = row.get(ITERATION)
        if not isinstance(iteration, int):
            return
        series = self._trials[trial]
        for one, metrics in zip(series, seed_metrics(row, trial.config), strict=True):
            logged = self._logged[one.key]
            if iteration in logged or not metrics:
                continue
            step = int(metrics.get("env/steps", iteration))
            self.write(self._handles[one.key], one, iteration, step, metrics)
            logged.add(iteration)
            self.written += 1

    def log_trial_result(self, iteration: int, trial: Trial, result: dict) -> None:
        """Write ``result`` to each of the trial's series that lacks its iteration."""
        if self.failure:
            return
        if trial not in self._trials:
            self.log_trial_start(trial)
            if self.failure:
                return
        with self._guard(f"logging trial {trial.trial_id}'s iteration {result.get(ITERATION)}"):
            self._log_row(trial, result)
            self.flush([self._handles[one.key] for one in self._trials[trial]])

    def log_trial_end(self, trial: Trial, failed: bool = False) -> None:
        """End the trial's series: finished, failed, or stopped (a Ctrl-C; it resumes)."""
        series = self._trials.pop(trial, [])
        if self.failure:
            return
        status = FAILED if failed else FINISHED if reached_last_step(trial.last_result) else STOPPED
        with self._guard(f"closing the runs of trial {trial.trial_id}"):
            for one in series:
                handle = self._handles.pop(one.key, None)
                if handle is not None:
                    self.close_series(handle, one, status)

    def on_experiment_end(self, trials: list[Trial], **info) -> None:
        """End the series still open (their trials were stopped)."""
        for trial in list(self._trials):
            self.log_trial_end(trial)


# --- TensorBoard -----------------------------------------------------------------------------


