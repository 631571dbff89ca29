"""Whether early stopping (ASHA, `--scheduler asha`) may be used for later searches: the gate.

The rule was fixed before the ASHA search ran; this module only applies it. Run a second
search of the same panel with ``python -m candere.tune search ... --scheduler asha`` at the
same ``--trials`` as the full search (the one without early stopping), race both
(``python -m candere.tune race``), rerun both races' picks on the fresh seeds 400-429, and
measure what each search cost. Later searches use ASHA only if all of these hold:

1. for each algorithm, the two picks' fresh-seed finals are not significantly different: the
   two-sided Welch t-test (:func:`analysis.scores.stats.welch_two_sided`) gives p >= 0.05;
2. for each algorithm, P(ASHA pick > full pick) >= 0.4
   (:func:`analysis.scores.bimodal.probability_of_improvement` of the ASHA pick's finals
   against the full pick's: the share of pairs of seeds the ASHA pick wins, ties a half);
3. the ASHA search cost at most 60 % of the full search, in environment steps run and in CPU
   seconds, each (:func:`search_cost`).

A condition that fails makes the verdict "search without ASHA" (whatever the others say); if
none fails but one cannot be decided (a pick without at least two fresh seeds, a race without a
pick, a search whose trials do not report ``trial/cpu_seconds``), the verdict is "undecided",
naming what is missing and, for a pick, the command that reruns it on the fresh seeds.
Otherwise it is "use ASHA".

``python -m analysis.studies.early_stopping --full SEARCH --asha SEARCH --full-race RACE
--asha-race RACE --fresh DIR [DIR ...] --out DIR`` writes ``early_stopping.md`` and
``early_stopping.csv`` into ``--out`` and prints the verdict in one line.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.report.markdown import number
from analysis.report.markdown import table as markdown_table
from analysis.scores.bimodal import probability_of_improvement
from analysis.scores.per_seed import FINAL_FRAC, final_performance
from analysis.scores.stats import iqm, welch_two_sided
from analysis.studies.search import is_search, panel_rows
from candere.trials.configs import result_rows
from tune_configs.figures import ALGORITHM_LABELS, RETURN

ALPHA = 0.05
"""Level of the two-sided Welch t-test: the picks differ when p < ALPHA."""
MIN_IMPROVEMENT = 0.4
"""The smallest P(ASHA pick > full pick) that passes."""
MAX_COST = 0.6
"""The largest ASHA / full ratio of environment steps, and of CPU seconds, that passes."""
STEPS = "env/steps"
CPU = "trial/cpu_seconds"
"""The trial worker's CPU seconds (user and system) since the trial was (re)built."""
COMMIT = "source/commit"
TABLE_JSON = "race_table.json"
"""A race's table of candidates and picks (:mod:`candere.tune.race`)."""
MARKDOWN = "early_stopping.md"
CSV = "early_stopping.csv"
USE = "use ASHA"
WITHOUT = "search without ASHA"
UNDECIDED = "undecided"
PANEL_KEYS = ("domain", "noise", "budget", "pretrain_size", "pretrain_noise", "variant", "steps")
"""The params of a search trial that name its algorithm's panel condition and horizon."""
SIDES = ("full", "asha")
SIDE_NAMES = {"full": "full", "asha": "ASHA"}
GATE_COLUMNS = ("algorithm", "domain", "noise", "trial_full", "trial_asha", "label_full", "label_asha",
                "same_pick", "n_full", "seeds_full", "mean_full", "iqm_full", "n_asha", "seeds_asha",
                "mean_asha", "iqm_asha", "p_welch", "p_asha_above", "not_different",
                "improvement_holds", "holds", "steps_full", "steps_asha", "steps_ratio", "cpu_full",
                "cpu_asha", "cpu_ratio", "cost_holds", "verdict")
"""Columns of ``early_stopping.csv``: one row per algorithm (final returns in return units;
``p_welch`` the two-sided Welch p, ``p_asha_above`` P(ASHA pick > full pick); a condition's
column is empty where it cannot be decided); the search-level columns from ``steps_full`` on
(environment steps, CPU seconds, their ASHA / full ratios, the verdict) repeat on every row."""

_TRIALS = re.compile(r"-trials(\d+)(?=-|$)")
_ASHA = re.compile(r"-trials\d+-asha(?=-|$)")
"""The ``-asha`` that ``python -m candere.tune search --scheduler asha`` puts after ``-trials<N>``
in the experiment folder's name (:func:`candere.tune.panel_search.plan_search`)."""


class GateInputError(ValueError):
    """Input the gate cannot take; the message is one line naming the value and what is allowed."""


# --- what a search cost ------------------------------------------------------------------------


def trial_cpu_seconds(rows: Sequence[dict]) -> float:
    """CPU seconds one trial's worker spent, from its result rows in file order: the sum of the
    last ``trial/cpu_seconds`` of each segment, a new segment starting wherever the value
    decreases (the counter restarts near 0 when the trial is rebuilt from a checkpoint after a
    stop). 0.0 for no rows; NaN if any row lacks the key (a commit that did not report it)."""
    values = [row.get(CPU) for row in rows]
    if any(value is None or not math.isfinite(float(value)) for value in values):
        return math.nan
    total, previous = 0.0, None
    for value in map(float, values):
        if previous is not None and value < previous:
            total += previous
        previous = value
    return total + (previous if previous is not None else 0.0)


@dataclass(frozen=True)
class SearchCost:
    """What one stored search cost (environment steps per seed of a seed-batched trial, as its
    ``env/steps`` counts them; CPU in seconds)."""

    folder: str
    trials: int
    """Trial folders of searched trials (``params.json`` with a ``search`` key)."""
    finished: int
    """Of those, the trials whose last report says they ran every planned step."""
    steps: int
    """The sum over the trials of each one's last reported ``env/steps``."""
    cpu_seconds: float
    """The sum over the trials of :func:`trial_cpu_seconds`; NaN if any trial's is NaN."""
    missing_cpu: int
    """Trials with a report without ``trial/cpu_seconds`` (their CPU is unknown)."""
    commits: tuple[str, ...] = ()
    """The commits its trials ran at (their reports' ``source/commit``), sorted."""


def _search_trials(folder: str | os.PathLike) -> list[tuple[Path, dict]]:
    """``(trial folder, params)`` of every searched trial in ``folder``, in name order (hidden
    folders such as ``.orphans/`` left out), as :func:`analysis.studies.search.search_table`
    reads them."""
    out = []
    for trial in sorted(Path(folder).iterdir()) if Path(folder).is_dir() else []:
        params_file = trial / "params.json"
        if not trial.is_dir() or trial.name.startswith(".") or not params_file.is_file():
            continue
        try:
            params = json.loads(params_file.read_text())
        except json.JSONDecodeError:
            continue
        if isinstance(params, dict) and "search" in params:
            out.append((trial, params))
    return out


def search_cost(folder: str | os.PathLike) -> SearchCost:
    """The cost of the search in ``folder``: its trials, finished trials, environment steps run
    (the sum of each trial's last reported ``env/steps``; a trial without a report counts 0),
    CPU seconds (:func:`trial_cpu_seconds` summed; NaN, with :attr:`SearchCost.missing_cpu`
    the trials that lack it, if any trial's is unknown) and the commits it ran at."""
    trials = finished = steps = missing = 0
    cpu = 0.0
    commits: set[str] = set()
    for trial, _ in _search_trials(folder):
        rows = result_rows(trial)
        commits.update(str(row[COMMIT]) for row in rows if row.get(COMMIT))
        trials += 1
        finished += bool(rows and rows[-1].get("done") is True)
        steps += int(rows[-1].get(STEPS) or 0) if rows else 0
        seconds = trial_cpu_seconds(rows)
        missing += math.isnan(seconds)
        cpu += seconds
    return SearchCost(str(folder), trials, finished, steps, cpu, missing, tuple(sorted(commits)))


def _ratio(asha: float, full: float) -> float:
    """``asha / full``; NaN where either is NaN or ``full`` is not positive."""
    if not (math.isfinite(asha) and math.isfinite(full)) or full <= 0:
        return math.nan
    return asha / full


# --- the two searches and their races ---------------------------------------------------------


def is_asha_search(folder: str | os.PathLike) -> bool:
    """Whether the search in ``folder`` ran with ``--scheduler asha``, as its name says (the
    folder name is the only record of the scheduler that can be read without Ray)."""
    return bool(_ASHA.search(Path(folder).resolve().name))


def search_trial_count(folder: str | os.PathLike) -> int | None:
    """The ``--trials`` of the search in ``folder`` from its name (``-trials<N>``); ``None`` if
    the name does not say."""
    match = _TRIALS.search(Path(folder).resolve().name)
    return int(match.group(1)) if match else None


def search_panel(folder: str | os.PathLike) -> dict[str, dict]:
    """``{algorithm: {panel key: value, "seeds": [...]}}`` of the search in ``folder``: the
    condition each algorithm was searched at (:data:`PANEL_KEYS`, read from its first trial's
    ``params.json``) and the tuning seeds its trials run."""
    from candere.trials.seed_batches import trial_seeds

    panel: dict[str, dict] = {}
    for _, params in _search_trials(folder):
        algorithm = str(params.get("algorithm"))
        if algorithm not in panel:
            panel[algorithm] = {**{key: params.get(key) for key in PANEL_KEYS},
                                "seeds": trial_seeds(params)}
    return panel


def check_same_panel(full: str | os.PathLike, asha: str | os.PathLike) -> None:
    """:class:`GateInputError` unless the two searches tune the same algorithms at the same
    panel condition, horizon and tuning seeds, at the same ``--trials`` (where both names say)."""
    panels = search_panel(full), search_panel(asha)
    if set(panels[0]) != set(panels[1]):
        raise GateInputError(f"--full {full} and --asha {asha} search different algorithms: "
                             f"{', '.join(sorted(panels[0]))} against {', '.join(sorted(panels[1]))}; "
                             "the gate compares two searches of the same algorithms")
    for algorithm, own in panels[0].items():
        for key, value in own.items():
            other = panels[1][algorithm][key]
            if value != other:
                raise GateInputError(f"--full {full} and --asha {asha} search different panels: "
                                     f"{algorithm} at {key}={value} against {key}={other}; "
                                     "the gate compares two searches of the same panel")
    counts = search_trial_count(full), search_trial_count(asha)
    if None not in counts and counts[0] != counts[1]:
        raise GateInputError(f"--full {full} and --asha {asha} ran different --trials: "
                             f"{counts[0]} against {counts[1]}; the gate compares searches of "
                             "the same trial count")


@dataclass(frozen=True)
class Pick:
    """One algorithm's pick of a race: the search trial and the settings it reruns."""

    algorithm: str
    domain: str
    noise: float
    trial_id: str
    settings: dict
    label: str
    """The settings' :func:`tune_configs.overrides.overrides_label`: the ``overrides`` of its reruns."""
    command: str | None = field(default=None, compare=False)
    """The ``python -m candere.tune`` command that reruns it on the fresh seeds 400-429."""


def read_race(folder: str | os.PathLike) -> dict:
    """The ``race_table.json`` of the race in ``folder``; :class:`GateInputError` if there is
    none or it is not a race table."""
    path = Path(folder, TABLE_JSON)
    if not path.is_file():
        raise GateInputError(f"{folder}: no {TABLE_JSON}; give a race folder that python -m "
                             "candere.tune race has finished (it writes the table at the end)")
    try:
        document = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise GateInputError(f"{path}: not valid JSON ({error.msg}); expected the race table "
                             "that python -m candere.tune race writes") from None
    if not isinstance(document, dict) or not isinstance(document.get("algorithms"), dict):
        raise GateInputError(f"{path}: no 'algorithms' table; expected the race table that "
                             "python -m candere.tune race writes")
    return document


def _rerun_command(entry: dict) -> str | None:
    """The command that reruns a race table's pick on the fresh seeds: the one the race stored
    with it (``command``), ``None`` if it stored none. (The analysis does not import
    :mod:`candere.tune`, which needs Ray.)"""
    command = entry.get("command")
    return str(command) if command else None


def race_picks(folder: str | os.PathLike) -> dict[str, Pick | None]:
    """``{algorithm: pick}`` of the race in ``folder`` (its ``race_table.json``: the candidate
    with ``pick`` true, its settings and their overrides label, as
    :func:`analysis.studies.search.search_best_labels` labels a search's best); ``None`` for an
    algorithm without a pick yet. :class:`GateInputError` as :func:`read_race`."""
    from tune_configs.overrides import overrides_label

    document = read_race(folder)
    picks: dict[str, Pick | None] = {}
    for algorithm, entry in document["algorithms"].items():
        rows = [row for row in entry.get("candidates") or [] if row.get("pick") is True]
        if not rows:
            picks[str(algorithm)] = None
            continue
        row, condition = rows[0], entry.get("condition") or {}
        settings = dict(row.get("settings") or entry.get("pick_settings") or {})
        picks[str(algorithm)] = Pick(str(algorithm), str(condition.get("domain")),
                                     float(condition.get("noise")), str(row.get("trial_id")),
                                     settings, overrides_label(settings),
                                     _rerun_command(entry))
    return picks


# --- the picks on the fresh seeds ---------------------------------------------------------------


def fresh_finals(wide: pd.DataFrame, pick: Pick, last_frac: float = FINAL_FRAC) -> pd.Series:
    """Per seed, the final return (return units) of ``pick``'s reruns in ``wide`` (the analysis's
    wide frame of complete trials: :func:`analysis.load.views.complete_trials`): the rows of
    its ``(algorithm, domain, noise)`` whose ``overrides`` is its label, scored by
    :func:`analysis.scores.per_seed.final_performance` as
    :func:`analysis.studies.tuning.tuned_vs_default` scores them; finite values only, indexed by
    seed (every seed loaded, none filtered out)."""
    if wide.empty:
        return pd.Series(dtype=float, name="final")
    overrides = wide["overrides"].astype(object).where(wide["overrides"].notna(), "")
    keep = panel_rows(wide, (pick.algorithm, pick.domain, pick.noise)) & (overrides == pick.label).to_numpy()
    finals = final_performance(wide[keep], RETURN, last_frac)
    if finals.empty:
        return pd.Series(dtype=float, name="final")
    finals = finals[np.isfinite(finals["final"].to_numpy(dtype=float))]
    return pd.Series(finals["final"].to_numpy(dtype=float), index=finals["seed"].astype(int).to_numpy(),
                     name="final").sort_index()


def _seeds_text(seeds: Sequence[int]) -> str:
    """``A-B`` for consecutive seeds, else the seeds joined by commas (as ``--seeds`` takes them)."""
    values = sorted(int(s) for s in seeds)
    if not values:
        return ""
    if values == list(range(values[0], values[-1] + 1)) and len(values) > 1:
        return f"{values[0]}-{values[-1]}"
    return ",".join(str(v) for v in values)


# --- the gate ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Gate:
    """The rule applied: one row per algorithm, the costs and the verdict."""

    rows: pd.DataFrame
    """One row per algorithm, columns :data:`GATE_COLUMNS` up to ``holds``."""
    full_cost: SearchCost
    asha_cost: SearchCost
    steps_ratio: float
    """ASHA's environment steps over the full search's."""
    cpu_ratio: float
    """ASHA's CPU seconds over the full search's (NaN where either is unknown)."""
    verdict: str
    """:data:`USE`, :data:`WITHOUT` or :data:`UNDECIDED`."""
    failed: tuple[str, ...]
    """The conditions that fail, each named with its numbers."""
    undecided: tuple[str, ...]
    """What could not be decided, and how to get it."""

    @property
    def steps_holds(self) -> bool | None:
        """ASHA ran at most :data:`MAX_COST` of the full search's environment steps (``None``: unknown)."""
        return None if math.isnan(self.steps_ratio) else bool(self.steps_ratio <= MAX_COST)

    @property
    def cpu_holds(self) -> bool | None:
        """ASHA used at most :data:`MAX_COST` of the full search's CPU seconds (``None``: unknown)."""
        return None if math.isnan(self.cpu_ratio) else bool(self.cpu_ratio <= MAX_COST)

    @property
    def cost_holds(self) -> bool | None:
        """Both cost ratios hold (``False`` if either fails, ``None`` if neither fails but one is unknown)."""
        return _all([self.steps_holds, self.cpu_holds])

    def line(self) -> str:
        """The verdict in one line, with the failed and the undecided conditions."""
        parts = [f"verdict: {self.verdict}"]
        if self.failed:
            parts.append("failed: " + "; ".join(self.failed))
        if self.undecided:
            parts.append("undecided: " + "; ".join(self.undecided))
        return " | ".join(parts)


def _all(values: Sequence[bool | None]) -> bool | None:
    """``False`` if any value is ``False``, else ``None`` if any is ``None``, else ``True``."""
    if any(value is False for value in values):
        return False
    return None if any(value is None for value in values) else True


def _side_missing(algorithm: str, side: str, pick: Pick | None, n: int) -> str | None:
    """Why ``side``'s pick of ``algorithm`` cannot be judged (no pick, fewer than 2 fresh seeds), or None."""
    name = SIDE_NAMES[side]
    if pick is None:
        return (f"{algorithm}: the {name} race has no pick (its race has not finished every "
                "candidate; rerun python -m candere.tune race on its search)")
    if n >= 2:
        return None
    how = f"rerun it: {pick.command}" if pick.command else f"rerun its settings {pick.label} on 400-429"
    what = "no fresh rows" if n == 0 else f"{n} fresh seed (the Welch test needs 2)"
    return f"{algorithm}: {what} of the {name} pick {pick.trial_id} ({pick.label}); {how}"


def gate(full_cost: SearchCost, asha_cost: SearchCost, full_picks: dict[str, Pick | None],
         asha_picks: dict[str, Pick | None], wide: pd.DataFrame, last_frac: float = FINAL_FRAC,
         algorithms: Sequence[str] | None = None) -> Gate:
    """Apply the rule (module docstring) to the costs of the two searches, the two races' picks
    and ``wide``, the fresh reruns' wide frame of complete trials; ``algorithms``: the
    algorithms to judge (default those of ``full_picks``, then any other of ``asha_picks``).

    Per algorithm: each pick's fresh finals (:func:`fresh_finals`), their n, mean and IQM, the
    two-sided Welch p and P(ASHA pick > full pick) (computed whenever both sides have seeds;
    equal arrays, as when both races picked the same settings and so share their reruns, give
    p = 1.0 and P = 0.5). A NaN p with two or more seeds a side means that both sides are
    constant and equal (a constant difference gives p = 0), which counts as not different."""
    names = list(algorithms) if algorithms is not None else list(dict.fromkeys([*full_picks, *asha_picks]))
    failed: list[str] = []
    undecided: list[str] = []
    rows = []
    for algorithm in names:
        picks = {"full": full_picks.get(algorithm), "asha": asha_picks.get(algorithm)}
        finals = {side: (fresh_finals(wide, pick, last_frac) if pick is not None
                         else pd.Series(dtype=float)) for side, pick in picks.items()}
        known = picks["full"] or picks["asha"]
        row: dict = {"algorithm": algorithm, "domain": known.domain if known else None,
                     "noise": known.noise if known else math.nan}
        for side in SIDES:
            values = finals[side].to_numpy(dtype=float)
            pick = picks[side]
            row.update({f"trial_{side}": pick.trial_id if pick else None,
                        f"label_{side}": pick.label if pick else None, f"n_{side}": len(values),
                        f"seeds_{side}": _seeds_text(finals[side].index),
                        f"mean_{side}": float(np.mean(values)) if len(values) else math.nan,
                        f"iqm_{side}": float(iqm(values)) if len(values) else math.nan})
        row["same_pick"] = bool(picks["full"] and picks["asha"]
                                and picks["full"].label == picks["asha"].label)
        asha, full = (finals[side].to_numpy(dtype=float) for side in ("asha", "full"))
        row["p_welch"] = welch_two_sided(asha, full) if len(asha) and len(full) else math.nan
        row["p_asha_above"] = (probability_of_improvement(asha, full) if len(asha) and len(full)
                               else math.nan)
        missing = [m for side in SIDES
                   if (m := _side_missing(algorithm, side, picks[side], row[f"n_{side}"]))]
        if missing:
            row["not_different"] = row["improvement_holds"] = None
            undecided.extend(missing)
        else:
            p, improvement = row["p_welch"], row["p_asha_above"]
            row["not_different"] = bool(math.isnan(p) or p >= ALPHA)
            row["improvement_holds"] = bool(improvement >= MIN_IMPROVEMENT)
            if not row["not_different"]:
                failed.append(f"{algorithm}: the picks' fresh finals differ (two-sided Welch p = "
                              f"{number(p)} < {ALPHA}; ASHA {number(row['mean_asha'])}, full "
                              f"{number(row['mean_full'])})")
            if not row["improvement_holds"]:
                failed.append(f"{algorithm}: P(ASHA pick > full pick) = {number(improvement)} < "
                              f"{MIN_IMPROVEMENT}")
        row["holds"] = _all([row["not_different"], row["improvement_holds"]])
        rows.append(row)
    steps_ratio = _ratio(float(asha_cost.steps), float(full_cost.steps))
    cpu_ratio = _ratio(asha_cost.cpu_seconds, full_cost.cpu_seconds)
    for what, ratio, unit, asha_value, full_value in (
            ("steps", steps_ratio, "environment steps", asha_cost.steps, full_cost.steps),
            ("CPU", cpu_ratio, "CPU seconds", asha_cost.cpu_seconds, full_cost.cpu_seconds)):
        if math.isnan(ratio):
            undecided.append(_cost_unknown(what, unit, full_cost, asha_cost))
        elif ratio > MAX_COST:
            failed.append(f"{what}: ASHA / full {unit} = {number(asha_value)} / {number(full_value)} "
                          f"= {number(ratio)} > {MAX_COST}")
    verdict = WITHOUT if failed else UNDECIDED if undecided else USE
    table = pd.DataFrame(rows, columns=list(GATE_COLUMNS[:GATE_COLUMNS.index("holds") + 1]))
    return Gate(table, full_cost, asha_cost, steps_ratio, cpu_ratio, verdict, tuple(failed),
                tuple(undecided))


def _cost_unknown(what: str, unit: str, full: SearchCost, asha: SearchCost) -> str:
    """Why a cost ratio is unknown."""
    if what == "CPU" and (full.missing_cpu or asha.missing_cpu):
        sides = [f"{cost.missing_cpu} of the {cost.trials} trials of the {name} search"
                 for cost, name in ((full, "full"), (asha, "ASHA")) if cost.missing_cpu]
        return (f"CPU: {' and '.join(sides)} report no {CPU}, so the CPU seconds are unknown "
                "(run both searches at a commit that reports it)")
    return f"{what}: the full search reports no {unit}, so the ratio is unknown"


# --- output ----------------------------------------------------------------------------------------


def gate_table(result: Gate) -> pd.DataFrame:
    """``early_stopping.csv``'s frame (:data:`GATE_COLUMNS`): the per-algorithm rows with the
    search-level costs (environment steps, CPU seconds), ratios and verdict on every row."""
    return result.rows.assign(
        steps_full=result.full_cost.steps, steps_asha=result.asha_cost.steps,
        steps_ratio=result.steps_ratio, cpu_full=result.full_cost.cpu_seconds,
        cpu_asha=result.asha_cost.cpu_seconds, cpu_ratio=result.cpu_ratio,
        cost_holds=result.cost_holds, verdict=result.verdict)[list(GATE_COLUMNS)]


def commit_note(result: Gate) -> str | None:
    """A warning if the two searches ran at different commits (the rule runs them at one), else None."""
    full, asha = result.full_cost.commits, result.asha_cost.commits
    if not full or not asha or full == asha:
        return None
    return (f"the two searches ran at different commits (full {', '.join(c[:7] for c in full)}; ASHA "
            f"{', '.join(c[:7] for c in asha)}); the rule compares two searches at one commit")


def _holds(value: bool | None) -> str:
    return "undecided" if value is None else "holds" if value else "fails"


def gate_markdown(result: Gate, races: dict[str, str] | None = None) -> str:
    """``early_stopping.md``: the verdict, the rule, the picks on the fresh seeds and the costs;
    ``races``: ``{"full": race folder, "asha": race folder}`` to name them."""
    lines = ["# Early stopping (ASHA) against the full search", "",
             f"**Verdict: {result.verdict}.**", ""]
    lines += [f"- failed: {reason}" for reason in result.failed]
    lines += [f"- undecided: {reason}" for reason in result.undecided]
    lines += [*([] if result.failed or result.undecided else ["All conditions hold."]), "",
              "The rule, fixed before the ASHA search: ASHA is used for later searches only if, "
              f"for each algorithm, the two picks' final returns on the fresh seeds are not "
              f"significantly different (two-sided Welch t-test, p >= {ALPHA}) and P(ASHA pick > "
              f"full pick) >= {MIN_IMPROVEMENT}, and the ASHA search cost at most "
              f"{MAX_COST * 100:.0f} % of the full search in environment steps and in CPU seconds, each. "
              "early_stopping.csv has every number.", "", "## The picks on the fresh seeds", "",
              "Final return per seed (mean of the evaluation return over the last reports), mean "
              "and IQM over the seeds loaded; p: two-sided Welch; P: P(ASHA pick > full pick).", ""]
    header = ["algorithm", "full pick", "ASHA pick", "full: mean (IQM; n, seeds)",
              "ASHA: mean (IQM; n, seeds)", "p", "P", "not different", f"P >= {MIN_IMPROVEMENT}"]
    body = []
    for r in result.rows.to_dict("records"):
        sides = [f"{number(r[f'mean_{s}'])} (IQM {number(r[f'iqm_{s}'])}; {r[f'n_{s}']}"
                 + (f", {r[f'seeds_{s}']})" if r[f"seeds_{s}"] else ")") for s in SIDES]
        body.append([ALGORITHM_LABELS.get(r["algorithm"], r["algorithm"]),
                     f"`{r['trial_full']}`" if r["trial_full"] else "-",
                     f"`{r['trial_asha']}`" + (" (the same settings)" if r["same_pick"] else "")
                     if r["trial_asha"] else "-",
                     *sides, number(r["p_welch"]), number(r["p_asha_above"]),
                     _holds(r["not_different"]), _holds(r["improvement_holds"])])
    lines += [markdown_table(header, body).rstrip("\n"), "",
              "Settings of each pick (its overrides label):", ""]
    for r in result.rows.to_dict("records"):
        for side in SIDES:
            label = r[f"label_{side}"]
            lines.append(f"- {r['algorithm']}, {SIDE_NAMES[side]}: "
                         + (f"`{label}`" if label is not None else "no pick"))
    lines += ["", "## Cost", ""]
    cost_rows = []
    for side, cost in (("full", result.full_cost), ("asha", result.asha_cost)):
        race = (races or {}).get(side)
        name = f"{SIDE_NAMES[side]}: {Path(cost.folder).name}"
        name += f" (race {Path(race).name})" if race else ""
        cost_rows.append([name, ", ".join(c[:7] for c in cost.commits) or "-", cost.trials, cost.finished,
                          number(cost.steps), number(cost.cpu_seconds), number(cost.cpu_seconds / 3600),
                          cost.missing_cpu])
    cost_rows.append(["ASHA / full", "", "", "", number(result.steps_ratio), number(result.cpu_ratio),
                      "", ""])
    lines += [markdown_table(["search", "commits", "trials", "finished", "environment steps",
                              "CPU seconds", "CPU-hours", f"trials without {CPU}"], cost_rows).rstrip("\n"),
              "",
              f"Environment steps: the sum of each trial's last reported {STEPS} (per seed of a "
              "seed-batched trial). CPU seconds: per trial the sum of the last "
              f"{CPU} of each stretch between restarts from a checkpoint. Steps ratio "
              f"{number(result.steps_ratio)}: {_holds(result.steps_holds)}; CPU ratio "
              f"{number(result.cpu_ratio)}: {_holds(result.cpu_holds)} (at most {MAX_COST} each)."]
    note = commit_note(result)
    if note:
        lines += ["", f"Note: {note}."]
    return "\n".join(lines) + "\n"


def write_gate(result: Gate, out_dir: str | os.PathLike, races: dict[str, str] | None = None) -> list[Path]:
    """Write ``early_stopping.md`` and ``early_stopping.csv`` into ``out_dir`` (created); returns
    their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / MARKDOWN, out / CSV]
    paths[0].write_text(gate_markdown(result, races), encoding="utf-8")
    gate_table(result).to_csv(paths[1], index=False)
    return paths


# --- command line ----------------------------------------------------------------------------------


def _check_inputs(args: argparse.Namespace) -> None:
    """:class:`GateInputError` for the first bad input of the command line."""
    if not 0.0 < args.last_frac <= 1.0:
        raise GateInputError(f"--last-frac {args.last_frac}: expected a fraction in (0, 1]")
    for option, folder in (("--full", args.full), ("--asha", args.asha)):
        if not is_search(folder):
            raise GateInputError(f"{option} {folder}: not a search folder (no trial folder whose "
                                 "params.json has a sampled point, 'search'); give the experiment "
                                 "folder that python -m candere.tune search wrote")
    if not is_asha_search(args.asha):
        raise GateInputError(f"--asha {args.asha}: not run with --scheduler asha (its name has no "
                             "-asha after -trials<N>, which python -m candere.tune search gives an "
                             "ASHA search); give the ASHA search's folder")
    if is_asha_search(args.full):
        raise GateInputError(f"--full {args.full}: run with --scheduler asha (its name has -asha "
                             "after -trials<N>); give the search without early stopping")
    check_same_panel(args.full, args.asha)
    for option, race, search in (("--full-race", args.full_race, args.full),
                                 ("--asha-race", args.asha_race, args.asha)):
        try:
            raced = read_race(race).get("search")
        except GateInputError as error:
            raise GateInputError(f"{option} {error}") from None
        if raced != Path(search).resolve().name:
            flag = option.removesuffix("-race")
            raise GateInputError(f"{option} {race}: races the search {raced}, not {flag} "
                                 f"{Path(search).resolve().name}; give the race of that search")


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m analysis.studies.early_stopping``."""
    parser = argparse.ArgumentParser(prog="python -m analysis.studies.early_stopping",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--full", required=True, metavar="SEARCH",
                        help="the search without early stopping (its experiment folder)")
    parser.add_argument("--asha", required=True, metavar="SEARCH",
                        help="the same panel's search with --scheduler asha at the same --trials")
    parser.add_argument("--full-race", required=True, metavar="RACE", help="the full search's race folder")
    parser.add_argument("--asha-race", required=True, metavar="RACE", help="the ASHA search's race folder")
    parser.add_argument("--fresh", required=True, nargs="+", metavar="DIR",
                        help="experiments of both races' picks rerun on the fresh seeds 400-429")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="folder for early_stopping.md and early_stopping.csv")
    parser.add_argument("--last-frac", type=float, default=FINAL_FRAC, metavar="F",
                        help=f"final window: the last F of each rerun's steps (default {FINAL_FRAC})")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: apply the gate to the two searches, their races and the fresh reruns; write
    ``early_stopping.md`` and ``early_stopping.csv`` into ``--out`` and print the verdict in one
    line. Bad input is one line on stderr and exit 2."""
    from analysis.load.results import NoResultsError, load_results
    from analysis.load.views import complete_trials

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _check_inputs(args)
        picks = {"full": race_picks(args.full_race), "asha": race_picks(args.asha_race)}
    except GateInputError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    try:
        results = load_results(list(args.fresh))
    except NoResultsError as error:
        parser.exit(2, f"{parser.prog}: error: --fresh: {error}\n")
    from candere.algorithms import ALGORITHMS

    rank = {name: i for i, name in enumerate(ALGORITHMS)}
    algorithms = sorted(search_panel(args.full), key=lambda a: (rank.get(a, len(rank)), a))
    result = gate(search_cost(args.full), search_cost(args.asha), picks["full"], picks["asha"],
                  complete_trials(results), args.last_frac, algorithms)
    write_gate(result, args.out, {"full": args.full_race, "asha": args.asha_race})
    note = commit_note(result)
    if note:
        print(f"warning: {note}", file=sys.stderr)
    print(result.line())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
