"""Real drivers and real clusters: ``kill -9`` of the driver mid-grid and a resume that
completes it with no trial lost or repeated; a two-node Ray cluster taking a grid through
``ray job submit --working-dir``. Every process a test starts runs in a session of its own
(``start_new_session``) and is killed by session id at the end, so only those are stopped."""

from __future__ import annotations

import glob
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import pytest

from candere.tune.pack import pack_experiment
from tune_configs.figures import CONDITION_KEYS
from tune_configs.grids import get_grid
from tune_configs.presets import get_preset

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]


def session_processes(sid: int) -> list[int]:
    """PIDs of live processes in session ``sid``."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if os.getsid(int(entry)) == sid:
                    pids.append(int(entry))
            except OSError:
                continue
    return pids


def kill_sessions(sids: list[int], timeout: float = 10.0) -> None:
    """SIGKILL every process of the given sessions and wait until none is running."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = []
        for sid in sids:
            for pid in session_processes(sid):
                try:
                    state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
                except OSError:
                    continue
                if state != "Z":
                    alive.append(pid)
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except OSError:
                        pass
        if not alive:
            return
        time.sleep(0.2)
    raise AssertionError(f"processes of sessions {sids} still running")


def _grid_trial_keys(name: str) -> set[str]:
    trials = get_grid(name).trials(get_preset("smoke"))
    return {json.dumps({k: t[k] for k in (*CONDITION_KEYS, "seed")}, sort_keys=True) for t in trials}


def _check_experiment(folder: Path, grid: str) -> None:
    """Every trial of the grid once, each with iterations 1..3 once, ending at 300 steps."""
    trials = [p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")
              and (p / "params.json").exists()]
    found = []
    for trial in trials:
        params = json.loads((trial / "params.json").read_text())
        found.append(json.dumps({k: params[k] for k in (*CONDITION_KEYS, "seed")}, sort_keys=True))
        rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
        assert [r["training_iteration"] for r in rows] == [1, 2, 3], trial.name
        assert rows[-1]["env/steps"] == 300 and rows[-1]["done"] is True
        assert len({r["trial_id"] for r in rows}) == 1
    assert len(found) == len(set(found))  # no trial twice
    assert set(found) == _grid_trial_keys(grid)  # none lost


def _start_and_await_results(command: list[str], experiment: Path, n_results: int,
                             sids: list[int], quiet: bool = False) -> subprocess.Popen:
    """Start the driver in its own session (its id goes to ``sids``) and wait until
    ``n_results`` trial folders hold a result.json; the driver must still be running."""
    output = ({"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL} if quiet else
              {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True})
    driver = subprocess.Popen(command, cwd=ROOT, start_new_session=True, **output)
    sids.append(driver.pid)
    deadline = time.monotonic() + 180
    while len(glob.glob(f"{experiment}/*/result.json")) < n_results:
        assert driver.poll() is None, "the driver ended before it could be signalled"
        assert time.monotonic() < deadline, "no results after 180 s"
        time.sleep(0.2)
    return driver


@pytest.mark.slow  # default-suite siblings: the SIGKILL-and-resume tests of test_tune_loggers and test_search
def test_sigkill_of_the_driver_mid_grid_then_the_same_command_completes_it():
    base = tempfile.mkdtemp(prefix="rk", dir="/tmp")
    storage = f"{base}/results"
    command = [sys.executable, "-m", "candere.tune", "fig:exp1", "--preset", "smoke",
               "--storage", storage, "--ray-temp-dir", f"{base}/ray"]
    experiment = Path(storage, "fig_exp1-smoke")
    sids = []
    try:
        first = _start_and_await_results(command, experiment, 3, sids, quiet=True)
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        kill_sessions([first.pid])  # the embedded Ray the killed driver left
        states = glob.glob(f"{experiment}/experiment_state-*.json")
        assert states, "killed before the first experiment snapshot"

        second = subprocess.Popen(command, cwd=ROOT, start_new_session=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        sids.append(second.pid)
        output, _ = second.communicate(timeout=300)
        assert second.returncode == 0, output
        assert "resumed" in output and "10 trials finished, 0 errored" in output
        _check_experiment(experiment, "fig:exp1")
    finally:
        kill_sessions(sids)
        shutil.rmtree(base, ignore_errors=True)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_two_node_cluster_runs_a_smoke_grid_from_ray_job_submit():
    ray_cli = str(Path(sys.executable).with_name("ray"))
    if not Path(ray_cli).exists():
        pytest.skip("the ray command is not installed")
    pytest.importorskip("aiohttp", reason="ray job submit needs ray[default] (the cluster extra)")
    base = tempfile.mkdtemp(prefix="rc", dir="/tmp")
    gcs, dashboard = _free_port(), _free_port()
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
           "RAY_AUTH_TOKEN": secrets.token_hex(32)}  # a token for this test's cluster only
    env.pop("RAY_ADDRESS", None)
    sids = []

    def ray_start(*args: str) -> None:
        # Every agent port free-chosen: the defaults (e.g. the dashboard agent's 52365) may be
        # taken by another Ray on this machine, and then `ray job submit` finds no agent.
        ports = [f"--dashboard-agent-listen-port={_free_port()}",
                 f"--dashboard-agent-grpc-port={_free_port()}",
                 f"--runtime-env-agent-port={_free_port()}", f"--metrics-export-port={_free_port()}"]
        process = subprocess.Popen([ray_cli, "start", *args, *ports, "--disable-usage-stats"], env=env,
                                   start_new_session=True, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        sids.append(process.pid)
        output, _ = process.communicate(timeout=120)
        assert process.returncode == 0, output[-3000:]

    try:
        ray_start("--head", f"--port={gcs}", "--num-cpus=1", f"--temp-dir={base}/head",
                  "--dashboard-host=127.0.0.1", f"--dashboard-port={dashboard}")
        ray_start(f"--address=127.0.0.1:{gcs}", "--num-cpus=1", f"--temp-dir={base}/worker")
        storage = f"{base}/store"
        submit = [ray_cli, "job", "submit", f"--address=http://127.0.0.1:{dashboard}",
                  "--working-dir", ".", "--", "python", "-m", "candere.tune", "fig:ablation_ot_n30",
                  "--preset", "smoke", "--address", "auto", "--storage", storage]
        # `ray start` returns before the head's job agent is up; on a loaded machine the first
        # submissions are refused with "No available agent" (nothing runs), so retry those.
        deadline = time.monotonic() + 120
        while True:
            job = subprocess.run(submit, cwd=ROOT, env=env, capture_output=True, text=True,
                                 timeout=600)
            refused = "No available agent to submit job" in job.stdout + job.stderr
            if not refused or time.monotonic() > deadline:
                break
            time.sleep(3)
        assert job.returncode == 0, job.stdout[-4000:] + job.stderr[-2000:]
        assert "on the Ray cluster at auto (2 CPUs)" in job.stdout
        assert "3 trials finished, 0 errored" in job.stdout
        _check_experiment(Path(storage, "fig_ablation_ot_n30-smoke"), "fig:ablation_ot_n30")
    finally:
        kill_sessions(sids)
        shutil.rmtree(base, ignore_errors=True)


@pytest.mark.slow
def test_every_grid_runs_end_to_end_at_the_smoke_preset():
    """``paper_figures`` (the union of every grid) at ``smoke``: every trial ends at 300 steps."""
    base = tempfile.mkdtemp(prefix="rp", dir="/tmp")
    command = [sys.executable, "-m", "candere.tune", "paper_figures", "--preset", "smoke",
               "--storage", f"{base}/results", "--ray-temp-dir", f"{base}/ray"]
    process = subprocess.Popen(command, cwd=ROOT, start_new_session=True, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        output, _ = process.communicate(timeout=1800)
        assert process.returncode == 0, output[-3000:]
        _check_experiment(Path(base, "results", "paper_figures-smoke"), "paper_figures")
    finally:
        kill_sessions([process.pid])
        shutil.rmtree(base, ignore_errors=True)


def test_ctrl_c_reports_unfinished_trials_and_the_same_command_resumes_them_from_a_pack():
    # Tune ends fit() without an error on SIGINT; the trials it stopped or never started must
    # be reported as unfinished (exit 1), not as finished, and the rerun must run them.
    # Smoke trials end before a signal can land; two local-preset trials (15k steps, about a
    # minute each) give the driver time to be interrupted mid-trial. The rerun resumes from
    # the experiment packed and unpacked, as on another machine: a trial stopped with two
    # checkpoints must resume without Tune failing to delete the older one.
    base = tempfile.mkdtemp(prefix="ri", dir="/tmp")
    storage = f"{base}/results"
    name = "fig_exp1-local-seeds0-1-only-budget=inf-noise=0"
    command = [sys.executable, "-m", "candere.tune", "fig:exp1", "--preset", "local",
               "--seeds", "0-1", "--only", "noise=0", "--only", "budget=inf",
               "--seeds-per-trial", "1", "--storage", storage, "--ray-temp-dir", f"{base}/ray"]
    experiment = Path(storage, name)
    sids = []
    try:
        first = _start_and_await_results(command, experiment, 1, sids)
        deadline = time.monotonic() + 120
        while not glob.glob(f"{experiment}/*/checkpoint_000001"):
            assert first.poll() is None and time.monotonic() < deadline, "no second checkpoint"
            time.sleep(0.2)
        os.kill(first.pid, signal.SIGINT)
        output, _ = first.communicate(timeout=120)
        assert first.returncode == 1, output
        assert "2 of 2 trials did not finish (the experiment was stopped)" in output, output
        kill_sessions([first.pid])
        archive = Path(base, "packed.tar.gz")
        pack_experiment(experiment, archive)
        shutil.rmtree(experiment)
        with tarfile.open(archive) as tar:
            tar.extractall(storage, filter="data")

        second = subprocess.Popen(command, cwd=ROOT, start_new_session=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        sids.append(second.pid)
        output, _ = second.communicate(timeout=300)
        assert second.returncode == 0, output
        assert "resumed" in output and "2 trials finished, 0 errored" in output
        assert "Error handling checkpoint" not in output, output
        for trial in glob.glob(f"{experiment}/*/"):
            rows = [json.loads(line) for line in Path(trial, "result.json").read_text().splitlines()]
            assert [r["env/steps"] for r in rows] == list(range(1000, 15001, 1000)), trial
            assert rows[-1]["done"] is True
    finally:
        kill_sessions(sids)
        shutil.rmtree(base, ignore_errors=True)
