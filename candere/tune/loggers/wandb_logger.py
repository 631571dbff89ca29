"""The Weights & Biases view of a grid (``--logger wandb``): one W&B run per series, and reading
back an offline run's history."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

from ray.tune.experiment import Trial

from candere.tune.loggers.series import FAILED, SeriesLogger
from candere.tune.tracking import ITERATION, Series, shorten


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
