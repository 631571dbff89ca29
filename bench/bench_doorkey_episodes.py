"""DoorKey evaluation episodes: Gymnasium's environments stepped one by one against
:class:`candere.environments.doorkey_vector.DoorKeyEpisodes`, in process CPU seconds.

    python bench/bench_doorkey_episodes.py [--episodes 200] [--steps 250] [--seed 0]

Both play the same ``episodes`` episodes (seeds ``0 .. episodes-1``) by the same uniform
random actions (one ``(steps, episodes)`` draw), every live episode stepped per time step as
an evaluation does, up to ``steps`` time steps (250: DoorKey-5x5's truncation); the reset is
timed apart from the steps. Prints the CPU seconds of each, the steps taken and the
microseconds per episode step, and checks that both gave the same returns.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from candere.environments.domains import _make_doorkey
from candere.environments.doorkey_vector import DoorKeyEpisodes
from candere.environments.episodes import Episodes, GymEpisodes


def play(episodes: Episodes, seeds: list[int], actions: np.ndarray) -> tuple[float, float, int, np.ndarray]:
    """Play ``actions`` ``(steps, n)`` in ``episodes`` from ``seeds``; returns the CPU seconds
    of the reset and of the steps, the episode steps taken and the returns ``(n,)``."""
    start = time.process_time()
    episodes.reset(seeds)
    reset = time.process_time() - start
    running = np.ones(len(seeds), dtype=bool)
    returns = np.zeros(len(seeds))
    taken = 0
    start = time.process_time()
    for row in actions:
        if not running.any():
            break
        live = np.flatnonzero(running)
        _, rewards, ends = episodes.step(live, row[live])
        returns[live] += rewards
        running[live] = ~ends
        taken += len(live)
    steps = time.process_time() - start
    episodes.close()
    return reset, steps, taken, returns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    seeds = list(range(args.episodes))
    actions = np.random.default_rng(args.seed).integers(7, size=(args.steps, args.episodes))
    results = {}
    for name, episodes in (("gymnasium", GymEpisodes(_make_doorkey, args.episodes)),
                           ("numpy", DoorKeyEpisodes(args.episodes, _make_doorkey))):
        results[name] = play(episodes, seeds, actions)
        reset, steps, taken, _ = results[name]
        print(f"{name:9s}  reset {reset:7.3f} s  steps {steps:7.3f} s CPU  "
              f"{taken} episode steps  {1e6 * steps / taken:7.2f} us/step")
    assert results["gymnasium"][2] == results["numpy"][2]
    assert results["gymnasium"][3].tolist() == results["numpy"][3].tolist(), "returns differ"
    print(f"steps speed-up x{results['gymnasium'][1] / results['numpy'][1]:.0f}; returns identical")


if __name__ == "__main__":
    main()
