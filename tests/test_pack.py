"""Packing an experiment folder: Tune's files and every trial's results, and only the
checkpoints a resume needs (the newest that Tune's state registers for each unfinished trial,
its older registered ones as empty folders for Tune's cleanup to delete)."""

from __future__ import annotations

import json
import tarfile

import pytest

from candere.tune.pack import main, pack_experiment


def write_trial(root, name: str, rows: list[dict], checkpoints: list[int], partial_line=False):
    trial = root / name
    trial.mkdir()
    (trial / "params.json").write_text(json.dumps({"seed": 0}))
    lines = [json.dumps(row) for row in rows]
    if partial_line:
        lines.append('{"training_iteration": 9, "do')  # a write cut short by a kill
    (trial / "result.json").write_text("\n".join(lines) + ("\n" if lines else ""))
    for number in checkpoints:
        folder = trial / f"checkpoint_{number:06d}"
        folder.mkdir()
        (folder / "run.pt").write_bytes(b"x" * 10)


@pytest.fixture
def experiment(tmp_path):
    root = tmp_path / "grid-local"
    root.mkdir()
    (root / "experiment_state-2026-12-15_01-00-00.json").write_text("{}")
    (root / "tuner.pkl").write_bytes(b"tuner")
    write_trial(root, "a_finished", [{"training_iteration": 1, "done": False},
                                     {"training_iteration": 2, "done": True}], [1, 2])
    write_trial(root, "b_running", [{"training_iteration": 1, "done": False}], [3, 10],
                partial_line=True)
    write_trial(root, "c_started", [], [])
    (root / ".orphans").mkdir()
    (root / ".orphans" / "old.txt").write_text("old")
    return root


def test_pack_keeps_results_and_only_the_checkpoints_a_resume_needs(experiment, tmp_path):
    archive = tmp_path / "out.tar.gz"
    counts = pack_experiment(experiment, archive)
    with tarfile.open(archive) as tar:
        names = sorted(member.name for member in tar.getmembers() if member.isfile())
        folders = sorted(member.name for member in tar.getmembers() if member.isdir())
    assert folders == ["grid-local/b_running/checkpoint_000003"]
    assert names == sorted([
        "grid-local/experiment_state-2026-12-15_01-00-00.json",
        "grid-local/tuner.pkl",
        "grid-local/a_finished/params.json", "grid-local/a_finished/result.json",
        "grid-local/b_running/params.json", "grid-local/b_running/result.json",
        "grid-local/b_running/checkpoint_000010/run.pt",
        "grid-local/c_started/params.json", "grid-local/c_started/result.json",
    ])
    assert counts == {"trials": 3, "finished": 1, "checkpoints": 1, "files": 9,
                      "bytes": archive.stat().st_size}


def test_unpacked_files_are_byte_identical(experiment, tmp_path):
    archive = tmp_path / "out.tar.gz"
    pack_experiment(experiment, archive)
    target = tmp_path / "unpacked"
    with tarfile.open(archive) as tar:
        tar.extractall(target, filter="data")
    for name in ["a_finished/result.json", "b_running/result.json",
                 "b_running/checkpoint_000010/run.pt", "tuner.pkl"]:
        assert (target / "grid-local" / name).read_bytes() == (experiment / name).read_bytes()
    older = target / "grid-local" / "b_running" / "checkpoint_000003"
    assert older.is_dir() and not any(older.iterdir())
    assert not (target / "grid-local" / "a_finished" / "checkpoint_000002").exists()


def test_a_folder_that_is_not_an_experiment_is_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match="not a Tune experiment folder"):
        pack_experiment(tmp_path, tmp_path / "out.tar.gz")
    assert main([str(tmp_path), str(tmp_path / "out.tar.gz")]) == 2
    assert "not a Tune experiment folder" in capsys.readouterr().err
    assert not (tmp_path / "out.tar.gz").exists()


def tune_state(trials: dict[str, list[str]], keep: int = 4) -> str:
    """An ``experiment_state`` JSON as Tune writes it: per trial, its folder name and its
    checkpoint manager (Ray's own class, cloudpickled by Ray's encoder) with ``trials[name]``
    registered in order."""
    from ray.train import Checkpoint, CheckpointConfig
    from ray.train._internal.checkpoint_manager import _CheckpointManager
    from ray.train._internal.session import _TrainingResult
    from ray.tune.utils.serialization import TuneFunctionEncoder

    trial_data = []
    for name, paths in trials.items():
        manager = _CheckpointManager(CheckpointConfig(num_to_keep=keep))
        for path in paths:
            manager.register_checkpoint(_TrainingResult(Checkpoint(path), {}))
        trial_data.append([json.dumps({"relative_logdir": name}),
                           json.dumps({"checkpoint_manager": manager}, cls=TuneFunctionEncoder)])
    return json.dumps({"trial_data": trial_data, "runner_data": {}, "stats": {}})


def test_a_checkpoint_the_state_does_not_register_is_left_out(tmp_path):
    # A driver stopped while a trial saved checkpoint 3 leaves that folder, half written and
    # newer than checkpoint 2, the one Tune's state registers and a resume restores.
    root = tmp_path / "grid-local"
    root.mkdir()
    write_trial(root, "b_running", [{"training_iteration": 2, "done": False}], [1, 2, 3])
    (root / "b_running" / "checkpoint_000003" / "run.pt").write_bytes(b"")
    write_trial(root, "z_unlisted", [{"training_iteration": 1, "done": False}], [4, 5])
    trial = root / "b_running"
    (root / "experiment_state-2026-12-15_01-00-00.json").write_text("{}")  # older, ignored
    (root / "experiment_state-2026-12-15_02-00-00.json").write_text(tune_state(
        {"b_running": [str(trial / "checkpoint_000001"), str(trial / "checkpoint_000002")]}))
    archive = tmp_path / "out.tar.gz"
    counts = pack_experiment(root, archive)
    with tarfile.open(archive) as tar:
        files = {m.name for m in tar.getmembers() if m.isfile() and "checkpoint" in m.name}
        folders = sorted(m.name for m in tar.getmembers() if m.isdir())
    assert files == {"grid-local/b_running/checkpoint_000002/run.pt",
                     "grid-local/z_unlisted/checkpoint_000005/run.pt"}
    assert folders == ["grid-local/b_running/checkpoint_000001",
                       "grid-local/z_unlisted/checkpoint_000004"]
    assert counts["checkpoints"] == 2


def test_checkpoints_that_tune_deleted_stay_out(tmp_path):
    # With num_to_keep=2, Tune drops checkpoint 1 from its bookkeeping at the third save; a
    # folder left on disk for it is not listed and is not packed.
    root = tmp_path / "grid-local"
    root.mkdir()
    write_trial(root, "b_running", [{"training_iteration": 3, "done": False}], [1, 2, 3])
    trial = root / "b_running"
    (root / "experiment_state-2026-12-15_02-00-00.json").write_text(tune_state(
        {"b_running": [str(trial / f"checkpoint_00000{n}") for n in (1, 2, 3)]}, keep=2))
    (trial / "checkpoint_000001").mkdir(exist_ok=True)  # Ray deletes it; a copy may bring it back
    archive = tmp_path / "out.tar.gz"
    pack_experiment(root, archive)
    with tarfile.open(archive) as tar:
        names = sorted(m.name for m in tar.getmembers() if "checkpoint" in m.name)
    assert names == ["grid-local/b_running/checkpoint_000002",
                     "grid-local/b_running/checkpoint_000003/run.pt"]
