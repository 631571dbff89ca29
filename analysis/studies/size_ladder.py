"""The size ladder: fig:all_plot's CartPole algorithms at 30 % and 40 % noise against run size.

A *rung* is one (actor hidden widths, minibatch size, horizon) at which fig:all_plot's CartPole
conditions were run: the local preset (2x64, batch 64), or the same grid with overrides
(``--set``, ``--size linear2`` = 1x1024 / 256, ``--size hidden2`` = 2x1024 / 256; see
:mod:`tune_configs.overrides`). Per rung, algorithm and noise rate: the mean final return
over seeds (:func:`analysis.scores.per_seed.final_performance`, the last 10 % of each seed's steps) with
its 95 % percentile-bootstrap interval (:func:`analysis.scores.stats.bootstrap_ci`). Only complete
trials (every planned step) of the default variant count. Rungs are ordered by the actor's
weight count (CartPole's 4 inputs and 2 actions), then batch, then horizon, so the figure
reads from small to large: 2x64 / b64, 2x64 / b256, 1x1024 / b256, 2x256, 2x1024.

:func:`ladder_tests` tests CANDERE-COACH against each other algorithm per rung and noise rate;
:func:`ladder_claims` decides the paper's CartPole claims of those panels (:data:`LADDER_CLAIMS`)
once per rung, with the claims table's own checks (:mod:`analysis.claims.paper`) on that rung's
trials alone, so each claim's verdict can be read across the sizes.
"""

from __future__ import annotations

import pandas as pd

from analysis.claims.checks import ClaimData, check_claims
from analysis.claims.paper import paper_claims
from analysis.load.results import finished
from analysis.report.markdown import interval, number
from analysis.report.markdown import table as markdown_table
from analysis.scores.stats import interval_columns, welch_greater
from tune_configs.figures import ALGORITHM_LABELS, MAIN_COMPARISON, NO_OVERRIDES
from tune_configs.variants import DEFAULT_VARIANT

LADDER_NOISES = (0.3, 0.4)
LADDER_CLAIMS = ("cp30_candere", "cp30_no_ar", "cp40_ar")
"""The claims of :mod:`analysis.claims.paper` that fig:all_plot's CartPole panels decide alone."""
LADDER_CLAIM_COLUMNS = ("rung", "actor_hidden", "batch_size", "steps", "id", "text", "status",
                        "evidence")
LADDER_LEADER = "candere_coach"
LADDER_TEST_COLUMNS = ("rung", "actor_hidden", "batch_size", "steps", "noise", "against", "n",
                       "n_against", "mean", "mean_against", "p_higher", "p_lower")
LADDER_COLUMNS = ("rung", "actor_hidden", "batch_size", "steps", "noise", "algorithm", "n_seeds",
                  "mean", "mean_low", "mean_high")


def rung_label(actor_hidden: str, batch_size: float, steps: float) -> str:
    """``"2x64 / b64 / 15k"``: layers x width (or the widths), minibatch, horizon in k steps."""
    widths = [int(w) for w in actor_hidden.split("x") if w]
    shape = (f"{len(widths)}x{widths[0]}" if widths and len(set(widths)) == 1
             else "-".join(map(str, widths)) or "?")
    return f"{shape} / b{int(batch_size)} / {int(steps) // 1000}k"


def actor_weights(actor_hidden: str, n_inputs: int, n_actions: int) -> int:
    """Weights and biases of an actor ``n_inputs -> hidden widths -> n_actions``
    (``actor_hidden`` as ``"64x64"``): CartPole's 2x64 has 4,610, 1x1024 7,170, 2x1024
    1,056,770, so the ladder reads 2x64, 1x1024, 2x256, 2x1024."""
    layers = [n_inputs, *(int(w) for w in actor_hidden.split("x") if w), n_actions]
    return sum(a * b + b for a, b in zip(layers, layers[1:], strict=False))


def _cartpole_weights(actor_hidden: str) -> int:
    from candere.environments.domains import get_domain

    cartpole = get_domain("cartpole")
    return actor_weights(actor_hidden, cartpole.obs_dim, cartpole.n_actions)


def ladder_rows(trials: pd.DataFrame, finals: pd.DataFrame) -> pd.DataFrame:
    """``finals`` of the ladder's conditions (fig:all_plot CartPole, N = 30, budget 1000,
    default variant, :data:`LADDER_NOISES`) with each trial's ``actor_hidden``,
    ``batch_size`` and ``target_steps``."""
    if finals.empty:
        return finals
    sizes = trials[trials["status"] == "used"][["trial_id", "actor_hidden", "batch_size",
                                                 "target_steps"]]
    rows = finals.merge(sizes, on="trial_id", how="inner")
    return rows[(rows["domain"] == "cartpole") & (rows["variant"] == DEFAULT_VARIANT)
                & rows["algorithm"].isin(MAIN_COMPARISON) & (rows["pretrain_size"] == 30)
                & (rows["budget"] == 1000) & (rows["pretrain_noise"] == 0.0)
                & rows["noise"].round(6).isin(LADDER_NOISES) & rows["final"].notna()
                & (rows["actor_hidden"] != "")]


def ladder_table(trials: pd.DataFrame, finals: pd.DataFrame, n_resamples: int = 2000,
                 seed: int = 0) -> pd.DataFrame:
    """One row per (rung, noise, algorithm) with columns :data:`LADDER_COLUMNS`.

    ``trials``: :attr:`analysis.load.results.Results.trials` (its ``actor_hidden``, ``batch_size`` and
    ``target_steps`` give each trial's rung); ``finals``: per-trial final returns
    (:func:`analysis.scores.per_seed.final_performance`) of complete trials; trials of other
    conditions are ignored."""
    rows = ladder_rows(trials, finals)
    if rows.empty:
        return pd.DataFrame(columns=LADDER_COLUMNS)
    records = []
    keys = ["actor_hidden", "batch_size", "target_steps", "noise", "algorithm"]
    for (hidden, batch, steps, noise, algorithm), group in rows.groupby(keys, sort=False):
        values = group["final"].to_numpy(float)
        records.append({"rung": rung_label(hidden, batch, steps), "actor_hidden": hidden,
                        "batch_size": int(batch), "steps": int(steps), "noise": float(noise),
                        "algorithm": algorithm, "n_seeds": len(values),
                        **interval_columns("mean", values, n_resamples, seed)})
    table = pd.DataFrame(records, columns=LADDER_COLUMNS)
    if table.empty:
        return table
    order = {a: i for i, a in enumerate(MAIN_COMPARISON)}
    return _rung_order(table.assign(_a=table["algorithm"].map(order)), "noise", "_a").drop(columns="_a")


def ladder_tests(trials: pd.DataFrame, finals: pd.DataFrame) -> pd.DataFrame:
    """CANDERE-COACH against each other algorithm of the ladder, per rung and noise rate: the
    one-sided Welch t-test (:func:`analysis.scores.stats.welch_greater`, the claims table's test) that
    its mean final return is higher (``p_higher``) and that it is lower (``p_lower``), over
    the seeds each has at that rung. Arguments as :func:`ladder_table`; one row per (rung,
    noise, other algorithm) where both have results, columns :data:`LADDER_TEST_COLUMNS`."""
    rows = ladder_rows(trials, finals)
    if rows.empty:
        return pd.DataFrame(columns=LADDER_TEST_COLUMNS)
    records = []
    keys = ["actor_hidden", "batch_size", "target_steps", "noise"]
    for (hidden, batch, steps, noise), group in rows.groupby(keys, sort=False):
        ours = group.loc[group["algorithm"] == LADDER_LEADER, "final"].to_numpy(float)
        for other in (a for a in MAIN_COMPARISON if a != LADDER_LEADER):
            theirs = group.loc[group["algorithm"] == other, "final"].to_numpy(float)
            if not len(ours) or not len(theirs):
                continue
            records.append({"rung": rung_label(hidden, batch, steps), "actor_hidden": hidden,
                            "batch_size": int(batch), "steps": int(steps), "noise": float(noise),
                            "against": other, "n": len(ours), "n_against": len(theirs),
                            "mean": ours.mean(), "mean_against": theirs.mean(),
                            "p_higher": welch_greater(ours, theirs)[1],
                            "p_lower": welch_greater(theirs, ours)[1]})
    table = pd.DataFrame(records, columns=LADDER_TEST_COLUMNS)
    if table.empty:
        return table
    order = {a: i for i, a in enumerate(MAIN_COMPARISON)}
    return _rung_order(table.assign(_a=table["against"].map(order)), "noise", "_a").drop(columns="_a")


def ladder_tests_markdown(table: pd.DataFrame) -> str:
    """The tests as a Markdown table: one row per rung and noise, one column per other
    algorithm (``p_higher / p_lower``)."""
    if table.empty:
        return "No rung has CANDERE-COACH beside another algorithm.\n"
    others = [a for a in MAIN_COMPARISON if a in set(table["against"])]
    rows = []
    for (rung, noise), group in table.groupby(["rung", "noise"], sort=False):
        cells = [rung, f"{noise:.0%}"]
        for other in others:
            row = group[group["against"] == other]
            cells.append("" if row.empty else
                         f"{number(row['p_higher'].iloc[0])} / {number(row['p_lower'].iloc[0])}")
        rows.append(cells)
    return markdown_table(["rung", "noise", *(f"vs {ALGORITHM_LABELS.get(a, a)}" for a in others)],
                          rows)


def _rung_order(table: pd.DataFrame, *extra: str) -> pd.DataFrame:
    """``table`` sorted by actor weight count, batch and horizon, then ``extra`` columns."""
    table = table.assign(_w=table["actor_hidden"].map(_cartpole_weights))
    return (table.sort_values(["_w", "batch_size", "steps", *extra], kind="stable")
            .drop(columns="_w").reset_index(drop=True))


def ladder_claims(trials: pd.DataFrame, wide: pd.DataFrame, last_frac: float,
                  alpha: float = 0.05) -> pd.DataFrame:
    """Each claim of :data:`LADDER_CLAIMS` decided on each rung's CartPole trials alone.

    ``trials``: :attr:`analysis.load.results.Results.trials`; ``wide``: the loader's wide frame with
    every overrides label (a rung's rows are relabelled as run without overrides, so that the
    claims' conditions select them); ``last_frac`` and ``alpha`` as in the claims table. Only
    trials that ran every planned step count, as in :func:`ladder_table`'s finals. One row per
    (rung, claim), columns :data:`LADDER_CLAIM_COLUMNS`, rungs in ladder order."""
    if trials.empty or wide.empty:
        return pd.DataFrame(columns=LADDER_CLAIM_COLUMNS)
    used = trials[finished(trials) & (trials["domain"] == "cartpole") & (trials["actor_hidden"] != "")]
    claims = [c for c in paper_claims() if c.id in LADDER_CLAIMS]
    records = []
    for (hidden, batch, steps), group in used.groupby(["actor_hidden", "batch_size", "target_steps"]):
        rows = wide[wide["trial_id"].isin(group["trial_id"])].assign(overrides=NO_OVERRIDES)
        decided = check_claims(claims, ClaimData(rows, last_frac, alpha))
        for claim in decided.itertuples():
            records.append({"rung": rung_label(hidden, batch, steps), "actor_hidden": hidden,
                            "batch_size": int(batch), "steps": int(steps), "id": claim.id,
                            "text": claim.text, "status": claim.status, "evidence": claim.evidence})
    table = pd.DataFrame(records, columns=LADDER_CLAIM_COLUMNS)
    if table.empty:
        return table
    order = {c: i for i, c in enumerate(LADDER_CLAIMS)}
    return _rung_order(table.assign(_c=table["id"].map(order)), "_c").drop(columns="_c")


def ladder_claims_markdown(table: pd.DataFrame) -> str:
    """The claims across rungs as a Markdown table: one row per claim, one column per rung
    (its status); the evidence (means, p values) is in the CSV."""
    if table.empty:
        return "No rung decides a claim.\n"
    rungs = list(dict.fromkeys(table["rung"]))
    rows = []
    for claim_id in dict.fromkeys(table["id"]):
        part = table[table["id"] == claim_id].set_index("rung")["status"]
        text = table.loc[table["id"] == claim_id, "text"].iloc[0]
        rows.append([f"`{claim_id}`: {text}", *(part.get(r, "") for r in rungs)])
    return markdown_table(["claim", *rungs], rows)


def ladder_markdown(table: pd.DataFrame) -> str:
    """The ladder as a Markdown table: one row per rung and noise, one column per algorithm
    (``mean [low, high] (n)``)."""
    if table.empty:
        return "No fig:all_plot CartPole results with a known size.\n"
    algorithms = [a for a in MAIN_COMPARISON if a in set(table["algorithm"])]
    rows = []
    for (rung, noise), group in table.groupby(["rung", "noise"], sort=False):
        cells = [rung, f"{noise:.0%}"]
        for algorithm in algorithms:
            row = group[group["algorithm"] == algorithm]
            if row.empty:
                cells.append("")
                continue
            r = row.iloc[0]
            cells.append(f"{interval(r['mean'], r['mean_low'], r['mean_high'])} ({r['n_seeds']})")
        rows.append(cells)
    return markdown_table(["rung", "noise", *(ALGORITHM_LABELS.get(a, a) for a in algorithms)], rows)
