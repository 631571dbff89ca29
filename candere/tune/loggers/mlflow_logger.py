"""The MLflow view of a grid (``--logger mlflow``): one MLflow run per series, each iteration one
``log_batch`` sent in the background."""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING

from ray.tune.experiment import Trial

from candere.tune.loggers.series import FAILED, FINISHED, SeriesLogger
from candere.tune.tracking import ITERATION, Series, flat_params, quick_mlflow_requests

if TYPE_CHECKING:
    from mlflow import MlflowClient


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

    def wait_for_writes(self) -> None:
        """Wait for the request in flight of every run; raises if one failed."""
        for run_id in list(self._pending):
            self._settle(run_id)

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


