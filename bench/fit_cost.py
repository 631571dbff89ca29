"""Fit the cost model's local-width prices (candere/tune/cost.py) to whole trials.

    python bench/fit_cost.py RESULTS.json [RESULTS.json ...]

Each file is what ``bench/bench_whole_trial.py --json`` wrote: one row per whole local-preset
trial (domain, algorithm, seeds S, steps of the preset, its ``trial/cpu_seconds``). Per domain,
the batched trials' (S > 1) CPU seconds are fitted by least squares to ``A + B * S`` over
every algorithm's rows (the model prices a domain's trial whatever its algorithm, so the fit
sits between CANDERE-COACH and the baselines), and written as the model's terms
(``cost.BATCHED_MS_PER_STEP``): ``A / steps`` and ``B / steps`` in milliseconds per environment
step, the batch's own and each seed's. Single-seed trials (S = 1, a plain ``Run``, another code
path) are priced apart, their mean milliseconds per step (``cost.MS_PER_STEP``). Printed: the
terms per domain, then each trial's CPU against its fitted price, as a ratio.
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


def fit(rows: list[dict]) -> dict[str, dict[str, float]]:
    """``{domain: {"batch", "seed", "single"}}`` milliseconds per environment step from whole-trial
    rows: the batched trials' fit ``batch + seed * S`` and the single-seed trials' mean (NaN
    where a domain has none)."""
    by_domain: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        row.setdefault("steps", local_steps(row["domain"]))
        if np.isfinite(row.get("cpu", float("nan"))):
            by_domain[row["domain"]].append(row)
    terms = {}
    for domain, trials in by_domain.items():
        batched = [t for t in trials if t["seeds"] > 1]
        single = [t["cpu"] / t["steps"] * 1000.0 for t in trials if t["seeds"] == 1]
        if len({t["seeds"] for t in batched}) < 2:
            raise SystemExit(f"fit_cost.py: {domain} needs batched trials of two sizes or more")
        per_step = np.array([t["cpu"] / t["steps"] * 1000.0 for t in batched])
        seed, batch = np.polyfit(np.array([t["seeds"] for t in batched], dtype=float), per_step, 1)
        terms[domain] = {"batch": float(batch), "seed": float(seed),
                         "single": float(np.mean(single)) if single else float("nan")}
    return terms


def price(terms: dict[str, float], seeds: int, steps: int) -> float:
    """The fitted CPU seconds of a trial of ``seeds`` seeds and ``steps`` steps."""
    ms = terms["single"] if seeds == 1 else terms["batch"] + terms["seed"] * seeds
    return steps * ms / 1000.0


def main() -> int:
    """Command line (the module docstring)."""
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    rows = []
    for path in sys.argv[1:]:
        with open(path, encoding="utf-8") as file:
            rows += json.load(file)
    terms = fit(rows)
    for domain, t in terms.items():
        print(f"{domain}: batched {t['batch']:.3f} + {t['seed']:.3f} x S ms per step; "
              f"single seed {t['single']:.3f} ms per step")
    print("\n| domain | algorithm | S | CPU s | fitted s | measured / fitted |")
    print("| --- | --- | --- | --- | --- | --- |")
    for row in rows:
        if row["domain"] not in terms or not np.isfinite(row.get("cpu", float("nan"))):
            continue
        fitted = price(terms[row["domain"]], row["seeds"], row["steps"])
        print(f"| {row['domain']} | {row['algorithm']} | {row['seeds']} | {row['cpu']:.0f} | {fitted:.0f} | "
              f"{row['cpu'] / fitted:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
