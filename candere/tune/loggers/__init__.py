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

The callbacks, one module per tool beside their base (:mod:`candere.tune.loggers.series`), and
the factory that builds them from ``--logger`` (:func:`loggers_from_args`).
"""

from __future__ import annotations

import argparse

from candere.tune.loggers.mlflow_logger import MLflowLogger
from candere.tune.loggers.series import FAILED, FINISHED, STOPPED, SeriesLogger
from candere.tune.loggers.tensorboard_logger import (
    TensorBoardLogger,
    event_file_iterations,
    event_iterations,
    tensorboard_folder,
)
from candere.tune.loggers.wandb_logger import WandbLogger, offline_runs, wandb_history, wandb_records
from candere.tune.tracking import (
    TrackingError,
    _import,
    check_mlflow,
    check_wandb,
    mlflow_uri,
    parse_loggers,
)

__all__ = ["FAILED", "FINISHED", "STOPPED", "MLflowLogger", "SeriesLogger", "TensorBoardLogger",
           "WandbLogger", "event_file_iterations", "event_iterations", "loggers_from_args",
           "make_loggers", "offline_runs", "tensorboard_folder", "wandb_history", "wandb_records"]


def make_loggers(names: list[str], experiment_name: str, experiment_path: str,
                 mlflow_uri_option: str | None = None) -> list:
    """The Tune callbacks (:mod:`candere.tune.loggers`) of ``names``, each checked first;
    :class:`TrackingError` for a missing package, an MLflow store that does not answer or
    W&B online mode without a key."""
    callbacks = []
    for name in names:
        _import(name)
        if name == "mlflow":
            uri = mlflow_uri(mlflow_uri_option)
            check_mlflow(uri)
            from candere.tune.loggers import MLflowLogger

            callbacks.append(MLflowLogger(experiment_name, experiment_path, uri))
        elif name == "wandb":
            check_wandb()
            from candere.tune.loggers import WandbLogger

            callbacks.append(WandbLogger(experiment_name, experiment_path))
        else:
            from candere.tune.loggers import TensorBoardLogger

            callbacks.append(TensorBoardLogger(experiment_name, experiment_path))
    return callbacks


def loggers_from_args(args: argparse.Namespace, experiment_name: str,
                      experiment_path: str) -> list:
    """:func:`make_loggers` for the parsed command line (``--logger``, ``--mlflow-uri``)."""
    names = parse_loggers(args.logger)
    if args.mlflow_uri and "mlflow" not in names:
        raise TrackingError("--mlflow-uri: given without --logger mlflow")
    return make_loggers(names, experiment_name, experiment_path, args.mlflow_uri)


