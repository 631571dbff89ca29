"""Views of the loaded results: which trials a report is of (complete trials, an overrides
label, a preset's horizons, the defaults) and which experiments are smoke runs."""

from __future__ import annotations

import re

import pandas as pd

from analysis.load.results import NoResultsError, Results, finished
from tune_configs.figures import NO_OVERRIDES


def smoke_experiments(trials: pd.DataFrame) -> list[str]:
    """Names of the used experiments run at the ``smoke`` preset (``<grid>-smoke[-...]``, the
    folder name ``candere.tune`` gives them)."""
    if trials.empty or "experiment" not in trials:
        return []
    used = trials[trials["status"] == "used"]["experiment"].dropna().astype(str).unique()
    return sorted(name for name in used if re.search(r"-smoke(?:-|$)", name))


def complete_trials(results: Results, wide: pd.DataFrame | None = None) -> pd.DataFrame:
    """The rows of ``wide`` (default ``results.wide``) whose trial ran every planned step
    (``last_step`` reached the config's ``steps``): a grid still running must not count
    half-run seeds."""
    done = results.trials[finished(results.trials)]
    wide = results.wide if wide is None else wide
    return wide[wide["trial_id"].isin(done["trial_id"])]


def overrides_view(wide: pd.DataFrame, overrides: str) -> pd.DataFrame:
    """The rows of ``wide`` run with ``overrides``, relabelled as run without, so that the
    figures' conditions (which say no overrides) select them."""
    return wide[wide["overrides"] == overrides].assign(overrides=NO_OVERRIDES)


def horizon_view(wide: pd.DataFrame, trials: pd.DataFrame, preset: str | None) -> pd.DataFrame:
    """The rows of ``wide`` at ``preset``'s horizons (each trial's planned ``steps`` equal to
    the preset's for its domain); ``preset=None``: every row, after checking that no
    condition holds trials planned for two horizons. Decided per trial (``trials``, one row
    each), then applied to ``wide`` by ``trial_id``. Raises :class:`NoResultsError` naming
    the horizons found when the preset selects nothing or the horizons mix."""
    from tune_configs.figures import CONDITION_KEYS
    from tune_configs.presets import get_preset, presets

    if wide.empty:
        return wide
    shown = trials[(trials["status"] == "used") & trials["trial_id"].isin(wide["trial_id"])]
    shown = shown.assign(target_steps=pd.to_numeric(shown["target_steps"], errors="coerce"))
    if preset is not None:
        chosen = get_preset(preset)
        wanted = shown["domain"].map({domain: chosen.run_settings(domain).get("steps")
                                      for domain in shown["domain"].unique()})
        kept = shown[shown["target_steps"] == pd.to_numeric(wanted, errors="coerce")]
        if kept.empty:
            raise NoResultsError(f"--preset {preset}: no trial at its horizons; the results' "
                                 f"horizons: {_horizons(shown)}")
        return wide[wide["trial_id"].isin(kept["trial_id"])]
    per_condition = shown.groupby(list(CONDITION_KEYS), dropna=False)["target_steps"]
    if (per_condition.nunique() > 1).any():
        raise NoResultsError(
            f"trials of one condition at several horizons ({_horizons(shown)}): their "
            f"curves and final windows cannot be pooled; choose one with --preset "
            f"({', '.join(presets())})")
    return wide


def _horizons(trials: pd.DataFrame) -> str:
    """``"cartpole 15000, 30000 steps"``: the planned horizons per domain of ``trials``."""
    by_domain = trials.groupby("domain")["target_steps"].unique()
    return "; ".join(f"{domain} {', '.join(str(int(s)) for s in sorted(v) if s == s)} steps"
                     for domain, v in by_domain.items())


def defaults_view(results: Results, preset: str | None) -> pd.DataFrame:
    """The trials without overrides at ``preset``'s horizons (:func:`horizon_view`); empty
    when there are none."""
    defaults = overrides_view(results.wide, NO_OVERRIDES)
    return defaults if defaults.empty else horizon_view(defaults, results.trials, preset)
