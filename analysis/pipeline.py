"""From stored results to every output: load, choose the view, score, check the claims, draw
the figures the results hold, run the studies they hold (:mod:`analysis.studies.registry`),
write the report."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import pandas as pd

from analysis.claims.beside import check_claims_beside, summary_beside, summary_disagreements
from analysis.claims.checks import STATUSES, ClaimData
from analysis.claims.not_run import experiments_preset, not_run_commands
from analysis.claims.paper import paper_claims
from analysis.claims.summary import summary_comparisons, summary_table
from analysis.draw.figures import draw_all
from analysis.draw.labels import labels_with_results
from analysis.load.results import NoResultsError, Results, finished, load_results
from analysis.load.views import horizon_view, overrides_view, smoke_experiments
from analysis.report.claims import tests_markdown
from analysis.report.document import ReportInputs, write_report
from analysis.report.summary import comparisons_markdown, summary_latex, summary_markdown
from analysis.scores.curves import aggregate_curves, coverage
from analysis.scores.per_seed import final_performance
from analysis.settings import SMOKE_NOTE, Settings
from analysis.studies.registry import Context, run_studies
from tune_configs.figures import NO_OVERRIDES, PURE_RATIO, RETURN


def chosen_view(results: Results, settings: Settings) -> pd.DataFrame:
    """The rows of ``results.wide`` the figures, claims and summary are of: the tuned
    configurations (``settings.tuned``) or the trials of ``settings.overrides``, relabelled as
    run without overrides, at ``settings.preset``'s horizons (:func:`horizon_view`). Raises
    :class:`NoResultsError` when that selects no trial."""
    present = sorted(set(results.wide["overrides"]))
    if settings.tuned is not None:
        from analysis.studies.search import tuned_view

        chosen = tuned_view(results.wide, settings.tuned)
        if chosen.empty:
            raise NoResultsError("--tuned: no trial was run at a tuned configuration (rerun "
                                 "each search's best with the command it printed)")
        return horizon_view(chosen, results.trials, settings.preset)
    if settings.overrides not in present:
        raise NoResultsError(f"--overrides {settings.overrides!r}: no trials were run with these "
                             f"overrides; present: {', '.join(repr(o) for o in present)}")
    return horizon_view(overrides_view(results.wide, settings.overrides), results.trials,
                        settings.preset)


def run_analysis(paths: Sequence[str], out_dir: str | Path,
                 settings: Settings | None = None) -> dict[str, object]:
    """Write figures, summary (``summary.md``, ``summary.tex``), tables (CSV), the studies'
    files and ``report.md`` into ``out_dir``. Returns the written paths, the tables, the
    loader's warnings, the claims not run (``{id: command}``) and the studies that ran.
    Raises :class:`analysis.load.results.NoResultsError` when nothing can be read, before
    ``out_dir`` is created."""
    settings = settings or Settings()
    out_dir = Path(out_dir)
    results = load_results(list(paths))
    present = sorted(set(results.wide["overrides"]))
    wide = chosen_view(results, settings)
    out_dir.mkdir(parents=True, exist_ok=True)
    curves = aggregate_curves(wide, (RETURN, PURE_RATIO), smooth=settings.smooth,
                              n_resamples=settings.n_resamples, seed=settings.seed)
    labels = (list(settings.labels) if settings.labels is not None
              else labels_with_results(curves))
    smoke = smoke_experiments(results.trials)
    note = SMOKE_NOTE if smoke else None
    finals = final_performance(wide, RETURN, settings.last_frac)
    comparisons = summary_comparisons(finals, settings.alpha)
    table = summary_table(comparisons)
    (out_dir / "summary.md").write_text(summary_markdown(table), encoding="utf-8")
    (out_dir / "summary.tex").write_text(summary_latex(table), encoding="utf-8")
    checked = [c for c in paper_claims() if c.source in labels]
    data = ClaimData(wide, settings.last_frac, settings.alpha)
    claims, claim_tests = check_claims_beside(checked, data, settings.n_resamples, settings.seed)
    not_run = not_run_commands(checked, data, settings.preset or experiments_preset(results.trials))
    figures = draw_all(curves, out_dir, settings.stat, settings.formats, labels=labels,
                       dpi=settings.dpi, y_range=settings.y_range, note=note)
    ran = run_studies(Context(results, wide, settings, out_dir, curves, labels, finals, checked,
                              note))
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
    report_fields: dict[str, object] = {}
    for output in ran.values():
        report_fields.update(output.report)
    report = write_report(ReportInputs(
        paths=list(paths), wide=wide, coverage=found, claims=claims,
        summary_markdown=summary_markdown(table),
        comparisons_markdown=comparisons_markdown(comparisons), figures=figures,
        warnings=results.warnings, settings=asdict(settings),
        claim_tests_markdown=tests_markdown(claim_tests),
        summary_disagreements=summary_disagreements(summary_tests), not_run=not_run,
        notes=_notes(settings, smoke, unfinished, len(shown), present, ran), **report_fields,
    ), out_dir)
    answer: dict[str, object] = {
        "report": report, "figures": figures, "warnings": results.warnings, "claims": claims,
        "summary": table, "smoke": smoke, "overrides_present": present,
        "claim_tests": claim_tests, "not_run": not_run, "studies": list(ran)}
    for output in ran.values():
        answer.update(output.values)
    return answer


def _notes(settings: Settings, smoke: Sequence[str], unfinished: int, shown: int,
           present: Sequence[str], ran: Mapping[str, object]) -> list[str]:
    """The report's bold lines under its inputs: smoke runs, unfinished trials, the reading
    study's note, the grid overrides, then the other studies' notes in registry order."""
    notes = [f"{SMOKE_NOTE} ({', '.join(smoke)})"] if smoke else []
    if unfinished:
        notes.append(f"{unfinished} of {shown} trials have not run every planned step (Coverage): "
                     f"the claims, tab:summary and figures score each on its own last "
                     f"{settings.last_frac:.0%} of steps; the size ladder, reading study and "
                     f"teacher information leave them out")
    overrides = ([f"Grid overrides in the results: {', '.join(repr(o) for o in present)}; this "
                  f"report is of {settings.overrides!r} (python -m analysis --overrides ...); the "
                  f"size ladder (size_ladder.md) compares them all"]
                 if list(present) != [NO_OVERRIDES] else [])
    study_notes = {name: output.note for name, output in ran.items() if output.note}
    reading = [study_notes.pop("reading")] if "reading" in study_notes else []
    return notes + reading + overrides + list(study_notes.values())


def claims_overview(claims: pd.DataFrame, not_run: Mapping[str, str] | None = None) -> str:
    """One line: how many claims have each status of :data:`analysis.claims.checks.STATUSES`
    (a missing claim of ``not_run`` counted as ``not run``, its command left to the report),
    with the reason of the missing ones (``5 missing: too few seeds``); ``none`` for no
    claims."""
    if claims.empty:
        return "none"
    not_run = not_run or {}
    is_not_run = claims["id"].isin(list(not_run))
    counts = claims.loc[~is_not_run, "status"].value_counts().to_dict()
    parts = [f"{counts[k]} {k}" for k in STATUSES if counts.get(k)]
    missing = claims[(claims["status"] == "missing") & ~is_not_run]
    if len(missing):
        evidence = missing["evidence"].astype(str)
        reasons = pd.Series("other", index=missing.index)
        reasons[evidence.str.contains("no results", regex=False)] = "no results"
        reasons[evidence.str.contains("too few seeds", regex=False)] = "too few seeds"
        reasons = reasons.value_counts().to_dict()
        index = next(i for i, p in enumerate(parts) if p.endswith(" missing"))
        parts[index] += ": " + ", ".join(f"{reason}" if len(reasons) == 1 else f"{n} {reason}"
                                         for reason, n in reasons.items())
    if is_not_run.any():
        parts.append(f"{int(is_not_run.sum())} not run (report.md has the commands that run them)")
    return ", ".join(parts)
