"""A Tune searcher that tunes several algorithms at equal budget, one Optuna search each.

:class:`EqualBudgetSearcher` holds one :class:`ray.tune.search.optuna.OptunaSearch` per
algorithm, each over that algorithm's own space (:mod:`tune_configs.search_spaces`), and
hands out trials in turn: the algorithm with the fewest trials handed out next (ties in the
given order), until each has had ``per_algorithm``. So a search stopped at any point has run
as many trials of every algorithm, give or take one, and a finished one exactly as many.
Each trial's config is the algorithm's base trial (the panel's condition, the preset's
horizon, the tuning seeds as one batched trial) with the sampled knobs' settings on top, the
sampled point under :data:`SEARCH_KEY` and the settings' label under ``overrides`` (so a
searched trial is never pooled with a grid's in the analysis).

Its state (every sub-search's Optuna study, which trial belongs to which algorithm, how many
each has had) is pickled with Tune's experiment state, so ``Tuner.restore`` resumes the search
where it stood: no trial repeated, none skipped.
"""

from __future__ import annotations

import copy
import pickle

from ray.tune.search import Searcher

from tune_configs.overrides import OVERRIDES, overrides_label
from tune_configs.search_spaces import Knob, knob_settings

SEARCH_KEY = "search"
"""Trial config key (an orchestration key): the sampled point ``{knob: value}``."""


def tune_domain(knob: Knob):
    """The Tune search domain of ``knob`` (``tune.loguniform``, ``tune.uniform``, ``tune.choice``)."""
    from ray import tune

    if knob.kind == "log":
        return tune.loguniform(knob.low, knob.high)
    if knob.kind == "uniform":
        return tune.uniform(knob.low, knob.high)
    return tune.choice(list(knob.choices))


def optuna_search(space: tuple[Knob, ...], metric: str, mode: str, seed: int,
                  first: list[dict] | None = None):
    """An :class:`OptunaSearch` (TPE sampler seeded with ``seed``) over ``space`` that
    evaluates the points ``first`` (``{knob: value}`` each) before it samples any."""
    import optuna
    from ray.tune.search.optuna import OptunaSearch

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return OptunaSearch(space={knob.name: tune_domain(knob) for knob in space}, metric=metric,
                        mode=mode, points_to_evaluate=list(first or []) or None,
                        sampler=optuna.samplers.TPESampler(seed=seed))


class EqualBudgetSearcher(Searcher):
    """Suggest trials of each algorithm in turn, ``per_algorithm`` each, each from its own search.

    Args:
        bases: ``{algorithm: base trial config}`` (complete Tune configs of one condition).
        spaces: ``{algorithm: its knobs}``.
        per_algorithm: trials each algorithm gets.
        metric, mode: the objective (a ``trial/*`` key) and ``"max"`` or ``"min"``.
        seed: seeds every sub-search's sampler (algorithm ``i`` gets ``seed + i``).
        first: ``{algorithm: [points]}`` each sub-search evaluates before it samples (``python
            -m candere.tune search --start-at-defaults``: the algorithm's own configuration);
            they count against ``per_algorithm``.
    """

    def __init__(self, bases: dict[str, dict], spaces: dict[str, tuple[Knob, ...]],
                 per_algorithm: int, metric: str, mode: str = "max", seed: int = 0,
                 first: dict[str, list[dict]] | None = None):
        super().__init__(metric=metric, mode=mode)
        if set(bases) != set(spaces):
            raise ValueError(f"bases and spaces name other algorithms: {sorted(bases)} vs {sorted(spaces)}")
        self.algorithms = list(bases)
        self.bases = copy.deepcopy(bases)
        self.spaces = dict(spaces)
        self.per_algorithm = int(per_algorithm)
        first = first or {}
        self.searches = {algorithm: optuna_search(spaces[algorithm], metric, mode, seed + index,
                                                  first.get(algorithm))
                         for index, algorithm in enumerate(self.algorithms)}
        self.handed_out = {algorithm: 0 for algorithm in self.algorithms}
        self.owner: dict[str, str] = {}
        """``{trial_id: algorithm}`` of every trial handed out."""

    def set_search_properties(self, metric: str | None, mode: str | None, config: dict,
                              **spec) -> bool:
        """The objective is fixed at construction; Tune's ``param_space`` is not used."""
        return True

    def _next_algorithm(self) -> str | None:
        open_ = [a for a in self.algorithms if self.handed_out[a] < self.per_algorithm]
        return min(open_, key=lambda a: (self.handed_out[a], self.algorithms.index(a))) if open_ else None

    def suggest(self, trial_id: str) -> dict | str | None:
        """The next trial's full config, or :data:`Searcher.FINISHED` once every algorithm has
        had its trials."""
        algorithm = self._next_algorithm()
        if algorithm is None:
            return Searcher.FINISHED
        sampled = self.searches[algorithm].suggest(trial_id)
        if sampled is None:
            return None
        base = self.bases[algorithm]
        settings = knob_settings(self.spaces[algorithm], sampled, base)
        config = {**copy.deepcopy(base), **settings, SEARCH_KEY: dict(sampled),
                  OVERRIDES: overrides_label(settings)}
        self.handed_out[algorithm] += 1
        self.owner[trial_id] = algorithm
        return config

    def on_trial_result(self, trial_id: str, result: dict) -> None:
        """Pass an intermediate result to the trial's own search."""
        if trial_id in self.owner:
            self.searches[self.owner[trial_id]].on_trial_result(trial_id, result)

    def on_trial_complete(self, trial_id: str, result: dict | None = None,
                          error: bool = False) -> None:
        """Tell the trial's own search how it ended."""
        if trial_id in self.owner:
            self.searches[self.owner[trial_id]].on_trial_complete(trial_id, result, error)

    def get_state(self) -> dict:
        """Everything a resumed search needs (the sub-searches' Optuna studies included)."""
        return {"algorithms": self.algorithms, "bases": self.bases, "spaces": self.spaces,
                "per_algorithm": self.per_algorithm, "handed_out": self.handed_out,
                "owner": self.owner,
                "searches": {a: search.__dict__.copy() for a, search in self.searches.items()}}

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned."""
        self.algorithms = state["algorithms"]
        self.bases = state["bases"]
        self.spaces = state["spaces"]
        self.per_algorithm = state["per_algorithm"]
        self.handed_out = state["handed_out"]
        self.owner = state["owner"]
        for algorithm, saved in state["searches"].items():
            self.searches[algorithm].__dict__.update(saved)

    def save(self, checkpoint_path: str) -> None:
        """Pickle the state to ``checkpoint_path`` (Tune calls this with the experiment state)."""
        with open(checkpoint_path, "wb") as handle:
            pickle.dump(self.get_state(), handle)

    def restore(self, checkpoint_path: str) -> None:
        """Load a state written by :meth:`save`."""
        with open(checkpoint_path, "rb") as handle:
            self.set_state(pickle.load(handle))
