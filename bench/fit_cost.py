"""Fit the cost model's local-width prices (candere/tune/cost.py) to whole trials.

    python bench/fit_cost.py RESULTS.json [RESULTS.json ...]

Each file is what ``bench/bench_whole_trial.py --json`` wrote: one row per whole local-preset
trial (domain, algorithm, seeds S, steps of the preset, its ``trial/cpu_seconds``). Per domain,
the trials' CPU seconds are fitted by least squares to ``A + B * S`` over every algorithm's rows
(the model prices a domain's trial whatever its algorithm, so the fit sits between CANDERE-COACH
and the baselines), and written as the model's terms: ``ms_per_step = (A + B) / steps * 1000``,
the price of one seed's step, and the seed-batching marginal ``m = B / (A + B)``, the share of
that price each further seed adds (``cost.batch_factor``). Printed: the two terms per domain,
then each trial's CPU against the fitted price, as a ratio.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np


def local_steps(domain: str) -> int:
    """The local preset's horizon of ``domain`` (for rows written without ``steps``)."""
    from tune_configs.presets import get_preset

    return int(get_preset("local").run_settings(domain)["steps"])


def fit(rows: list[dict]) -> dict[str, tuple[float, float]]:
    """``{domain: (ms per one-seed step, marginal per further seed)}`` from whole-trial rows."""
    by_domain: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        row.setdefault("steps", local_steps(row["domain"]))
        if np.isfinite(row.get("cpu", float("nan"))):
            by_domain[row["domain"]].append(row)
    terms = {}
    for domain, trials in by_domain.items():
        seeds = np.array([t["seeds"] for t in trials], dtype=float)
        cpu = np.array([t["cpu"] for t in trials])
        steps = trials[0]["steps"]
        if len(set(seeds)) < 2:
            raise SystemExit(f"fit_cost.py: {domain} has trials of one size only ({seeds[0]:g} seeds)")
        slope, intercept = np.polyfit(seeds, cpu, 1)
        one = intercept + slope
        terms[domain] = (one / steps * 1000.0, slope / one)
    return terms


def main() -> int:
    """Command line (the module docstring)."""
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    rows = []
    for path in sys.argv[1:]:
        with open(path, encoding="utf-8") as file:
            rows += json.load(file)
    terms = fit(rows)
    for domain, (ms, marginal) in terms.items():
        print(f"{domain}: {ms:.2f} ms per one-seed step, marginal {marginal:.3f} per further seed")
    print("\n| domain | algorithm | S | CPU s | fitted s | measured / fitted |")
    print("| --- | --- | --- | --- | --- | --- |")
    for row in rows:
        if row["domain"] not in terms or not np.isfinite(row.get("cpu", float("nan"))):
            continue
        ms, marginal = terms[row["domain"]]
        price = row["steps"] * ms / 1000.0 * (1.0 + marginal * (row["seeds"] - 1))
        print(f"| {row['domain']} | {row['algorithm']} | {row['seeds']} | {row['cpu']:.0f} | {price:.0f} | "
              f"{row['cpu'] / price:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
