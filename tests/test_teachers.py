"""The committed PPO experts: quality bars, integrity checks, the CLI."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from candere.teachers import Teacher, UntrustedExpertError
from candere.teachers.__main__ import main as teachers_main
from candere.teachers.expert import expert_path, read_manifest, sha256_of
from candere.teachers.training import evaluate_teacher


@pytest.mark.integration
@pytest.mark.parametrize(("domain", "episodes", "bar"),
                         [("cartpole", 20, 990.0), ("lunarlander", 20, 220.0), ("doorkey", 100, 0.93)])
def test_committed_expert_meets_quality_bar(domain, episodes, bar):
    returns = evaluate_teacher(Teacher.load(domain), episodes)
    assert returns.mean() >= bar


def test_manifest_lists_every_expert_with_its_hash():
    manifest = read_manifest()
    for domain in ("cartpole", "lunarlander", "doorkey"):
        entry = manifest[domain]
        assert entry["sha256"] == sha256_of(expert_path(domain))
        assert entry["evaluation"]["episodes"] >= 100
        assert {"seed", "total_timesteps", "versions"} <= set(entry)


def test_act_single_and_batch_agree():
    teacher = Teacher.load("cartpole")
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, size=(16, 4)).astype(np.float32)
    batch = teacher.act(obs)
    assert batch.shape == (16,)
    assert [teacher.act(o) for o in obs] == batch.tolist()
    probs = teacher.action_probabilities(obs)
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(probs.argmax(axis=1), batch)


def test_tampered_expert_is_refused(tmp_path):
    tampered = tmp_path / "cartpole.zip"
    shutil.copy(expert_path("cartpole"), tampered)
    with open(tampered, "ab") as handle:
        handle.write(b"\0")
    with pytest.raises(UntrustedExpertError, match="does not list; refusing to unpickle it"):
        Teacher.load("cartpole", tampered)
    assert Teacher.load("cartpole", tampered, trust_unlisted=True).act(np.zeros(4, np.float32)) in (0, 1)


def test_missing_expert_file(tmp_path):
    expected = "no expert file at .*python -m candere.teachers train"
    with pytest.raises(FileNotFoundError, match=expected):
        Teacher.load("cartpole", tmp_path / "none.zip")


def test_unknown_domain_teacher():
    with pytest.raises(ValueError, match="unknown domain 'pong'"):
        Teacher.load("pong")


@pytest.mark.integration
def test_evaluate_cli_prints_one_labelled_line():
    command = [sys.executable, "-m", "candere.teachers", "evaluate", "cartpole", "--episodes", "2"]
    out = subprocess.run(command,
                         capture_output=True, text=True, check=True, timeout=120).stdout
    lines = out.strip().splitlines()
    assert len(lines) == 1, out  # no bare, unlabelled number after the summary
    match = re.fullmatch(r"cartpole: mean return ([\d.]+) std ([\d.]+) over 2 episodes", lines[0])
    assert match and float(match.group(1)) >= 990


@pytest.mark.parametrize("case", ["tampered", "missing", "folder"])
def test_evaluate_cli_bad_path_is_one_line_with_exit_2(tmp_path, capsys, case):
    path = tmp_path / "cartpole.zip"
    if case == "tampered":
        shutil.copy(expert_path("cartpole"), path)
        with open(path, "ab") as handle:
            handle.write(b"\0")
        message = f"expert file {path} has sha256 .* does not list; refusing to unpickle it"
    elif case == "missing":
        message = f"no expert file at {path}; train one with"
    else:
        path = tmp_path
        message = f"--path {tmp_path}: is a folder; expected an expert zip file"
    assert teachers_main(["evaluate", "cartpole", "--path", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(message, err), err
