"""Tune callbacks that show a grid in TensorBoard, MLflow and Weights & Biases
(``--logger``): one run per condition and seed (:mod:`candere.tune.tracking`), each
iteration once, also across a resume.

**Exactly once.** When a trial (re)starts in this driver, each of its series is opened in
the tool and the tool is asked which iterations it already holds (TensorBoard: the run
folder's event files; MLflow: the run's ``training_iteration`` history; W&B: the run's
earlier offline files, or the step a resumed online run continues at). The trial's
``result.json`` (already cleaned by :class:`candere.tune.results.DedupJsonLoggerCallback`,
which runs first) is then replayed into the tool for the iterations it lacks, so rows
reported just before a kill reach the tool too, and a re-reported iteration (Tune re-runs
the iterations after the checkpoint its experiment state knows) is skipped. A restored run
continues bit-for-bit, so the tool's copy and ``result.json``'s equal in every metric but
the wall-clock ones. Each iteration is written as one record (TensorBoard: one event per
iteration, flushed before the next result; MLflow: one ``log_batch``, sent in the background
while the trial runs on).

**Never stopping a grid.** The first error a tool raises (a tracking server gone, a full
disk) is printed once (``--logger NAME: ...``) and turns that logger off for the rest of the
run; Tune and the other loggers go on, and ``result.json`` stays complete. Rerunning the
command when the tool is back fills in the rows of every trial that runs again.

The libraries' own clients write the series: tensorboardX's event writer (as Tune's
``TBXLoggerCallback``, which writes one folder per trial), ``mlflow.MlflowClient`` and
``wandb.init`` (Tune's ``MLflowLoggerCallback`` and ``WandbLoggerCallback`` start a new run
per trial and driver, so a resume would duplicate them, and know no per-seed split).
"""

from __future__ import annotations

import contextlib
import glob
import json
import logging
import os
import struct
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from ray.tune.experiment import Trial
from ray.tune.logger import LoggerCallback

from candere.tune.tracking import (
    ITERATION,
    Series,
    flat_params,
    one_line,
    quick_mlflow_requests,
    seed_metrics,
    shorten,
    trial_series,
)
from candere.tune.trial import reached_last_step, result_rows

if TYPE_CHECKING:
    from mlflow import MlflowClient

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


def _records(path: str):
    """The records of a TFRecord file (an event file); a record cut short by a kill ends it."""
    with open(path, "rb") as stream:
        while True:
            header = stream.read(12)
            if len(header) < 12:
                return
            (length,) = struct.unpack("<Q", header[:8])
            data = stream.read(length)
            if len(data) < length or len(stream.read(4)) < 4:
                return
            yield data


def event_file_iterations(path: str | Path) -> set[int]:
    """Iterations (values of the ``training_iteration`` scalar) in one event file."""
    from tensorboardX.proto.event_pb2 import Event

    found = set()
    for data in _records(str(path)):
        event = Event()
        try:
            event.ParseFromString(data)
        except Exception:  # noqa: BLE001 - a damaged record is not an iteration
            continue
        for value in event.summary.value:
            if value.tag == ITERATION:
                found.add(int(round(value.simple_value)))
    return found


def event_iterations(folder: str | Path) -> set[int]:
    """Iterations in all the event files of a run folder."""
    found: set[int] = set()
    for path in sorted(glob.glob(os.path.join(folder, "events.out.tfevents.*"))):
        found |= event_file_iterations(path)
    return found


def tensorboard_folder(trial: Trial, experiment_path: str) -> str:
    """``<experiment>/tensorboard`` (Tune's local copy of it for a storage URI, which Tune
    uploads with the experiment)."""
    base = experiment_path if "://" not in experiment_path else trial.local_experiment_path
    return os.path.join(base, "tensorboard")


class TensorBoardLogger(SeriesLogger):
    """One run folder per series, ``<experiment>/tensorboard/<condition>_seed<seed>/``; the
    config as hyperparameters (the HPARAMS tab), each iteration one event at the seed's
    environment steps."""

    tool = "tensorboard"

    def where(self, experiment_dir: str) -> str:
        """The command that shows the runs."""
        return f"tensorboard --logdir {os.path.join(experiment_dir, 'tensorboard')}"

    def open_series(self, series: Series, trial: Trial) -> tuple[object, set[int]]:
        """A new event file in the series' folder (tensorboardX's synchronous
        ``EventsWriter``; its name's time has one-second resolution, so a nanosecond suffix
        keeps two files of the same second apart and in order, as TensorBoard reads them by
        name); the iterations the folder's files hold."""
        from tensorboardX.event_file_writer import EventsWriter
        from tensorboardX.record_writer import directory_check
        from tensorboardX.summary import hparams

        folder = os.path.join(tensorboard_folder(trial, self.experiment_path), series.name)
        logged = event_iterations(folder)
        directory_check(folder)
        writer = EventsWriter(os.path.join(folder, "events"),
                              f".{time.time_ns()}.{os.getpid()}")
        if not logged:
            for summary in hparams(flat_params(series.params), {"eval/return_mean": 0.0}):
                writer.write_event(self._event(summary, 0))
        return writer, logged

    @staticmethod
    def _event(summary, step: int):
        from tensorboardX.proto.event_pb2 import Event

        return Event(wall_time=time.time(), step=step, summary=summary)

    def write(self, handle: object, series: Series, iteration: int, step: int,
              metrics: dict[str, float]) -> None:
        """All of the iteration's scalars as one event (so it is written whole or not)."""
        from tensorboardX.proto.summary_pb2 import Summary

        values = [Summary.Value(tag=key, simple_value=value) for key, value in metrics.items()
                  if key != ITERATION]
        values.append(Summary.Value(tag=ITERATION, simple_value=float(iteration)))
        handle.write_event(self._event(Summary(value=values), step))

    def flush(self, handles: list[object]) -> None:
        """Write the events to disk (before the next result, so a kill loses none)."""
        for handle in handles:
            handle.flush()

    def close_series(self, handle: object, series: Series | None, status: str) -> None:
        """Close the event file."""
        handle.close()


# --- MLflow ----------------------------------------------------------------------------------


class MLflowLogger(SeriesLogger):
    """One MLflow run per series in the MLflow experiment named after the candere experiment
    (or ``MLFLOW_EXPERIMENT_NAME``): run name ``<condition>_seed<seed>``, the condition keys
    and seed as tags, the config as parameters, metrics at the seed's environment steps.

    Args:
        uri: the tracking URI (``--mlflow-uri`` / ``MLFLOW_TRACKING_URI``).
    """

    tool = "mlflow"
    MAX_PARAMS = 100
    """Parameters per ``log_batch`` request (MLflow's limit)."""

    def __init__(self, experiment_name: str, experiment_path: str, uri: str):
        self.uri = uri
        super().__init__(experiment_name, experiment_path)

    def settings(self) -> dict:
        """The tracking URI."""
        return {"uri": self.uri}

    def _reset(self) -> None:
        super()._reset()
        self._client = None
        self._experiment_id: str | None = None
        self._pending: dict[str, object] = {}

    def where(self, experiment_dir: str) -> str:
        """The tracking URI and MLflow experiment (created here if new)."""
        self.client()
        return f"runs in experiment {self._experiment_name()} (id {self._experiment_id}) at {self.uri}"

    def _experiment_name(self) -> str:
        return os.environ.get("MLFLOW_EXPERIMENT_NAME") or self.experiment_name

    def client(self) -> MlflowClient:
        """The ``MlflowClient``, created on first use with the experiment (whose id it keeps in
        ``_experiment_id``)."""
        if self._client is None:
            quick_mlflow_requests()
            from mlflow import MlflowClient

            client = MlflowClient(tracking_uri=self.uri)
            name = self._experiment_name()
            found = client.get_experiment_by_name(name)
            # the MLflow 3 UI opens an experiment of this kind on its runs table
            self._experiment_id = found.experiment_id if found else client.create_experiment(
                name, tags={"mlflow.experimentKind": "custom_model_development"})
            self._client = client
        return self._client

    def open_series(self, series: Series, trial: Trial) -> tuple[object, set[int]]:
        """The run tagged with the series' key (set running again), or a new one with its
        tags; its parameters (those a kill right after the run's creation left out); the
        iterations its ``training_iteration`` history holds."""
        from mlflow.entities import Param

        client = self.client()
        found = client.search_runs([self._experiment_id], max_results=1,
                                   filter_string=f"tags.`candere.series` = '{series.key}'")
        if found:
            run_id, held = found[0].info.run_id, set(found[0].data.params)
            client.update_run(run_id, status="RUNNING")
            history = client.get_metric_history(run_id, ITERATION)
            logged = {int(round(metric.value)) for metric in history}
        else:
            run = client.create_run(self._experiment_id, run_name=series.name,
                                    tags={**series.tags, "candere.series": series.key})
            run_id, held, logged = run.info.run_id, set(), set()
        params = [Param(key, str(value)[:6000]) for key, value in flat_params(series.params).items()
                  if key not in held]
        for start in range(0, len(params), self.MAX_PARAMS):
            client.log_batch(run_id, params=params[start:start + self.MAX_PARAMS])
        return run_id, logged

    def write(self, handle: object, series: Series, iteration: int, step: int,
              metrics: dict[str, float]) -> None:
        """One ``log_batch`` with every metric of the iteration (``training_iteration`` too),
        sent in the background (MLflow's ``synchronous=False``) once the run's previous one
        has succeeded: the driver waits for the server only when it is slower than the
        iterations, and a failure surfaces (raises) at the run's next iteration or end."""
        from mlflow.entities import Metric

        self._settle(handle)
        now = int(time.time() * 1000)
        batch = [Metric(key, value, now, step) for key, value in metrics.items() if key != ITERATION]
        batch.append(Metric(ITERATION, float(iteration), now, step))
        self._pending[handle] = self.client().log_batch(handle, metrics=batch, synchronous=False)

    def _settle(self, run_id: str) -> None:
        """Wait for the run's request in flight; raises if it failed."""
        pending = self._pending.pop(run_id, None)
        if pending is not None:
            pending.wait()

    def abandon(self, handle: object) -> None:
        """Forget the run: the tracking server failed, another request would wait for it."""
        self._pending.pop(handle, None)

    def close_series(self, handle: object, series: Series | None, status: str) -> None:
        """FINISHED, FAILED or KILLED (a stopped trial; its run is set running on resume),
        after its last iteration arrived."""
        self._settle(handle)
        state = {FINISHED: "FINISHED", FAILED: "FAILED"}.get(status, "KILLED")
        self.client().set_terminated(handle, status=state)


# --- Weights & Biases ------------------------------------------------------------------------


def wandb_records(path: str | Path) -> Iterator[bytes]:
    """The records of a W&B run file (``run-<id>.wandb``: a 7-byte header, then LevelDB-log
    blocks of 32 KiB); a record cut short by a kill ends it."""
    data = Path(path).read_bytes()
    if data[:4] != b":W&B":
        return
    block, pos, pending = 32768, 7, b""
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:
            pos += left
            continue
        length = int.from_bytes(data[pos + 4:pos + 6], "little")
        kind = data[pos + 6]
        if kind == 0 and length == 0:  # zero padding at a block's end
            pos += left
            continue
        chunk = data[pos + 7:pos + 7 + length]
        if len(chunk) < length:
            return
        pos += 7 + length
        if kind == 1:
            yield chunk
        elif kind == 2:
            pending = chunk
        elif kind == 3:
            pending += chunk
        elif kind == 4:
            yield pending + chunk
            pending = b""


def wandb_history(path: str | Path) -> list[dict]:
    """The history rows (``run.log`` calls) of a W&B run file, as dicts."""
    from wandb.proto import wandb_internal_pb2

    rows = []
    for data in wandb_records(path):
        record = wandb_internal_pb2.Record()
        try:
            record.ParseFromString(data)
        except Exception:  # noqa: BLE001
            continue
        if record.WhichOneof("record_type") == "history":
            rows.append({item.key or "/".join(item.nested_key): json.loads(item.value_json)
                         for item in record.history.item})
    return rows


def offline_runs(wandb_dir: str | Path, run_id: str) -> list[Path]:
    """The run files of every offline run directory of ``run_id`` (``offline-run-*-<id>``)."""
    return sorted(Path(wandb_dir).glob(f"offline-run-*-{run_id}/run-{run_id}.wandb"))


class WandbLogger(SeriesLogger):
    """One W&B run per series: id from the series' key (so a resume continues it), name
    ``<condition>_seed<seed>``, group = the condition (W&B averages a group's seeds), the
    experiment as tag (shortened to W&B's 64 characters) and config key
    ``candere_experiment``, the config as config; step = iteration, charts against ``env/steps``.
    Project ``WANDB_PROJECT`` (default ``candere``); mode, entity, key and directory from W&B's
    own settings (``WANDB_MODE=offline`` writes runs to disk for ``wandb sync``); without
    ``WANDB_DIR`` the runs go to ``<experiment>/wandb/``."""

    tool = "wandb"

    def _dir(self, trial: Trial | None) -> str | None:
        """The folder W&B writes ``wandb/`` into: ``WANDB_DIR``, else the experiment's."""
        if os.environ.get("WANDB_DIR"):
            return None
        if "://" not in self.experiment_path or trial is None:
            return self.experiment_path if "://" not in self.experiment_path else None
        return trial.local_experiment_path

    def where(self, experiment_dir: str) -> str:
        """The project, mode and run folder."""
        import wandb

        mode = wandb.setup().settings.mode
        folder = os.path.join(os.environ.get("WANDB_DIR") or experiment_dir, "wandb")
        sync = f"; upload with `wandb sync {folder}/offline-run-*`" if mode in ("offline", "dryrun") else ""
        return (f"project {os.environ.get('WANDB_PROJECT') or 'candere'}, {mode} mode, run "
                f"files in {folder}{sync}")

    def open_series(self, series: Series, trial: Trial) -> tuple[object, set[int]]:
        """``wandb.init(id=..., resume="allow")``; held iterations: an online run's resumed
        step, or the history of the run's earlier offline directories."""
        import wandb

        kwargs = {}
        base = self._dir(trial)
        if base:
            os.makedirs(base, exist_ok=True)
            kwargs["dir"] = base
        run = wandb.init(
            project=os.environ.get("WANDB_PROJECT") or "candere", id=series.run_id,
            name=series.name, group=shorten(series.condition, 128),
            tags=[shorten(self.experiment_name, 64)],  # W&B's limits
            config={**series.params, "candere_experiment": self.experiment_name,
                    "candere_condition": series.condition},
            resume="allow", reinit="create_new",
            settings=wandb.Settings(silent=True, console="off", x_disable_stats=True,
                                    x_save_requirements=False, disable_git=True,
                                    save_code=False),
            **kwargs)
        run.define_metric("env/steps")
        run.define_metric("*", step_metric="env/steps")
        if run.settings.mode in ("offline", "dryrun"):
            current = Path(run.settings.sync_dir).resolve()
            logged = set()
            for path in offline_runs(Path(run.settings.sync_dir).parent, series.run_id):
                if path.parent.resolve() != current:
                    logged |= {int(row[ITERATION]) for row in wandb_history(path)
                               if isinstance(row.get(ITERATION), (int, float))}
        else:
            logged = set(range(1, int(run.step or 0)))
        return run, logged

    def write(self, handle: object, series: Series, iteration: int, step: int,
              metrics: dict[str, float]) -> None:
        """``run.log(metrics, step=iteration)``."""
        handle.log({**metrics, ITERATION: iteration}, step=iteration)

    def close_series(self, handle: object, series: Series | None, status: str) -> None:
        """``run.finish`` (exit code 1 for a failed trial)."""
        handle.finish(exit_code=1 if status == FAILED else 0)
