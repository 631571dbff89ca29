"""The online noise-rate estimate beside the true p: CartPole, symmetric noise, N = 30.

    python bench/bench_noise_estimate.py --out results/noise_estimate [--steps 15000] [--seeds 0,1,2]

For every noise rate (20, 30, 40 %) and seed, runs ``python -m candere.runs`` twice at the
project's local preset (2x64 actor, batch 64): once with ``assumed_noise="estimate"`` and
once told the true p. Each run's JSON lines go to ``OUT/<p>_<seed>_<mode>.jsonl`` (a run whose
file is complete is not rerun). Then prints a Markdown table: the classifier's
cross-validated accuracy a, the estimate at 500 labels (the report at step 5000, i.e. the
mean over the updates of labels 401-500) and its error, the final estimate, and the final
greedy return of both runs. "Accuracy on visited pairs" is the truth-based metric
``filter/classifier_accuracy`` of the same report (metrics only): the accuracy the formula
would need, beside the ``a`` it is given.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

RATES = (0.2, 0.3, 0.4)
PRESET = ["--actor-hidden", "64,64", "--set", "batch_size=64", "--pretrain-size", "30"]


def run_once(out: Path, noise: float, seed: int, mode: str, steps: int) -> list[dict]:
    """One run's reports (cached in ``out``)."""
    path = out / f"{noise:.2f}_{seed}_{mode}.jsonl"
    if path.exists():
        rows = [json.loads(line) for line in path.read_text().splitlines() if line]
        if rows and rows[-1]["env/steps"] >= steps:
            return rows
    assumed = '"estimate"' if mode == "estimate" else str(noise)
    command = [sys.executable, "-m", "candere.runs", "--domain", "cartpole", "--algorithm", "candere_coach",
               "--noise", str(noise), "--seed", str(seed), "--steps", str(steps), *PRESET,
               "--set", f"assumed_noise={assumed}", "--no-progress", "--out", str(path)]
    print(" ".join(command), file=sys.stderr, flush=True)
    subprocess.run(command, check=True)
    return [json.loads(line) for line in path.read_text().splitlines() if line]


def classifier_accuracy(noise: float, seed: int) -> float:
    """The cross-validated accuracy a the estimating run's filter uses (rebuilt, no steps taken)."""
    import torch

    from candere.config import RunConfig
    from candere.runs.run import Run

    torch.set_num_threads(1)

    config = RunConfig.from_dict({"domain": "cartpole", "algorithm": "candere_coach", "noise": noise,
                                  "seed": seed, "actor_hidden": (64, 64), "batch_size": 64,
                                  "pretrain_size": 30, "assumed_noise": "estimate"})
    return Run(config).noise_filter.estimator.accuracy


def at_step(rows: list[dict], step: int, key: str) -> float:
    """``key`` of the report at ``step`` (NaN if absent)."""
    for row in rows:
        if row["env/steps"] == step:
            value = row[key]
            return float("nan") if value is None else float(value)
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    """Run the grid (cached) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--steps", type=int, default=15_000)
    parser.add_argument("--seeds", default="0,1,2")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    lines = ["| p | seed | a (CV, pretraining box) | accuracy on visited pairs at 500 labels | "
             "estimate at 500 labels | error | estimate at end | final return, estimated p | "
             "final return, true p |", "|---|---|---|---|---|---|---|---|---|"]
    summary: dict[float, list[tuple[float, float, float]]] = {}
    for noise in RATES:
        for seed in seeds:
            est = run_once(args.out, noise, seed, "estimate", args.steps)
            true = run_once(args.out, noise, seed, "true", args.steps)
            p500 = at_step(est, 5000, "filter/estimated_noise")
            p_end = at_step(est, args.steps, "filter/estimated_noise")
            r_est, r_true = est[-1]["eval/return_mean"], true[-1]["eval/return_mean"]
            a = classifier_accuracy(noise, seed)
            summary.setdefault(noise, []).append((p500 - noise, r_est, r_true))
            visited = at_step(est, 5000, "filter/classifier_accuracy")
            lines.append(f"| {noise:.1f} | {seed} | {a:.3f} | {visited:.3f} | {p500:.3f} | "
                         f"{p500 - noise:+.3f} | {p_end:.3f} | {r_est:.1f} | {r_true:.1f} |")
    lines += ["", "| p | mean error at 500 labels | mean abs error | mean final return, estimated p | "
              "mean final return, true p |", "|---|---|---|---|---|"]
    for noise, values in summary.items():
        err, r_est, r_true = (np.array(v) for v in zip(*values, strict=True))
        lines.append(f"| {noise:.1f} | {err.mean():+.3f} | {np.abs(err).mean():.3f} | {r_est.mean():.1f} | "
                     f"{r_true.mean():.1f} |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
