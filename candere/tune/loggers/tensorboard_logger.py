"""The TensorBoard view of a grid (``--logger tensorboard``): tensorboardX event files, one run
folder per series, and reading back which iterations a folder holds."""

from __future__ import annotations

import glob
import os
import struct
import time
from pathlib import Path

from ray.tune.experiment import Trial

from candere.tune.loggers.series import SeriesLogger
from candere.tune.tracking import ITERATION, Series, flat_params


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


