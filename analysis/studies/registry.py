"""The studies beside the figures, claims and tab:summary, as a registry.

Each :class:`Study` says what it needs (``needs``, a sentence for docs/analysis.md, and
``holds``, the test on the loaded results) and how it runs: compute with its study module,
draw with its ``analysis.draw`` module, write its files. :func:`run_studies` runs those whose
needs the loaded results hold, in :data:`STUDIES` order, and returns what each wrote and adds
to the report.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from analysis.claims.checks import Claim
from analysis.draw.figures import ALGORITHM_COLORS, plot_figure, save_figure
from analysis.load.results import Results
from analysis.load.views import complete_trials, defaults_view
from analysis.scores.per_seed import final_performance
from analysis.settings import Settings
from tune_configs.figures import BEYOND, BEYOND_LEARNERS, BEYOND_REFERENCES, FIGURES, RETURN
from tune_configs.variants import DEFAULT_VARIANT


@dataclass
class Context:
    """What every study reads: the loaded results, the view the report is of (``wide``), the
    across-seed curves, the figures drawn and their claims, the per-seed finals of ``wide``."""

    results: Results
    wide: pd.DataFrame
    settings: Settings
    out_dir: Path
    curves: pd.DataFrame
    labels: Sequence[str]
    finals: pd.DataFrame
    claims: Sequence[Claim]
    note: str | None = None
    """Written across every figure (smoke runs); ``None`` for none."""

    @functools.cached_property
    def complete(self) -> pd.DataFrame:
        """The rows of ``wide`` whose trial ran every planned step."""
        return complete_trials(self.results, self.wide)

    @functools.cached_property
    def every_final(self) -> pd.DataFrame:
        """Per-seed final returns of every complete trial, whatever its overrides or horizon
        (the size ladder compares them)."""
        return final_performance(complete_trials(self.results), RETURN, self.settings.last_frac)


@dataclass
class StudyOutput:
    """What one study wrote and adds to the pipeline's answer and the report."""

    files: list[Path] = field(default_factory=list)
    note: str = ""
    """A line under the report's inputs naming the study's files ("" for none)."""
    values: dict[str, object] = field(default_factory=dict)
    """Entries of :func:`analysis.pipeline.run_analysis`'s answer (tables, paths)."""
    report: dict[str, object] = field(default_factory=dict)
    """Fields of :class:`analysis.report.document.ReportInputs` the study fills."""


@dataclass(frozen=True)
class Study:
    """One study: its name, what it needs (a sentence), the test that the loaded results hold
    it, and the function that runs it."""

    name: str
    needs: str
    holds: Callable[[Context], bool]
    run: Callable[[Context], StudyOutput]


def _save(fig, ctx: Context, stem: str, formats: Sequence[str] | None = None,
          dpi: int | None = None) -> list[Path]:
    return save_figure(fig, ctx.out_dir, stem, ctx.settings.formats if formats is None else formats,
                       ctx.settings.dpi if dpi is None else dpi)


# --- the studies -----------------------------------------------------------------------------


def _reading_holds(ctx: Context) -> bool:
    from analysis.studies.reading import variants_present

    return not set(variants_present(ctx.complete)) <= {DEFAULT_VARIANT}


def write_reading_study(wide: pd.DataFrame, out_dir: str | Path, last_frac: float = 0.1,
                        alpha: float = 0.05, n_resamples: int = 2000, seed: int = 0,
                        colors: dict[str, str] | None = None) -> list[Path]:
    """Write ``reading_study.md``, ``reading_study_scores.csv``, ``reading_study_claims.csv``,
    ``reading_study.png`` and ``reading_study_effects.csv`` into ``out_dir`` when ``wide`` (the
    complete trials) holds a variant other than the defaults; returns the written paths in
    that order (none otherwise)."""
    from analysis.draw.reading import plot_reading_study
    from analysis.studies.reading import (
        reading_study_markdown,
        variant_claims,
        variant_effects,
        variant_scores,
        variants_present,
    )

    if set(variants_present(wide)) <= {DEFAULT_VARIANT}:
        return []
    out_dir = Path(out_dir)
    scores = variant_scores(wide, last_frac, n_resamples, seed)
    claims = variant_claims(wide, last_frac, alpha)
    effects = variant_effects(wide, last_frac)
    paths = [out_dir / "reading_study.md", out_dir / "reading_study_scores.csv",
             out_dir / "reading_study_claims.csv", out_dir / "reading_study.png",
             out_dir / "reading_study_effects.csv"]
    paths[0].write_text(reading_study_markdown(scores, claims, effects), encoding="utf-8")
    scores.to_csv(paths[1], index=False)
    claims.to_csv(paths[2], index=False)
    effects.to_csv(paths[4], index=False)
    fig, _ = plot_reading_study(scores, colors)
    fig.savefig(paths[3], dpi=120)
    return paths


def _reading(ctx: Context) -> StudyOutput:
    s = ctx.settings
    paths = write_reading_study(ctx.complete, ctx.out_dir, s.last_frac, s.alpha, s.n_resamples,
                                s.seed, ALGORITHM_COLORS)
    return StudyOutput(paths, f"Reading study (variants other than the defaults): {paths[0].name}"
                       if paths else "", {"reading_study": paths})


def _tuning(ctx: Context) -> StudyOutput:
    from analysis.studies.tuning import write_tuning_changes

    s = ctx.settings
    paths = write_tuning_changes(defaults_view(ctx.results, s.preset), ctx.wide, list(s.tuned or {}),
                                 ctx.claims, ctx.out_dir, s.last_frac, s.alpha)
    return StudyOutput(paths, f"Defaults against the tuned configurations, on the same seeds: "
                       f"{paths[2].name}" if paths else "", {"tuning_changes": paths})


def _seed_sensitivity(ctx: Context) -> StudyOutput:
    from analysis.studies.seed_sensitivity import seeds_text, write_seed_sensitivity

    s = ctx.settings
    seeds = s.compare_seeds or ()
    paths, table = write_seed_sensitivity(ctx.wide, ctx.claims, seeds, ctx.out_dir,
                                          s.last_frac, s.alpha)
    return StudyOutput(paths, f"Seed sensitivity (verdicts on seeds {seeds_text(seeds)} against "
                       f"all stored seeds): seed_sensitivity.md",
                       {"seed_sensitivity": paths, "seed_sensitivity_table": table},
                       {"seed_sensitivity_markdown": paths[1].read_text(encoding="utf-8")})


def _profiles(ctx: Context) -> StudyOutput:
    from analysis.draw.profiles import plot_profiles
    from analysis.studies.profiles import LABEL, PROFILE_STEM, profile_table

    table = profile_table(ctx.finals, ctx.settings.n_resamples, ctx.settings.seed)
    paths: list[Path] = []
    if not table.empty:
        paths = [ctx.out_dir / "performance_profiles.csv"]
        table.to_csv(paths[0], index=False)
        fig, _ = plot_profiles(table, FIGURES[LABEL], ctx.note)
        paths += _save(fig, ctx, PROFILE_STEM)
    return StudyOutput(paths, "", {"profiles": paths}, {"profiles": paths})


def _ladder_holds(ctx: Context) -> bool:
    from analysis.studies.size_ladder import ladder_rows

    return not ladder_rows(ctx.results.trials, ctx.every_final).empty


def _size_ladder(ctx: Context) -> StudyOutput:
    from analysis.draw.size_ladder import plot_ladder
    from analysis.studies.size_ladder import (
        LADDER_NOISES,
        ladder_claims,
        ladder_claims_markdown,
        ladder_markdown,
        ladder_table,
        ladder_tests,
        ladder_tests_markdown,
    )
    from tune_configs.figures import MAIN_COMPARISON

    s, out = ctx.settings, ctx.out_dir
    trials = ctx.results.trials
    ladder = ladder_table(trials, ctx.every_final, s.n_resamples, s.seed)
    tests = ladder_tests(trials, ctx.every_final)
    claims = ladder_claims(trials, ctx.results.wide, s.last_frac, s.alpha)
    paths = [out / "size_ladder.csv", out / "size_ladder_tests.csv", out / "size_ladder_claims.csv",
             out / "size_ladder.md"]
    ladder.to_csv(paths[0], index=False)
    tests.to_csv(paths[1], index=False)
    claims.to_csv(paths[2], index=False)
    paths[3].write_text(
        ladder_markdown(ladder)
        + "\nCANDERE-COACH against each, one-sided Welch p that it is higher / that it is lower "
        "(size_ladder_tests.csv):\n\n" + ladder_tests_markdown(tests)
        + "\nThe paper's claims on these panels, decided on each rung's trials alone "
        "(evidence: size_ladder_claims.csv):\n\n" + ladder_claims_markdown(claims),
        encoding="utf-8")
    figures: list[Path] = []
    if not ladder.empty:
        fig, _ = plot_ladder(ladder, LADDER_NOISES, MAIN_COMPARISON, ALGORITHM_COLORS)
        figures = _save(fig, ctx, "size_ladder")
    return StudyOutput(paths + figures, "Size ladder: size_ladder.md" if figures else "",
                       {"size_ladder": ladder, "size_ladder_tests": tests,
                        "size_ladder_claims": claims})


def _information(ctx: Context) -> StudyOutput:
    from analysis.draw.information import plot_information
    from analysis.studies.information import information_table

    s = ctx.settings
    table = information_table(ctx.complete, s.last_frac, s.n_resamples, s.seed)
    paths: list[Path] = []
    if not table.empty:
        paths = [ctx.out_dir / "teacher_information.csv"]
        table.to_csv(paths[0], index=False)
        fig, _ = plot_information(table, ctx.note)
        paths += _save(fig, ctx, "teacher_information")
    note = (f"Teacher information (return against teacher bits, docs/analysis.md): "
            f"{', '.join(p.name for p in paths)}" if paths else "")
    return StudyOutput(paths, note, {"information": paths})


def _beyond_holds(ctx: Context) -> bool:
    return (not ctx.curves.empty
            and bool(ctx.curves["algorithm"].isin(BEYOND_LEARNERS + BEYOND_REFERENCES).any()))


def _beyond(ctx: Context) -> StudyOutput:
    fig, _ = plot_figure(BEYOND, ctx.curves, ctx.settings.stat, y_range=ctx.settings.y_range,
                         note=ctx.note)
    paths = _save(fig, ctx, BEYOND.label)
    return StudyOutput(paths, f"Beyond the paper (docs/beyond.md): "
                       f"{', '.join(p.name for p in paths)}", {"beyond": paths})


def _time_split(ctx: Context) -> StudyOutput:
    from analysis.studies.time_split import time_split, time_split_markdown

    return StudyOutput(report={"time_split_markdown": time_split_markdown(
        time_split(ctx.results.wide))})


STUDIES: tuple[Study, ...] = (
    Study("reading", "complete trials of a reading variant other than the defaults",
          _reading_holds, _reading),
    Study("tuning", "--tuned: the reruns of each search's best", lambda c: c.settings.tuned is not None,
          _tuning),
    Study("seed_sensitivity", "--compare-seeds", lambda c: c.settings.compare_seeds is not None,
          _seed_sensitivity),
    Study("profiles", "fig:all_plot among the figures drawn", lambda c: "fig:all_plot" in c.labels,
          _profiles),
    Study("size_ladder", "complete fig:all_plot CartPole trials at 30 % or 40 % noise, any size",
          _ladder_holds, _size_ladder),
    Study("information", "complete trials", lambda c: not c.complete.empty, _information),
    Study("beyond", "curves of a learner or reference beyond the paper", _beyond_holds, _beyond),
    Study("time_split", "any trial", lambda c: True, _time_split),
)
"""Every study, in the order they run and their notes appear in the report."""


def run_studies(ctx: Context, studies: Sequence[Study] = STUDIES) -> dict[str, StudyOutput]:
    """Run each of ``studies`` whose needs ``ctx`` holds; returns ``{name: output}`` of those
    that ran, in order."""
    return {study.name: study.run(ctx) for study in studies if study.holds(ctx)}


def write_search_report(folder: str | Path, out: str | Path) -> pd.DataFrame:
    """Write ``search_trials.csv``, ``search_best.csv`` and ``search_knobs.png`` of the
    stored search in ``folder`` into ``out``; returns the table (one row per trial).
    ``ValueError`` when ``folder`` holds no searched trial."""
    from analysis.draw.search import plot_knobs
    from analysis.studies.search import KNOB_PREFIX, best_by_algorithm, search_table

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = search_table(folder)
    if table.empty:
        raise ValueError(f"{folder} holds no searched trial (no params.json with a 'search' key)")
    table.to_csv(out / "search_trials.csv", index=False)
    best = best_by_algorithm(table)
    pd.DataFrame([row for row in best.values()]).to_csv(out / "search_best.csv", index=False)
    fig, _ = plot_knobs(table, KNOB_PREFIX, title=f"{Path(folder).name}: each trial's mean final "
                        "return over its tuning seeds (grey: unfinished)")
    fig.savefig(out / "search_knobs.png", dpi=110)
    return table
