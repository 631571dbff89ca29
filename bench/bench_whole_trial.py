"""Whole trials as a user runs them: conditions of each domain at 1, 10 and 30 seeds per trial,
through Tune, with their CPU and (``--profile``) where it goes.

    python bench/bench_whole_trial.py [--domains cartpole,lunarlander,doorkey]
        [--algorithms candere_coach,deep_coach] [--noises 0.3] [--seeds 1,10,30]
        [--steps N] [--profile] [--storage DIR] [--json FILE]

For each domain, algorithm, noise rate and seeds-per-trial S, one local-preset trial of the
condition (the domain's budget and pretraining size; seeds 0..S-1, one batched trial for
S > 1, a plain single-seed trial for S = 1) runs through
:func:`candere.tune.experiment.run_experiment` exactly as ``python -m candere.tune`` runs it
(the preset's checkpoints, actor reuse, one trial at a time). Ray is started once, first, and
its start-up is reported apart; "whole" is Ray's start plus the experiment's wall time, what
one command costs. "CPU" is the trial's own ``trial/cpu_seconds`` (its worker process from
building the run to its last report; absent at commits before it existed).

The split comes from the trial's own ``time/*`` metrics (candere.metrics), summed over its
reports (and over the seeds of a batched trial, whose shares add up to the batch's seconds):
setup (building the run), training environment steps, updates, filter, evaluation,
reporting (building reports, and Tune's time between the trial's steps: results and
checkpoints), the window's untimed rest, and outside the trial's steps: the worker's start,
imports, the teacher's loading, the final checkpoint (the experiment's wall time minus what
the trial measured). ``--profile`` also profiles each trial's worker with pyinstrument
(``CANDERE_PROFILE``, :mod:`candere.tune.trainable`) and prints its seconds by stage
(:mod:`trial_stages`: environment, teacher and channel, buffer, classifier, actor, the Python
around them, evaluation, setup and Tune); profiling slows a trial by a few percent.

Targets (issue 49): a 10-seed CartPole trial at most 2.0x a one-seed trial, and a 30-seed one
at most 4x, whole; LunarLander and DoorKey 10-seed trials at most half the CPU of the commit
before. The ratios are of one run of this script (run it at another commit, e.g. from a
worktree with ``PYTHONPATH=<worktree>``, for the absolute CPU there).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import tempfile
import time

PROFILE_WAIT_SECONDS = 600.0
"""How long to wait for a finished trial's profile: its worker saves it (hundreds of MB for a
long batched trial) in the trial's cleanup, after the experiment has returned."""
PARTS = ("setup", "env", "update", "filter", "eval", "report")
"""The ``time/<part>_seconds`` metrics summed per trial."""


def batch_seeds_key() -> str:
    """The trial config key that lists a batched trial's seeds in the package imported (the
    bench also times commits from before the key was renamed)."""
    try:
        from candere.trials.seed_batches import BATCH_SEEDS
    except ImportError:  # a commit before the rename: candere.trials.lanes
        return "lane_seeds"
    return BATCH_SEEDS


def result_per_seed(row: dict) -> dict | None:
    """A batched result row's ``{seed: metrics}`` (``per_seed``, or ``lanes`` before the
    rename), ``None`` for a single-seed row."""
    for key in ("per_seed", "lanes"):
        if isinstance(row.get(key), dict):
            return row[key]
    return None


def trial_config(domain: str, algorithm: str, noise: float, seeds: int, steps: int | None) -> dict:
    """The local preset's trial config of ``domain``'s default condition at ``noise``
    (its budget and pretraining size, no pretraining noise), seeds 0..S-1."""
    from tune_configs.figures import domain_defaults
    from tune_configs.presets import get_preset

    condition = {"domain": domain, "algorithm": algorithm, "noise": noise, **domain_defaults(domain),
                 "pretrain_noise": 0.0, "variant": "default"}
    config = get_preset("local").trial_config(condition, 0)
    if seeds > 1:
        config[batch_seeds_key()] = list(range(seeds))
    if steps is not None:
        config["steps"] = int(steps)
    return config


def time_split(trial_dir: str) -> dict[str, float]:
    """Seconds per part of one trial folder's ``result.json``: the sums of ``time/*_seconds``
    over its reports and seeds, ``window`` their windows, ``rows`` the reports, ``cpu`` the
    last report's ``trial/cpu_seconds`` (NaN where the commit did not report it)."""
    totals = dict.fromkeys((*PARTS, "window"), 0.0)
    rows = 0
    cpu = float("nan")
    with open(os.path.join(trial_dir, "result.json"), encoding="utf-8") as lines:
        for line in lines:
            row = json.loads(line)
            rows += 1
            cpu = float(row.get("trial/cpu_seconds", float("nan")))
            per_seed = result_per_seed(row)
            reports = list(per_seed.values()) if per_seed is not None else [row]
            for report in reports:
                for part in totals:
                    totals[part] += float(report.get(f"time/{part}_seconds", float("nan")))
    totals["rows"] = rows
    totals["cpu"] = cpu
    return totals


def run_trial(config: dict, storage: str, name: str) -> tuple[float, dict[str, float]]:
    """Wall seconds of the experiment of one trial and the trial's :func:`time_split` (with
    ``profile``: the trial's profile file, when one was written)."""
    from candere.tune.experiment import ExperimentSpec, run_experiment
    from tune_configs.presets import get_preset

    preset = get_preset("local")
    spec = ExperimentSpec(name=name, trials=[config], storage=storage, max_concurrent=1,
                          checkpoint_every=preset.checkpoint_every,
                          keep_checkpoints=preset.keep_checkpoints, progress_interval=10**6)
    start = time.perf_counter()
    outcome = run_experiment(spec)
    wall = time.perf_counter() - start
    if not outcome.ok:
        raise RuntimeError(f"{name}: the trial did not finish: {outcome.errors}")
    (trial_dir,) = glob.glob(os.path.join(storage, name, "*", "result.json"))
    split = time_split(os.path.dirname(trial_dir))
    profiles = os.environ.get("CANDERE_PROFILE")
    if profiles:  # the trainable names its profile by the trial id, which the trial's folder holds
        folder = os.path.basename(os.path.dirname(trial_dir))
        # the worker writes it in the trial's cleanup, after the experiment has returned
        deadline = time.monotonic() + PROFILE_WAIT_SECONDS
        while True:
            found = [f for f in glob.glob(os.path.join(profiles, "*.pyisession"))
                     if os.path.basename(f)[: -len(".pyisession")] in folder]
            if found or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        split["profile"] = found[0] if found else ""
    return wall, split


def rows_check(hidden: tuple[int, ...] = (64, 64), rows: int = 20, trials: int = 20) -> None:
    """Print which row counts change a float32 actor forward's rows here: for ``M`` rows, does
    ``net(x[:M])`` equal ``net(x)[:M]`` bit for bit (``rows`` rows in ``x``)? The single run's
    forward, ``nn.Sequential``, and the batched run's, a 10-seed ``BatchedMLP``. Where some
    ``M`` differs, merging the greedy and sampled policies' forwards (2E rows instead of E, or
    live_greedy + live_sampled instead of each) would change evaluation results."""
    import torch

    from candere.networks import BatchedMLP, actor_network

    torch.set_num_threads(1)
    torch.manual_seed(0)
    single, batched = set(), set()
    with torch.no_grad():
        for _ in range(trials):
            nets = [actor_network(4, hidden, 2) for _ in range(10)]
            x = torch.randn(10, rows, 4)
            full = nets[0](x[0])
            single |= {m for m in range(1, rows + 1) if not torch.equal(nets[0](x[0, :m]), full[:m])}
            batched_net = BatchedMLP(nets)
            full = batched_net(x)
            batched |= {m for m in range(1, rows + 1) if not torch.equal(batched_net(x[:, :m]), full[:, :m])}
    print(f"actor {hidden}: rows M (of {rows}) whose forward differs from the {rows}-row one in some "
          f"bit: single network {sorted(single) or 'none'}; 10 batched seeds {sorted(batched) or 'none'}")


CONTROLLER = (0.1, 0.5, 10.0, 2.0)
"""A linear CartPole controller (push right when ``obs @ CONTROLLER > 0``): it balances 1000 steps."""


def balancing(network) -> None:
    """Set a 2x64 actor's weights so that its greedy policy is :data:`CONTROLLER` (its sampled
    policy a sharp version of it): every evaluation episode then runs 1000 steps."""
    import torch

    first, second, last = (m for m in network if isinstance(m, torch.nn.Linear))
    with torch.no_grad():
        for layer in (first, second, last):
            layer.weight.zero_()
            layer.bias.zero_()
        gains = torch.tensor(CONTROLLER)
        first.weight[0], first.weight[1] = gains, -gains
        second.weight[0, 0] = second.weight[1, 1] = 1.0
        last.weight[1, 0], last.weight[1, 1] = 200.0, -200.0


def eval_only(repeats: int = 3) -> None:
    """CPU seconds of one evaluation (2 policies x 10 episodes x 1000 steps) of a balancing
    policy: Gymnasium environments in lockstep (``vector=False``, the per-environment steps)
    against the NumPy CartPole, for a single run and for batched runs of 1 and 10 seeds."""
    import torch

    from candere.config import RunConfig
    from candere.runs.batched import BatchedRun
    from candere.runs.run import Run

    torch.set_num_threads(1)
    config = RunConfig.from_dict({"algorithm": "candere_coach", "actor_hidden": (64, 64),
                                  "batch_size": 64, "eval_episodes": 10, "noise": 0.3})
    runs = {"single Run": Run(config), "batched S=1": BatchedRun(config, [0]),
            "batched S=10": BatchedRun(config, range(10))}
    print("one evaluation of a balancing policy, CPU seconds (median of "
          f"{repeats}): Gymnasium environments / NumPy CartPole")
    for name, run in runs.items():
        seed_runs = run.seed_runs if isinstance(run, BatchedRun) else [run]
        for seed_run in seed_runs:
            balancing(seed_run.learner.network)
        if isinstance(run, BatchedRun):
            run.learner.load_from_seed_runs([seed_run.learner.network for seed_run in seed_runs],
                                        [seed_run.learner.optimizer.state_dict() for seed_run in seed_runs])
        times = {}
        for vector in (False, True):
            samples = []
            for _ in range(repeats):
                start = time.process_time()
                returns = run.episode_returns(vector=vector)
                samples.append(time.process_time() - start)
            assert (returns["greedy"] == 1000).all()
            times[vector] = sorted(samples)[repeats // 2]
        print(f"  {name}: {times[False]:.2f} / {times[True]:.2f} s ({times[False] / times[True]:.1f}x)")


def main() -> None:
    """Command line: time whole local-preset trials and print their split (the module
    docstring)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domains", default="cartpole")
    parser.add_argument("--algorithms", default="candere_coach")
    parser.add_argument("--noises", default="0.3")
    parser.add_argument("--seeds", default="1,10", help="seeds per trial, e.g. 1,10,30")
    parser.add_argument("--steps", type=int, default=None, help="shorter trials (default: the preset's)")
    parser.add_argument("--storage", default=None, help="results root (default: a temporary folder)")
    parser.add_argument("--profile", action="store_true",
                        help="profile each trial's worker (pyinstrument) and print its stages")
    parser.add_argument("--json", default=None, help="also write every trial's numbers to this file")
    parser.add_argument("--rows-check", action="store_true",
                        help="instead: print which row counts change a forward's rows (no trial)")
    parser.add_argument("--eval-only", action="store_true",
                        help="instead: time one evaluation, Gymnasium against NumPy CartPole (no trial)")
    args = parser.parse_args()
    if args.eval_only:
        eval_only()
        return
    if args.rows_check:
        for hidden in ((64, 64), (16, 16)):
            rows_check(hidden)
        return
    from candere.tune.cluster import connect

    domains = args.domains.split(",")
    algorithms = args.algorithms.split(",")
    noises = [float(n) for n in args.noises.split(",")]
    sizes = [int(s) for s in args.seeds.split(",")]
    storage = args.storage or tempfile.mkdtemp(prefix="bench-whole-trial-")
    if args.profile:
        os.environ["CANDERE_PROFILE"] = os.path.join(storage, "profiles")  # before Ray starts its workers
    print(f"load average at start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores); "
          f"storage {storage}", flush=True)
    start = time.perf_counter()
    connect(None)
    ray_start = time.perf_counter() - start
    print(f"Ray start: {ray_start:.1f} s", flush=True)
    results = {}
    for domain in domains:
        for algorithm in algorithms:
            for noise in noises:
                for seeds in sizes:
                    config = trial_config(domain, algorithm, noise, seeds, args.steps)
                    name = f"whole-{domain}-{algorithm}-noise{noise:g}-S{seeds}"
                    wall, split = run_trial(config, storage, name)
                    split["steps"] = int(config["steps"])
                    results[domain, algorithm, noise, seeds] = wall, split
                    print(f"  {name}: {wall:.1f} s wall, {split['cpu']:.1f} s CPU "
                          f"(load average now {os.getloadavg()[0]:.1f})", flush=True)
    print("\nLocal preset, seconds per trial (a batched trial: all its seeds):")
    header = ["domain", "algorithm", "noise", "S", "whole", "experiment", "CPU", *PARTS, "window rest",
              "outside steps"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for (domain, algorithm, noise, seeds), (wall, split) in results.items():
        measured = split["setup"] + split["window"] + split["report"]
        rest = split["window"] - sum(split[p] for p in ("env", "update", "filter", "eval"))
        cells = [domain, algorithm, f"{noise:.0%}", str(seeds), f"{ray_start + wall:.1f}", f"{wall:.1f}",
                 f"{split['cpu']:.1f}", *(f"{split[p]:.1f}" for p in PARTS), f"{rest:.1f}",
                 f"{wall - measured:.1f}"]
        print("| " + " | ".join(cells) + " |")
    if args.profile:
        from trial_stages import ORDER, stage_seconds

        print("\nWhere the trial thread's time goes (pyinstrument, seconds; share of the profile):")
        print("| domain | algorithm | S | " + " | ".join(ORDER) + " | profiled |")
        print("|" + "---|" * (len(ORDER) + 4))
        for (domain, algorithm, _noise, seeds), (_, split) in results.items():
            if not split.get("profile"):
                continue
            stages = stage_seconds(split["profile"])
            split["stages"] = stages
            total = stages["total"] or float("nan")
            cells = [f"{stages[s]:.1f} ({stages[s] / total:.0%})" for s in ORDER]
            print(f"| {domain} | {algorithm} | {seeds} | " + " | ".join(cells)
                  + f" | {stages['total']:.1f} |")
    print()
    for (domain, algorithm, noise, seeds), (wall, split) in results.items():
        one = results.get((domain, algorithm, noise, 1))
        if seeds > 1 and one is not None:
            whole = (ray_start + wall) / (ray_start + one[0])
            print(f"{domain} {algorithm} {noise:.0%}: {seeds} seeds / 1 seed, whole (Ray start included): "
                  f"{whole:.2f}x; experiments alone: {wall / one[0]:.2f}x; "
                  f"CPU: {split['cpu'] / one[1]['cpu']:.2f}x; CPU per seed {split['cpu'] / seeds:.1f} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump([{"domain": d, "algorithm": a, "noise": n, "seeds": k, "ray_start": ray_start,
                        "wall": w, **{key: v for key, v in sp.items() if key != "profile"}}
                       for (d, a, n, k), (w, sp) in results.items()], out, indent=1)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # trial_stages beside this file
    sys.exit(main())
