"""Time per environment step of deep_coach and candere_coach beside the FLOP floor.

    python bench/bench_coach_step.py [--hidden 1024,1024] [--steps 40]

One torch thread. Each run first fills its buffer until updates start, then times
``--steps`` environment steps, each with one minibatch update. The floor is the FLOPs of one
update divided by this machine's single-thread matrix-multiply rate, measured in the same
run on the update's own layer shapes. Prints per-step times and the ratios against the
targets (CANDERE-COACH <= 1.15x Deep COACH; both <= 1.3x the floor).

Then the per-step cost of Deep COACH's published settings against today's step (Adam, no
entropy bonus) in the same run, as ratios: the entropy bonus at the current state and over
the batch (beta 1.5), and the plain SGD step. The variants are timed in alternating rounds
(median of ``--rounds``) so that a change in the machine's load hits all of them alike, and
timed in CPU time of this process (``time.process_time``), which a busy machine inflates less
than wall time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from candere.config import RunConfig
from candere.runs.run import Run


def layer_shapes(obs_dim: int, hidden: tuple[int, ...], n_out: int) -> list[tuple[int, int]]:
    """(inputs, outputs) of each linear layer of an MLP ``obs_dim -> *hidden -> n_out``."""
    sizes = (obs_dim, *hidden, n_out)
    return list(zip(sizes[:-1], sizes[1:], strict=True))


def update_flops(rows: int, shapes: list[tuple[int, int]]) -> float:
    """Forward 2*i*o*R per layer; backward 4*i*o*R (weights and inputs), 2*i*o*R for layer 1."""
    total = 0.0
    for index, (n_in, n_out) in enumerate(shapes):
        total += 2 * n_in * n_out * rows * (2 if index == 0 else 3)
    return total


def matmul_rate(rows: int, shapes: list[tuple[int, int]], repeats: int = 5) -> float:
    """FLOP/s of forward+backward matmuls of the given shapes on one thread (best of repeats)."""
    mats = [(torch.randn(rows, i), torch.randn(i, o), torch.randn(rows, o)) for i, o in shapes]
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for x, w, g in mats:
            _ = x @ w  # forward
            _ = g @ w.T  # gradient of the input
            _ = x.T @ g  # gradient of the weight
        best = min(best, time.perf_counter() - start)
    return sum(6 * i * o * rows for i, o in shapes) / best


PUBLISHED_VARIANTS = {
    "adam, no entropy (today)": {},
    "entropy 1.5 at the current state": {"entropy_coef": 1.5, "entropy_placement": "current"},
    "entropy 1.5 over the batch rows": {"entropy_coef": 1.5, "entropy_placement": "batch"},
    "sgd (plain step)": {"actor_optimizer": "sgd"},
    "sgd + entropy 1.5 current (published)": {"actor_optimizer": "sgd", "entropy_coef": 1.5},
}


def time_steps(algorithm: str, hidden: tuple[int, ...], steps: int, batch_size: int = 256,
               clock=time.perf_counter, **settings) -> tuple[float, Run]:
    """Seconds per environment step of a CartPole run of ``algorithm`` (30 % noise) once its
    updates run, by ``clock`` over ``steps`` steps after 5 warm-up steps; and the run."""
    config = RunConfig.from_dict({"algorithm": algorithm, "noise": 0.3, "actor_hidden": hidden,
                                  "batch_size": batch_size, "eval_every": 10**9, "steps": 10**6,
                                  "entropy_coef": 0.0, **settings})
    run = Run(config)
    while run.updates == 0:
        run.advance(1)
    run.advance(5)  # warm-up
    start = clock()
    run.advance(steps)
    return (clock() - start) / steps, run


def main() -> None:
    """Command line: print the update step's cost against its FLOP floor and the published
    settings' ratios (the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hidden", default="1024,1024")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--variant-hidden", default="64,64",
                        help="actor of the published-settings comparison (default: the local preset's)")
    parser.add_argument("--variant-batch", type=int, default=64)
    parser.add_argument("--variant-steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    config = RunConfig().resolved()
    rows = config.batch_size * config.window
    shapes = layer_shapes(4, hidden, 2)
    flops = update_flops(rows, shapes)
    rate = matmul_rate(rows, shapes)
    floor = flops / rate
    coach, _ = time_steps("deep_coach", hidden, args.steps)
    candere, _ = time_steps("candere_coach", hidden, args.steps)
    print(f"actor {hidden}, batch {config.batch_size} events x window {config.window} = {rows} rows")
    print(f"update FLOPs (actor fwd+bwd): {flops / 1e9:.2f} GFLOP; matmul rate {rate / 1e9:.1f} GFLOP/s "
          f"-> floor {floor * 1e3:.1f} ms/step")
    print(f"deep_coach     {coach * 1e3:.1f} ms/step  ({coach / floor:.2f}x floor; target <= 1.3)")
    print(f"candere_coach  {candere * 1e3:.1f} ms/step  ({candere / floor:.2f}x floor; target <= 1.3)")
    print(f"candere_coach / deep_coach = {candere / coach:.3f} (target <= 1.15)")

    variant_hidden = tuple(int(h) for h in args.variant_hidden.split(","))
    times: dict[str, list[float]] = {name: [] for name in PUBLISHED_VARIANTS}
    for _ in range(args.rounds):
        for name, settings in PUBLISHED_VARIANTS.items():
            seconds, _ = time_steps("deep_coach", variant_hidden, args.variant_steps,
                                    args.variant_batch, clock=time.process_time, **settings)
            times[name].append(seconds)
    base = statistics.median(times["adam, no entropy (today)"])
    print(f"\nDeep COACH, actor {variant_hidden}, batch {args.variant_batch}, median of {args.rounds} "
          f"rounds of {args.variant_steps} steps (CPU time of this process, one thread):")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"  {name:40s} {median * 1e3:6.2f} ms/step  {median / base:.3f}x today's step")


if __name__ == "__main__":
    main()
