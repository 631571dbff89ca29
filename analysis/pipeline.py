"""From stored results to every output: load, aggregate, draw, tabulate, check, report."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from analysis.claims.beside import (
    check_claims_beside,
    summary_beside,
    summary_disagreements,
    tests_markdown,
)
from analysis.claims.checks import ClaimData
from analysis.claims.paper import paper_claims
from analysis.claims.summary import (
    comparisons_markdown,
    summary_comparisons,
    summary_latex,
    summary_markdown,
    summary_table,
)
from analysis.draw.figures import ALGORITHM_COLORS, draw_all, labels_with_results, plot_figure, save_figure
from analysis.load.results import NoResultsError, Results, finished, load_results
from analysis.report.document import ReportInputs, write_report
from analysis.scores.curves import aggregate_curves, coverage
from analysis.scores.per_seed import FINAL_FRAC, final_performance
from analysis.studies.information import write_information
from analysis.studies.profiles import write_profiles
from analysis.studies.reading import write_reading_study
from analysis.studies.seed_sensitivity import seeds_text, write_seed_sensitivity
from analysis.studies.size_ladder import (
    draw_ladder,
    ladder_claims,
    ladder_claims_markdown,
    ladder_markdown,
    ladder_table,
    ladder_tests,
    ladder_tests_markdown,
)
from analysis.studies.time_split import time_split, time_split_markdown
from analysis.studies.tuning import write_tuning_changes
from tune_configs.figures import BEYOND, NO_OVERRIDES, PURE_RATIO, RETURN


@dataclass(frozen=True)
class Settings:
    """Analysis options (all documented in ``docs/analysis.md``)."""

    smooth: int = 1
    """Rolling-mean window over report steps before averaging seeds; 1 = off (default)."""
    stat: str = "mean"
    """Figure line: ``"mean"`` or ``"iqm"`` (band: its 95% bootstrap CI)."""
    last_frac: float = FINAL_FRAC
    """Final evaluation window: the last ``last_frac`` of each seed's steps."""
    alpha: float = 0.05
    """Significance level of the one-sided Welch t-tests."""
    n_resamples: int = 2000
    """Bootstrap resamples per CI."""
    seed: int = 0
    """Seed of the bootstrap generator (fixed: outputs are reproducible)."""
    formats: tuple[str, ...] = ("png", "pdf")
    """Figure file formats."""
    dpi: int = 120
    labels: tuple[str, ...] | None = None
    """Figures to draw (and whose claims to check); ``None``: those the results hold
    (:func:`analysis.draw.figures.labels_with_results`)."""
    y_range: str = "domain"
    """Return axes: ``"domain"`` (the domain's return range) or ``"data"`` (autoscaled)."""
    overrides: str = NO_OVERRIDES
    """The grid overrides (:func:`tune_configs.overrides.overrides_label`) whose trials the
    figures, claims, summary and reading study are of; ``""``: the trials run without
    ``--set`` / ``--size``. The size ladder always uses every trial."""
    preset: str | None = None
    """The preset (:mod:`tune_configs.presets`) whose horizons the figures, claims, summary
    and reading study are of: only trials planned for that preset's ``steps`` in their
    domain. ``None``: every horizon, refused if one condition holds trials of two horizons
    (their curves and final windows cannot be pooled). The size ladder always uses every
    trial (the horizon is part of a rung)."""
    tuned: dict | None = None
    """``{(algorithm, domain, noise): overrides label}`` of tuned configurations
    (:func:`analysis.studies.search.tuned_labels`, ``--tuned``): the figures, claims and summary
    are then of those conditions' trials at those labels only (instead of ``overrides``)."""
    compare_seeds: tuple[int, ...] | None = None
    """Seeds whose verdicts are set against every stored seed's (``--compare-seeds 0-9``:
    ``seed_sensitivity.md`` / ``.csv``, :mod:`analysis.studies.seed_sensitivity`); ``None``: not
    written."""


SMOKE_NOTE = ("Smoke preset (1 seed, a few hundred steps): a check that everything runs; "
              "smoke runs are not results.")
"""Written across every figure drawn from a smoke-preset experiment."""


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


def run_analysis(paths: Sequence[str], out_dir: str | Path,
                 settings: Settings | None = None) -> dict[str, object]:
    """Write figures, summary (``summary.md``, ``summary.tex``), tables (CSV) and
    ``report.md`` into ``out_dir``. Returns the written paths and the loader's warnings.
    Raises :class:`analysis.load.results.NoResultsError` when nothing can be read."""
    settings = settings or Settings()
    out_dir = Path(out_dir)
    results = load_results(list(paths))  # NoResultsError before anything is created
    present = sorted(set(results.wide["overrides"]))
    if settings.tuned is not None:
        from analysis.studies.search import tuned_view

        chosen = tuned_view(results.wide, settings.tuned)
        if chosen.empty:
            raise NoResultsError("--tuned: no trial was run at a tuned configuration (rerun "
                                 "each search's best with the command it printed)")
        wide = horizon_view(chosen, results.trials, settings.preset)
    elif settings.overrides not in present:
        raise NoResultsError(f"--overrides {settings.overrides!r}: no trials were run with these "
                             f"overrides; present: {', '.join(repr(o) for o in present)}")
    else:
        wide = horizon_view(overrides_view(results.wide, settings.overrides), results.trials,
                            settings.preset)
    out_dir.mkdir(parents=True, exist_ok=True)
    curves = aggregate_curves(wide, (RETURN, PURE_RATIO), smooth=settings.smooth,
                              n_resamples=settings.n_resamples, seed=settings.seed)
    labels = (list(settings.labels) if settings.labels is not None
              else labels_with_results(curves))
    smoke = smoke_experiments(results.trials)
    finals = final_performance(wide, RETURN, settings.last_frac)
    comparisons = summary_comparisons(finals, settings.alpha)
    table = summary_table(comparisons)
    (out_dir / "summary.md").write_text(summary_markdown(table), encoding="utf-8")
    (out_dir / "summary.tex").write_text(summary_latex(table), encoding="utf-8")
    checked = [c for c in paper_claims() if c.source in labels]
    claims, claim_tests = check_claims_beside(checked, ClaimData(wide, settings.last_frac,
                                                                 settings.alpha),
                                              settings.n_resamples, settings.seed)
    profiles = (write_profiles(finals, out_dir, settings.formats, settings.dpi,
                               settings.n_resamples, settings.seed, SMOKE_NOTE if smoke else None)
                if "fig:all_plot" in labels else [])
    tuning = [] if settings.tuned is None else write_tuning_changes(
        _defaults_view(results, settings.preset), wide, list(settings.tuned), checked, out_dir,
        settings.last_frac, settings.alpha)
    sensitivity, sensitivity_table = ([], None) if settings.compare_seeds is None else (
        write_seed_sensitivity(wide, checked, settings.compare_seeds, out_dir,
                               settings.last_frac, settings.alpha))
    figures = draw_all(curves, out_dir, settings.stat, settings.formats, labels=labels,
                       dpi=settings.dpi, y_range=settings.y_range,
                       note=SMOKE_NOTE if smoke else None)
    study = write_reading_study(complete_trials(results, wide), out_dir, settings.last_frac,
                                settings.alpha, settings.n_resamples, settings.seed, ALGORITHM_COLORS)
    ladder_finals = final_performance(complete_trials(results), RETURN, settings.last_frac)
    ladder = ladder_table(results.trials, ladder_finals, settings.n_resamples, settings.seed)
    ladder.to_csv(out_dir / "size_ladder.csv", index=False)
    rung_tests = ladder_tests(results.trials, ladder_finals)
    rung_tests.to_csv(out_dir / "size_ladder_tests.csv", index=False)
    rung_claims = ladder_claims(results.trials, results.wide, settings.last_frac, settings.alpha)
    rung_claims.to_csv(out_dir / "size_ladder_claims.csv", index=False)
    (out_dir / "size_ladder.md").write_text(
        ladder_markdown(ladder)
        + "\nCANDERE-COACH against each, one-sided Welch p that it is higher / that it is lower "
        "(size_ladder_tests.csv):\n\n" + ladder_tests_markdown(rung_tests)
        + "\nThe paper's claims on these panels, decided on each rung's trials alone "
        "(evidence: size_ladder_claims.csv):\n\n" + ladder_claims_markdown(rung_claims),
        encoding="utf-8")
    ladder_files = draw_ladder(ladder, out_dir, ALGORITHM_COLORS, settings.formats, settings.dpi)
    information = write_information(complete_trials(results, wide), out_dir, settings.last_frac,
                                    settings.n_resamples, settings.seed, settings.formats,
                                    settings.dpi, SMOKE_NOTE if smoke else None)
    beyond = draw_beyond(curves, out_dir, settings, SMOKE_NOTE if smoke else None)
    found = coverage(results.trials)
    shown = results.trials[results.trials["trial_id"].isin(wide["trial_id"])]
    unfinished = int((~finished(shown)).sum())
    results.long.to_csv(out_dir / "tidy.csv.gz", index=False)
    curves.to_csv(out_dir / "curves.csv", index=False)
    finals.to_csv(out_dir / "final_returns.csv", index=False)
    summary_tests = summary_beside(comparisons, finals, settings.alpha, settings.n_resamples,
                                   settings.seed)
    summary_tests.to_csv(out_dir / "summary_tests.csv", index=False)
    claims.to_csv(out_dir / "claims.csv", index=False)
    claim_tests.to_csv(out_dir / "claim_tests.csv", index=False)
    found.to_csv(out_dir / "coverage.csv", index=False)
    report = write_report(ReportInputs(
        paths=list(paths), wide=wide, coverage=found, claims=claims,
        summary_markdown=summary_markdown(table),
        comparisons_markdown=comparisons_markdown(comparisons), figures=figures,
        warnings=results.warnings, settings=asdict(settings),
        claim_tests_markdown=tests_markdown(claim_tests), profiles=profiles,
        summary_disagreements=summary_disagreements(summary_tests),
        seed_sensitivity_markdown=(sensitivity[1].read_text(encoding="utf-8")
                                   if sensitivity else ""),
        time_split_markdown=time_split_markdown(time_split(results.wide)),
        notes=([f"{SMOKE_NOTE} ({', '.join(smoke)})"] if smoke else [])
        + ([f"{unfinished} of {len(shown)} trials have not run every planned step (Coverage): "
            f"the claims, tab:summary and figures score each on its own last "
            f"{settings.last_frac:.0%} of steps; the size ladder, reading study and teacher "
            f"information leave them out"] if unfinished else [])
        + ([f"Reading study (variants other than the defaults): {study[0].name}"] if study else [])
        + ([f"Grid overrides in the results: {', '.join(repr(o) for o in present)}; this report "
            f"is of {settings.overrides!r} (python -m analysis --overrides ...); the size ladder "
            f"(size_ladder.md) compares them all"] if present != [NO_OVERRIDES] else [])
        + ([f"Defaults against the tuned configurations, on the same seeds: {tuning[2].name}"]
           if tuning else [])
        + ([f"Seed sensitivity (verdicts on seeds {seeds_text(settings.compare_seeds)} against "
            f"all stored seeds): seed_sensitivity.md"] if sensitivity else [])
        + (["Size ladder: size_ladder.md"] if ladder_files else [])
        + ([f"Teacher information (return against teacher bits, docs/analysis.md): "
            f"{', '.join(p.name for p in information)}"] if information else [])
        + ([f"Beyond the paper (docs/beyond.md): {', '.join(p.name for p in beyond)}"] if beyond else []),
    ), out_dir)
    return {"report": report, "figures": figures, "warnings": results.warnings,
            "claims": claims, "summary": table, "smoke": smoke, "reading_study": study,
            "information": information, "beyond": beyond, "size_ladder": ladder,
            "size_ladder_tests": rung_tests, "size_ladder_claims": rung_claims,
            "overrides_present": present, "claim_tests": claim_tests, "profiles": profiles,
            "seed_sensitivity": sensitivity, "seed_sensitivity_table": sensitivity_table,
            "tuning_changes": tuning}


def _defaults_view(results: Results, preset: str | None) -> pd.DataFrame:
    """The trials without overrides at ``preset``'s horizons (:func:`horizon_view`); empty
    when there are none."""
    defaults = overrides_view(results.wide, NO_OVERRIDES)
    return defaults if defaults.empty else horizon_view(defaults, results.trials, preset)


def draw_beyond(curves: pd.DataFrame, out_dir: Path, settings: Settings,
                note: str | None = None) -> list[Path]:
    """Draw the ``beyond`` grid's panels (:data:`tune_configs.figures.BEYOND`) as
    ``beyond.<format>`` when the curves hold a learner or reference of it beyond the
    paper's; returns the written paths (none otherwise)."""
    from tune_configs.figures import BEYOND_LEARNERS, BEYOND_REFERENCES

    if curves.empty or not curves["algorithm"].isin(BEYOND_LEARNERS + BEYOND_REFERENCES).any():
        return []
    fig, _ = plot_figure(BEYOND, curves, settings.stat, y_range=settings.y_range, note=note)
    return save_figure(fig, out_dir, BEYOND.label, settings.formats, settings.dpi)


def claims_overview(claims: pd.DataFrame) -> str:
    """One line: how many claims have each status of :data:`analysis.claims.checks.STATUSES`, with
    the reason of the missing ones (``5 missing: too few seeds``); ``none`` for no claims."""
    from analysis.claims.checks import STATUSES

    if claims.empty:
        return "none"
    counts = claims["status"].value_counts().to_dict()
    parts = [f"{counts[k]} {k}" for k in STATUSES if counts.get(k)]
    missing = claims[claims["status"] == "missing"]
    if len(missing):
        evidence = missing["evidence"].astype(str)
        reasons = pd.Series("other", index=missing.index)
        reasons[evidence.str.contains("no results", regex=False)] = "no results"
        reasons[evidence.str.contains("too few seeds", regex=False)] = "too few seeds"
        reasons = reasons.value_counts().to_dict()
        parts[-1] += ": " + ", ".join(f"{reason}" if len(reasons) == 1 else f"{n} {reason}"
                                      for reason, n in reasons.items())
    return ", ".join(parts)
