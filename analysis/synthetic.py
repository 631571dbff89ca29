"""Write small fake Ray Tune result folders, for tests and for looking at the figures.

The layout mimics what Ray Tune 2.x writes (see ``docs/analysis.md``): per experiment,
``experiment_state-<date>.json``, ``basic-variant-state-<date>.json`` and one folder per
trial named ``CandereTrainable_<exp>_<index>_<index>_<key=value,...>_<date>`` holding
``params.json``, ``result.json`` (JSON lines with ``NaN`` literals) and ``progress.csv``.
Nothing here is used when analysing real results.
"""

from __future__ import annotations

import csv
import json
import math
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from candere.environments.domains import get_domain
from candere.metrics import METRICS
from tune_configs.figures import domain_defaults

_UNBOUNDED_TOP = {"lunarlander": 280.0}
"""Made-up best return of the fake curves of a domain without a maximum return."""
_BASE = {"cartpole": 10.0, "doorkey": 0.05, "lunarlander": -200.0}
"""Made-up return of the fake curves at step 0."""
SKILL = {
    "candere_coach": 0.9, "candere_coach_no_ar": 0.7, "candere_coach_no_ar_no_ot": 0.6,
    "deep_coach": 0.35, "deep_coach_preload": 0.45, "candere_tamer": 0.85,
    "candere_tamer_no_ar": 0.65, "candere_tamer_no_ar_no_ot": 0.55, "deep_tamer": 0.3,
    "deep_tamer_preload": 0.4, "frozen_mixed_coach": 0.75, "posterior_coach": 0.8,
    "coteaching_coach": 0.7, "classwise_coach": 0.65, "classifier_policy": 0.2,
    "behaviour_cloning": 0.25, "posterior_preload_coach": 0.8,
}
"""Made-up skill in (0, 1] of each algorithm of :data:`candere.algorithms.ALGORITHMS` (a test
checks every algorithm has one): better algorithms' fake curves rise faster and higher."""


def max_return(domain: str) -> float:
    """Top of the fake return curves: the domain's maximum return (CartPole 1000, DoorKey 1),
    else a made-up one (:data:`_UNBOUNDED_TOP`)."""
    top = get_domain(domain).max_return
    return float(top) if top is not None else _UNBOUNDED_TOP[domain]


def plausible_curve(condition: dict, seed: int, steps: np.ndarray) -> dict[str, np.ndarray]:
    """Made-up but figure-like metric curves for one condition and seed.

    Returns ``{metric: values}`` (each shape ``steps.shape``) for ``eval/return_mean`` and
    ``filter/pure_ratio``: better algorithms and lower noise learn faster and higher.
    """
    rng = np.random.default_rng(zlib.crc32(f"{sorted(condition.items())}{seed}".encode()))
    domain = condition["domain"]
    skill = SKILL[condition["algorithm"]] * (1.0 - 1.2 * condition["noise"])
    skill += 0.004 * condition.get("pretrain_size", 0) * (domain == "cartpole")
    if condition.get("budget") is None:
        skill += 0.3
    skill = float(np.clip(skill + rng.normal(0, 0.08), 0.02, 1.0))
    progress = 1.0 - np.exp(-4.0 * skill * steps / steps.max())
    top, base = max_return(domain), _BASE[domain]
    ret = base + (top - base) * skill * progress + rng.normal(0, 0.04 * (top - base), steps.size)
    noise = condition["noise"]
    trend = (0.15 if "no_ot" in condition["algorithm"] else -0.25) * steps / steps.max()
    pure = np.clip(1.0 - noise + 0.5 * noise - trend * noise + rng.normal(0, 0.01, steps.size),
                   0, 1)
    return {"eval/return_mean": ret, "filter/pure_ratio": pure}


def write_trial(
    experiment_dir: Path,
    index: int,
    config: dict,
    rows: Sequence[dict],
    trial_id: str | None = None,
    extra_lines: Sequence[str] = (),
    date: str = "2026-12-12_19-30-00",
) -> Path:
    """Write one trial folder; ``rows`` are the metric dicts of each report (in order).

    Each ``result.json`` line gets Tune's own keys (``training_iteration`` counted from 1,
    ``trial_id``, ``config`` ...). ``extra_lines`` are appended verbatim (e.g. a truncated
    line). Returns the trial folder.
    """
    experiment_dir = Path(experiment_dir)
    trial_id = trial_id or f"{zlib.crc32(experiment_dir.name.encode()) % 16**5:05x}_{index:05d}"
    tag = ",".join(f"{k}={config[k]}" for k in ("algorithm", "noise", "seed") if k in config)
    folder = experiment_dir / f"CandereTrainable_{trial_id}_{index}_{tag}_{date}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "params.json").write_text(json.dumps(config, indent=2))
    lines = []
    for iteration, row in enumerate(rows, start=1):
        record = {**row, "training_iteration": row.get("training_iteration", iteration),
                  "trial_id": trial_id, "timestamp": 1_800_000_000 + iteration,
                  "time_total_s": float(iteration), "done": False, "date": date,
                  "hostname": "synthetic", "config": config}
        lines.append(json.dumps(record))
    (folder / "result.json").write_text("\n".join([*lines, *extra_lines]) + "\n")
    with open(folder / "progress.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=sorted({k for r in rows for k in r}))
        writer.writeheader()
        writer.writerows(rows)
    (folder / "checkpoint_000000").mkdir(exist_ok=True)
    return folder


def write_experiment_files(experiment_dir: Path, dates: Sequence[str] = ("2026-12-12_19-30-00",)
                           ) -> None:
    """Tune's experiment-level files (contents are not read by the analysis)."""
    experiment_dir = Path(experiment_dir)
    experiment_dir.mkdir(parents=True, exist_ok=True)
    for date in dates:
        (experiment_dir / f"experiment_state-{date}.json").write_text('{"trial_data": []}')
        (experiment_dir / f"basic-variant-state-{date}.json").write_text("{}")
    (experiment_dir / "tuner.pkl").write_bytes(b"")


def write_synthetic_experiment(
    experiment_dir: Path,
    conditions: Sequence[dict],
    seeds: Sequence[int] = (0, 1, 2),
    steps: Sequence[int] = tuple(range(500, 10_001, 500)),
    curve: Callable[[dict, int, np.ndarray], dict[str, np.ndarray]] = plausible_curve,
) -> list[Path]:
    """One experiment folder with a trial per (condition, seed); returns the trial folders.

    ``curve(condition, seed, steps)`` gives ``{metric: values}``; the other metrics of
    :data:`candere.metrics.METRICS` are written as NaN (except ``env/steps``).
    """
    write_experiment_files(experiment_dir)
    folders, index = [], 0
    steps_array = np.asarray(steps, dtype=float)
    for condition in conditions:
        for seed in seeds:
            values = curve(condition, seed, steps_array)
            rows = []
            for i, step in enumerate(steps):
                row = {key: math.nan for key in METRICS}
                row["env/steps"] = int(step)
                row.update({k: float(v[i]) for k, v in values.items()})
                rows.append(row)
            config = {**domain_defaults(condition["domain"]), **condition, "seed": seed,
                      "steps": int(max(steps)), "eval_every": int(steps[0])}
            folders.append(write_trial(experiment_dir, index, config, rows))
            index += 1
    return folders
