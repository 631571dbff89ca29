"""Benchmark of the Tune orchestration (prints its figures; not a test).

    python bench/bench_tune.py            # all three measurements, about 4 minutes on 2 cores
    python bench/bench_tune.py --cost     # also re-measure the cost model's ms per step
    python bench/bench_tune.py --concurrency-only [--full-ray]   # measurement 3 only

1. wall time of the smoke grid ``fig:exp1`` (10 trials) with and without actor reuse;
2. Tune's overhead per iteration against the same run in a plain loop, at the local preset's
   step size (1000 env steps of a CartPole CANDERE-COACH run, 2x64 actor, batch 64), with a
   checkpoint every iteration as the local preset does;
3. throughput (env steps per second) of 4 such trials with 1 and with 2 concurrent trials.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import ray
import torch
from ray import tune

from candere.config import RunConfig
from candere.runs.run import Run
from candere.trials.configs import split_config
from candere.tune.cluster import connect
from candere.tune.experiment import ExperimentSpec, run_experiment
from candere.tune.trainable import cached_teacher
from tune_configs.grids import get_grid
from tune_configs.presets import get_preset


class ResultClock(tune.Callback):
    """Driver-side arrival time of every result, per trial."""

    def __init__(self):
        self.times: dict[str, list[float]] = {}
        self.step_seconds: dict[str, list[float]] = {}

    def on_trial_result(self, iteration, trials, trial, result, **info) -> None:
        self.times.setdefault(trial.trial_id, []).append(time.perf_counter())
        self.step_seconds.setdefault(trial.trial_id, []).append(result["time_this_iter_s"])


def local_trial(steps: int, seed: int = 0) -> dict:
    """A local-preset CartPole CANDERE-COACH trial config with ``steps`` steps."""
    condition = get_grid("fig:all_plot").conditions[0]
    config = get_preset("local").trial_config(condition, seed)
    config["steps"] = steps
    return config


def _run(trials: list[dict], storage: str, name: str, **options) -> float:
    spec = ExperimentSpec(name=name, trials=trials, storage=storage, **options)
    start = time.perf_counter()
    outcome = run_experiment(spec)
    assert outcome.ok, outcome.errors
    return time.perf_counter() - start


def bench_actor_reuse(storage: str) -> None:
    """Smoke grid wall time with and without actor reuse."""
    trials = get_grid("fig:exp1").trials(get_preset("smoke"))
    for reuse in (True, False):
        wall = _run(trials, storage, f"reuse-{reuse}", reuse_actors=reuse, keep_checkpoints=None)
        print(f"smoke fig:exp1 ({len(trials)} trials): reuse_actors={reuse}: {wall:.1f} s wall")


def bench_overhead(storage: str, iterations: int = 8) -> None:
    """Seconds per iteration in Tune (driver clock between results) against a plain loop."""
    config = local_trial(iterations * 1000)
    run_config, orchestration = split_config(config)
    torch.set_num_threads(1)
    run = Run(run_config, teacher=cached_teacher(run_config.domain))
    plain = []
    for _ in range(iterations):
        start = time.perf_counter()
        run.advance(orchestration["report_every"])
        plain.append(time.perf_counter() - start)
    clock = ResultClock()
    spec = ExperimentSpec(name="overhead", trials=[config], storage=storage, keep_checkpoints=4)
    from candere.tune import experiment

    original = experiment._tuner

    def with_clock(spec):
        tuner, resumed, orphans = original(spec)
        tuner._local_tuner._run_config.callbacks.append(clock)
        return tuner, resumed, orphans

    experiment._tuner = with_clock
    try:
        run_experiment(spec)
    finally:
        experiment._tuner = original
    arrivals = next(iter(clock.times.values()))
    steps = next(iter(clock.step_seconds.values()))[1:]
    tuned = [b - a for a, b in zip(arrivals[:-1], arrivals[1:], strict=True)]
    # the first iteration fills the buffer (cheap steps); compare iterations 2.. on both sides
    plain_mean, tuned_mean = statistics.mean(plain[1:]), statistics.mean(tuned)
    step_mean = statistics.mean(steps)
    print(f"per iteration of 1000 steps (local preset, CartPole CANDERE-COACH, checkpoint "
          f"each): plain loop {plain_mean:.3f} s; in Tune: step() {step_mean:.3f} s, between "
          f"results {tuned_mean:.3f} s")
    print(f"  Tune's own cost per iteration (result, checkpoint, scheduling): "
          f"{tuned_mean - step_mean:.3f} s = {100 * (tuned_mean - step_mean) / step_mean:.1f}%;"
          f" whole iteration against the plain loop: {100 * (tuned_mean - plain_mean) / plain_mean:+.1f}%")


def _process_table() -> tuple[dict[int, list[int]], dict[int, tuple[float, str]]]:
    tick = os.sysconf("SC_CLK_TCK")
    children: dict[int, list[int]] = {}
    stats: dict[int, tuple[float, str]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()
            cmd = open(f"/proc/{entry}/cmdline").read().replace("\0", " ").strip()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        stats[int(entry)] = ((int(fields[11]) + int(fields[12])) / tick, cmd)
    return children, stats


class CpuSampler:
    """CPU seconds used while active by this driver, the trial workers and Ray's other
    processes (the driver's descendants), sampled every ``interval`` s so that processes
    ending meanwhile still count (up to their last sample)."""

    def __init__(self, interval: float = 0.5):
        import threading

        self.interval = interval
        self.first: dict[int, float] = {}
        self.last: dict[int, tuple[float, str]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _sample(self, initial: bool = False) -> None:
        children, stats = _process_table()
        pids, stack = [os.getpid()], list(children.get(os.getpid(), []))
        while stack:
            pid = stack.pop()
            pids.append(pid)
            stack.extend(children.get(pid, []))
        for pid in pids:
            if pid not in stats:
                continue
            if pid not in self.first:
                self.first[pid] = stats[pid][0] if initial else 0.0
            self.last[pid] = stats[pid]

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            self._sample()

    def __enter__(self) -> CpuSampler:
        self._sample(initial=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()

    def totals(self) -> dict[str, float]:
        """CPU seconds used since the first sample, per group of processes."""
        out = {"driver": 0.0, "trial workers": 0.0, "ray daemons": 0.0}
        for pid, (seconds, cmd) in self.last.items():
            used = seconds - self.first.get(pid, 0.0)
            if pid == os.getpid():
                out["driver"] += used
            elif cmd.startswith("ray::") and "Agent" not in cmd:
                out["trial workers"] += used
            else:
                out["ray daemons"] += used
        return out


def bench_concurrency(storage: str, n_trials: int = 4, steps: int = 4000) -> None:
    """Env steps per second with 1 and 2 concurrent trials; CPU share of the driver and of
    Ray's daemons during each."""
    trials = [local_trial(steps, seed) for seed in range(n_trials)]
    rates = {}
    for concurrent in (1, 2):
        with CpuSampler() as sampler:
            wall = _run(trials, storage, f"concurrency-{concurrent}", max_concurrent=concurrent,
                        keep_checkpoints=2)
        rates[concurrent] = n_trials * steps / wall
        shares = ", ".join(f"{kind} {100 * seconds / wall:.1f}%"
                           for kind, seconds in sampler.totals().items())
        print(f"{n_trials} local-preset trials x {steps} steps, max_concurrent={concurrent}: "
              f"{wall:.1f} s wall, {rates[concurrent]:.0f} env steps/s; CPU (of one core): {shares}")
    print(f"speed-up with 2 concurrent trials: {rates[2] / rates[1]:.2f}x")


def bench_cost() -> None:
    """Milliseconds per env step once updates run, per domain and actor width (one thread)."""
    torch.set_num_threads(1)
    for domain in ("cartpole", "doorkey", "lunarlander"):
        for hidden, batch in (((16, 16), 8), ((64, 64), 64), ((256, 256), 256), ((1024, 1024), 256)):
            config = RunConfig.from_dict({"domain": domain, "algorithm": "candere_coach",
                                          "noise": 0.3, "steps": 10**6, "eval_every": 10**6,
                                          "actor_hidden": hidden, "batch_size": batch})
            run = Run(config, teacher=cached_teacher(domain))
            run.advance(batch * config.frequency + 5)
            n = 300 if hidden[0] == 1024 else 1000
            start = time.perf_counter()
            run.advance(n)
            print(f"cost {domain:12} {hidden[0]:>5} wide, batch {batch:>3}: "
                  f"{1000 * (time.perf_counter() - start) / n:.1f} ms per env step")


def main() -> None:
    """Run the benchmarks and print their figures."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cost", action="store_true", help="also re-measure the cost model")
    parser.add_argument("--concurrency-only", action="store_true",
                        help="only the 1-vs-2 concurrent trials measurement")
    parser.add_argument("--full-ray", action="store_true",
                        help="start the local Ray with all its processes (not lean), to compare")
    args = parser.parse_args()
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if args.cost:
        bench_cost()
    with tempfile.TemporaryDirectory(prefix="bt", dir="/tmp") as base:
        connect(None, temp_dir=f"{base}/ray", lean=not args.full_ray)
        print("local Ray:", "full (all processes)" if args.full_ray else "lean (cluster.lean_ray)")
        try:
            if not args.concurrency_only:
                bench_actor_reuse(f"{base}/results")
                bench_overhead(f"{base}/results")
            bench_concurrency(f"{base}/results")
        finally:
            ray.shutdown()
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
