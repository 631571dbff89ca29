"""A real (in-process) Ray run with injected failures: a trial that fails once retries from its
checkpoint without repeating a result row; one that keeps failing shows its error while the
others finish, and the command exits 1."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

import pytest
import ray
from ray import cloudpickle

from candere.tune import cli
from candere.tune.trainable import CandereTrainable

pytestmark = pytest.mark.integration


class FaultyTrainable(CandereTrainable):
    """``deep_coach`` always fails in its first step; ``candere_coach_no_ar`` fails once in its
    second step (a marker file remembers it across the retry)."""

    marker_dir = ""

    def step(self) -> dict:
        algorithm = self.run_config.algorithm
        if algorithm == "deep_coach":
            raise RuntimeError("injected permanent failure")
        marker = Path(self.marker_dir, "flaky-failed-once")
        if algorithm == "candere_coach_no_ar" and self.iteration == 1 and not marker.exists():
            marker.write_text("x")
            raise RuntimeError("injected one-off failure")
        return super().step()

    def load_checkpoint(self, checkpoint) -> None:
        Path(self.marker_dir, f"restored-{self.run_config.algorithm}").write_text("x")
        super().load_checkpoint(checkpoint)


def _descendants(root: int) -> set[int]:
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


@pytest.fixture
def ray_temp_dir():
    """A short private temp dir for the Ray instance the test starts; after the test Ray is
    shut down and every process it started (descendants of this process) is gone."""
    path = tempfile.mkdtemp(prefix="rt", dir="/tmp")
    before = _descendants(os.getpid())
    yield path
    started = _descendants(os.getpid()) - before
    ray.shutdown()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{p}").exists() for p in started):
        time.sleep(0.2)
    for pid in started:
        try:  # still there after 10 s, and still a Ray process (not a reused pid)
            if "ray" in Path(f"/proc/{pid}/cmdline").read_text():
                os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    shutil.rmtree(path, ignore_errors=True)


def _iterations(result_file: Path) -> list[int]:
    return [json.loads(line)["training_iteration"] for line in result_file.read_text().splitlines()]


def test_retry_from_checkpoint_and_a_trial_that_keeps_failing(tmp_path, ray_temp_dir, capsys):
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    FaultyTrainable.marker_dir = str(tmp_path)
    storage = tmp_path / "results"
    code = cli.main(["fig:ablation_ot_n30", "--preset", "smoke", "--storage", str(storage),
                     "--max-failures", "1", "--ray-temp-dir", ray_temp_dir],
                    trainable=FaultyTrainable)
    err = capsys.readouterr().err
    assert code == 1
    # a custom searcher gets one pending trial by default, which ran trials one at a time
    assert int(os.environ["TUNE_MAX_PENDING_TRIALS_PG"]) >= 16
    assert "2 trials finished, 1 errored" in err
    assert "deep_coach" in err and "injected permanent failure" in err
    assert (tmp_path / "flaky-failed-once").exists()
    assert (tmp_path / "restored-candere_coach_no_ar").exists()  # from its checkpoint

    experiment = storage / "fig_ablation_ot_n30-smoke"
    folders = {p.name.split("_", 1)[1]: p for p in experiment.iterdir()
               if p.is_dir() and not p.name.startswith(".")}
    assert len(folders) == 3
    flaky = next(p for name, p in folders.items() if "candere_coach_no_ar_noise" in name)
    clean = next(p for name, p in folders.items() if "no_ar_no_ot" in name)
    assert _iterations(flaky / "result.json") == [1, 2, 3]  # retried, no row repeated
    assert _iterations(clean / "result.json") == [1, 2, 3]
    last = json.loads((flaky / "result.json").read_text().splitlines()[-1])
    assert last["env/steps"] == 300 and last["done"] is True
