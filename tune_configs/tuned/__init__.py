"""Tuned settings as data: each algorithm's pick per domain and noise rate, with provenance.

One JSON file per domain in this folder (``cartpole.json``), as RL Zoo keeps
``hyperparams/<algo>.yml``::

    {"domain": "cartpole",
     "picks": {"0.4": {"candere_coach": {
         "preset": "local",
         "condition": {"budget": 1000, "pretrain_size": 30, "pretrain_noise": 0.0, "variant": "default"},
         "settings": {"actor_lr": 5.5e-05, ...},
         "provenance": {"chosen_by": "search" | "race", "search": FOLDER, "archive": PATH,
                        "search_trial": ID, "commit": SHA, "tuning_seeds": "300-309",
                        "tuning_score": 646.0, "race": FOLDER | null, "race_seeds": "300-329" | null,
                        "race_commit": SHA, "raced_score": float | null, "raced_area": float,
                        "fresh_seeds": "400-429", "fresh_commit": SHA,
                        "fresh_archive": PATH,
                        "fresh_score": {"mean", "iqm", "solved", "seeds", "area"}}}}}}

``settings`` are :class:`candere.config.RunConfig` fields (the values a ``--set`` rerun of the
pick gives); ``condition`` holds the other condition keys of the condition that was tuned, so a
pick applies to that condition only (not, say, to Deep COACH at an unlimited budget).
Scores are returns (CartPole: at most 1000): ``tuning_score`` the search's objective (mean
final return over the tuning seeds), ``raced_score`` the race's mean final return over its
seeds (``python -m candere.tune race``; ``null`` where the pick was not raced; the race's
``--store-picks`` writes its picks here, with ``raced_area`` the race area),
``fresh_score`` the pick rerun on fresh seeds: mean, interquartile mean and solved count of
the final returns, and ``area`` the mean over seeds of each seed's evaluation return averaged
over every report.

:func:`load_picks` reads every file; :func:`pick_for` gives one pick;
:func:`apply_picks` puts the picks on a grid's trial configs (``python -m candere.tune GRID
--tuned``). Pure Python: ``analysis`` can read the same store.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from tune_configs.overrides import OVERRIDES, REFUSED_KEYS, overrides_label

STORE = Path(__file__).resolve().parent
"""The folder of the per-domain pick files."""
MATCHED_KEYS = ("budget", "pretrain_size", "pretrain_noise", "variant")
"""Condition keys beside domain, noise and algorithm that a trial must share with a pick's
``condition`` for the pick to apply to it."""


class PickError(ValueError):
    """A pick file that cannot be read; the message names the file and the entry."""


@dataclass(frozen=True)
class Pick:
    """One algorithm's tuned settings at one domain and noise rate."""

    domain: str
    noise: float
    algorithm: str
    settings: dict
    """``{RunConfig field: value}``: what the pick changes against the condition's defaults."""
    condition: dict
    """The values of :data:`MATCHED_KEYS` of the condition that was tuned."""
    preset: str
    """The preset the pick was tuned at."""
    provenance: dict

    @property
    def label(self) -> str:
        """The pick's ``overrides`` label, as a ``--set`` rerun of its settings carries it."""
        return overrides_label(self.settings)

    def matches(self, config: dict) -> bool:
        """Whether the trial ``config`` is this pick's condition (noise compared to 1e-9)."""
        return (config.get("domain") == self.domain and config.get("algorithm") == self.algorithm
                and abs(float(config.get("noise", -1.0)) - self.noise) < 1e-9
                and all(config.get(key) == value for key, value in self.condition.items()))


def _key(domain: str, noise: float, algorithm: str) -> tuple[str, float, str]:
    return str(domain), round(float(noise), 9), str(algorithm)


def load_picks(folder: str | Path = STORE) -> dict[tuple[str, float, str], Pick]:
    """Every pick of the ``*.json`` files in ``folder``, keyed ``(domain, noise, algorithm)``,
    in file, noise and algorithm order; :class:`PickError` for a file that is not a pick file
    (its ``domain`` not its name, an entry without ``settings``, a condition key or ``seed``
    among the settings)."""
    picks: dict[tuple[str, float, str], Pick] = {}
    for path in sorted(Path(folder).glob("*.json")):
        try:
            document = json.loads(path.read_text())
            domain = document["domain"]
            entries = document["picks"]
        except (ValueError, KeyError, TypeError) as error:
            raise PickError(f"{path}: not a pick file ({error})") from None
        if domain != path.stem:
            raise PickError(f"{path}: holds domain {domain!r}; a pick file is named after its domain")
        for noise_text, algorithms in entries.items():
            for algorithm, entry in algorithms.items():
                where = f"{path.name}: {noise_text} {algorithm}"
                try:
                    settings = dict(entry["settings"])
                    pick = Pick(domain=domain, noise=float(noise_text), algorithm=algorithm,
                                settings=settings, condition=dict(entry.get("condition", {})),
                                preset=str(entry.get("preset", "local")),
                                provenance=dict(entry.get("provenance", {})))
                except (ValueError, KeyError, TypeError) as error:
                    raise PickError(f"{where}: {error!r}") from None
                refused = sorted(set(settings) & {*REFUSED_KEYS, OVERRIDES})
                if refused:
                    raise PickError(f"{where}: {refused[0]} is a condition key or the seed, not a setting")
                unknown = sorted(set(pick.condition) - set(MATCHED_KEYS))
                if unknown:
                    raise PickError(f"{where}: condition key {unknown[0]!r}; allowed: "
                                    f"{', '.join(MATCHED_KEYS)}")
                key = _key(domain, pick.noise, algorithm)
                if key in picks:
                    raise PickError(f"{where}: named twice")
                picks[key] = pick
    return picks


def pick_for(domain: str, noise: float, algorithm: str,
             picks: dict[tuple[str, float, str], Pick] | None = None) -> Pick | None:
    """The stored pick of ``algorithm`` at ``domain`` and ``noise`` (``picks``: default
    :func:`load_picks`), ``None`` if there is none."""
    picks = load_picks() if picks is None else picks
    return picks.get(_key(domain, noise, algorithm))


def apply_picks(trials: list[dict], picks: dict[tuple[str, float, str], Pick] | None = None,
                ) -> tuple[list[dict], list[dict], list[Pick]]:
    """``(tuned, missing, used)``: the trials whose condition has a pick, each with the pick's
    settings on top and its ``overrides`` label (as a ``--set`` rerun of the pick); the
    conditions (domain, algorithm, noise and :data:`MATCHED_KEYS`) of the other trials, each
    once, in trial order; and the picks applied, each once."""
    picks = load_picks() if picks is None else picks
    tuned, missing, used = [], [], []
    for config in trials:
        pick = pick_for(config.get("domain"), config.get("noise", -1.0), config.get("algorithm"), picks)
        if pick is not None and pick.matches(config):
            plain = {k: list(v) if isinstance(v, tuple) else v for k, v in pick.settings.items()}
            tuned.append({**config, **plain, OVERRIDES: pick.label})
            if pick not in used:
                used.append(pick)
            continue
        condition = {key: config.get(key) for key in ("domain", "algorithm", "noise", *MATCHED_KEYS)}
        if condition not in missing:
            missing.append(condition)
    return tuned, missing, used


def picks_digest(picks: list[Pick]) -> str:
    """8 hex digits naming a set of applied picks (their conditions and labels): the suffix
    of a ``--tuned`` experiment, so that a changed pick never resumes an experiment run at
    the old one."""
    import hashlib

    text = "\n".join(sorted(f"{p.domain} {p.noise:g} {p.algorithm} {p.label}" for p in picks))
    return hashlib.sha1(text.encode()).hexdigest()[:8]


__all__ = ["MATCHED_KEYS", "STORE", "Pick", "PickError", "apply_picks", "load_picks", "pick_for",
           "picks_digest"]
