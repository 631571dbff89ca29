"""A seed-batched run's resident memory as its evaluations go by, with and without giving the
freed heap back after each evaluation (:mod:`candere.runs.heap`).

    python bench/bench_trial_memory.py [--domain lunarlander] [--algorithm candere_coach]
        [--seeds 10] [--steps 6000]

Builds the local preset's run of the condition (30 % noise, the domain's budget and
pretraining size) with ``--seeds`` seeds batched, in this process, and advances it 1,000
steps at a time (one evaluation each, as the preset's ``eval_every``), printing the process's
resident set (VmRSS) after each; first with ``release_freed_heap`` turned into a no-op (the
code before it existed), then as the package runs. Both runs in one process, one after the
other: the second starts from the first's heap, so its growth, not its level, is the measure.
"""

from __future__ import annotations

import argparse
import os
import time


def resident_mb() -> float:
    """This process's VmRSS in MiB."""
    with open(f"/proc/{os.getpid()}/status") as status:
        for line in status:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return float("nan")


def growth(domain: str, algorithm: str, seeds: int, steps: int) -> list[float]:
    """VmRSS in MiB after building the run and after each 1,000 steps."""
    import torch

    from candere.runs.batched import BatchedRun
    from candere.trials.configs import split_config
    from tune_configs.figures import domain_defaults
    from tune_configs.presets import get_preset

    torch.set_num_threads(1)
    condition = {"domain": domain, "algorithm": algorithm, "noise": 0.3, **domain_defaults(domain),
                 "pretrain_noise": 0.0, "variant": "default"}
    run_config, _ = split_config(get_preset("local").trial_config(condition, 0))
    run = BatchedRun(run_config, list(range(seeds)))
    sizes = [resident_mb()]
    while run.steps < steps:
        run.advance(1000)
        sizes.append(resident_mb())
    return sizes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--domain", default="lunarlander")
    parser.add_argument("--algorithm", default="candere_coach")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=6000)
    args = parser.parse_args()
    from candere.runs import batched, run

    trimmed = batched.release_freed_heap
    rows = {}
    for name, release in (("without the trim", lambda: False), ("with the trim", trimmed)):
        batched.release_freed_heap = run.release_freed_heap = release
        start = time.perf_counter()
        rows[name] = growth(args.domain, args.algorithm, args.seeds, args.steps)
        sizes = ", ".join(f"{x:.0f}" for x in rows[name])
        print(f"{name}: VmRSS MiB after building, then every 1,000 steps: {sizes} "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    grew = {name: sizes[-1] - sizes[1] for name, sizes in rows.items()}
    print(f"growth from 1,000 to {args.steps:,} steps: without {grew['without the trim']:.0f} MiB, "
          f"with {grew['with the trim']:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
