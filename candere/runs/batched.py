"""S seeds of one condition advancing together, their networks as one batched computation.

A :class:`BatchedRun` holds S *seeds*, each a single-seed :class:`candere.runs.run.Run` built
exactly as it would be alone (its own environment, teacher channel, buffer, pretraining,
filter settings and the per-seed random streams of ``candere.seeding.run_generators``), and
replaces the seeds' networks by batched ones (:mod:`candere.learners.batched_learners`):

* acting: one batched forward for the S current observations, then each seed draws its
  action from its own ``policy`` stream exactly as :meth:`CoachLearner.act` /
  :meth:`TamerLearner.act` would (COACH: :func:`candere.learners.coach.act_rows`, the
  arithmetic of ``Generator.choice`` vectorised over the seeds, one ``random()`` per seed);
* everything else of an environment step is the single-seed code, per seed
  (:meth:`Run._record_step`: window, channel, buffer, environment, counters), and so are
  the minibatch indices (:meth:`Run._sample_index`, each seed's own ``sample`` stream); the
  seeds' buffers store into one :class:`candere.feedback.buffer.BatchedStorage`, so the S minibatches
  are gathered with one fancy index per array;
* the noise filter: one batched classifier forward ranks every seed's minibatch; the
  selection is the single-seed rule (stable argsort, ``B_c`` / ``B_n``) applied to every
  seed at once, and its metrics are computed for all seeds at once with exactly the
  single-seed values (:func:`candere.filters.noise_filter.batched_selection_metrics`); one batched Adam
  step trains every seed's classifier online;
* the learner: one batched loss (the sum of the seeds' losses, each normalised by its own
  event count; padded window slots masked) and one optimiser step for all seeds;
* evaluation: every seed's evaluation episodes of both policies in lockstep
  (:mod:`candere.runs.evaluation`; CartPole's advanced in one NumPy step), one batched forward per
  policy and step; sampled evaluation draws from each seed's own ``eval`` stream as the
  single run does.

Seed ``k`` of a batch therefore makes the same random draws as seed ``k`` alone (episode
seeds, feedback noise, minibatch indices, policy and evaluation draws); its floating-point
trajectory can drift from the single run's because batched matrix multiplies sum in another
order (so eventually an action or a filter ranking may differ). The seeds of one condition
update at the same steps (same buffer schedule) and keep the same number of events (the
filter's sizes depend on the batch size only), which the batched update checks.

The state of a batched run is the list of its seeds' single-seed states
(:meth:`Run.state_dict` format, the batched weights and optimiser states sliced per seed),
so save / restore / continue is bit for bit. No Ray here.

Beyond the paper (docs/beyond.md): the filters other than CANDERE's (posterior weights,
class-wise selection, Co-teaching) rank every seed's minibatch with the batched classifier(s)
and then apply the single-seed rule seed by seed (``rank``), since their kept counts or
weights differ between seeds; the seeds' filtered batches are padded to one size with events
that count for nothing (mask all False, label 0), and each seed's loss is normalised by its own
event count. Co-teaching's second classifiers are batched too. The references take no feedback,
so nothing is batched: each seed runs as the single-seed run it is (bit for bit).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from candere.config import ESTIMATE, EVAL_POLICIES, RunConfig
from candere.environments.episodes import ReusedEpisodes
from candere.feedback.buffer import BatchedMinibatch, BatchedStorage
from candere.feedback.channel import ScriptedTeacher
from candere.filters.batched_selection import batched_select
from candere.filters.build import filter_metrics
from candere.filters.classifier import pretrain_batched_classifiers
from candere.filters.coteaching import CoTeachingFilter
from candere.filters.noise_filter import NoiseFilter, Selection, batched_selection_metrics
from candere.learners import CoachLearner
from candere.learners.base import ROW_EXACT_WIDTH, inverse_cdf
from candere.learners.batched_learners import BatchedClassifier, BatchedCoach, BatchedTamer
from candere.learners.coach import act_rows
from candere.metrics import EVAL_METRICS
from candere.runs.evaluation import batched_lockstep_returns, make_episodes
from candere.runs.heap import release_freed_heap
from candere.runs.run import Run
from candere.runs.window import NAN, WindowStats


def resolve_device(device: str | None) -> torch.device:
    """``"cpu"`` (default), ``"cuda"`` / ``"cuda:N"``, or ``"auto"`` (CUDA where present)."""
    if device in (None, "", "cpu"):
        return torch.device("cpu")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    resolved = torch.device(device)
    if resolved.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: CUDA is not available on this machine")
    return resolved


class BatchedRun:
    """S seeds of ``config`` (its ``seed`` is replaced by each of ``seeds``) run as one.

    Args:
        config: the condition (every setting but the seed).
        seeds: the seeds' seeds, distinct.
        teacher: the scripted teacher shared by the seeds (default: the domain's expert).
        device: where the batched networks live: ``"cpu"`` (default), ``"cuda"``, ``"auto"``.
    """

    def __init__(self, config: RunConfig, seeds: Sequence[int], teacher: ScriptedTeacher | None = None,
                 device: str | None = "cpu"):
        from candere.teachers import Teacher

        built = time.perf_counter()
        seeds = [int(s) for s in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
        self.seeds = seeds
        base = config.resolved()
        if base.assumed_noise == ESTIMATE or base.teacher_record is not None:
            what = "assumed_noise='estimate'" if base.assumed_noise == ESTIMATE else "teacher_record"
            raise ValueError(f"seed-batched runs do not support {what} (each seed's filter would keep "
                             "a batch of its own size, or replay one record); use one seed per trial")
        teacher = teacher if teacher is not None else Teacher.load(base.domain)
        self.seed_runs = [Run(dataclasses.replace(base, seed=seed), teacher=teacher, defer_pretraining=True)
                      for seed in seeds]
        self._pretrain_seeds()
        self.config = dataclasses.replace(self.seed_runs[0].config, seed=seeds[0])
        self.device = resolve_device(device)
        # a reference (no feedback, no update): each seed advances as its own single-seed run
        self.static = not self.seed_runs[0].spec.uses_feedback
        self.learner = self.classifier = self.peer = None
        shared = all(seed_run.encode is self.seed_runs[0].encode for seed_run in self.seed_runs)
        self._encoder = self.seed_runs[0].encode if shared else None
        """The seeds' one encoder object, or ``None`` where each seed built its own."""
        self._eval_pool: dict[tuple[int, bool], ReusedEpisodes] = {}
        """The evaluation episodes, built at the first evaluation and reused by the next."""
        if self.static:
            return
        learners = [seed_run.learner for seed_run in self.seed_runs]
        self.coach = isinstance(learners[0], CoachLearner)
        self.learner = (BatchedCoach if self.coach else BatchedTamer)(learners, self.device)
        filters = [seed_run.noise_filter for seed_run in self.seed_runs]
        self.classifier = (BatchedClassifier(filters, self.device)
                           if isinstance(filters[0], NoiseFilter) else None)
        # a filter beyond the paper's: its selection rule applied seed by seed (_update_seed_by_seed)
        self.seed_by_seed = isinstance(filters[0], NoiseFilter) and type(filters[0]) is not NoiseFilter
        if self.seed_by_seed and filters[0].online:
            raise ValueError(f"seed-batched runs do not support online training of the "
                             f"{self.seed_runs[0].spec.selection} filter (its seeds keep batches of "
                             "different sizes); use one seed per trial")
        if isinstance(filters[0], CoTeachingFilter):
            self.peer = BatchedClassifier([f.peer for f in filters], self.device)
        self._policy_rngs = [seed_run.rngs["policy"] for seed_run in self.seed_runs]
        self.storage = BatchedStorage([seed_run.buffer for seed_run in self.seed_runs])
        self._clock = WindowStats()
        """The batch's seconds per part since the last report (the seeds' own stay unused)."""
        self._setup_seconds = time.perf_counter() - built

    def _pretrain_seeds(self) -> None:
        """Pretrain the seeds' classifiers that :class:`Run` left to the batch, batched
        (:func:`candere.filters.classifier.pretrain_batched_classifiers`)."""
        pending = [seed_run.pending_pretraining for seed_run in self.seed_runs]
        if pending[0] is None:
            return
        recipe = pending[0].recipe
        histories = pretrain_batched_classifiers(
            [p.classifier for p in pending], np.stack([p.inputs for p in pending]),
            np.stack([p.actions for p in pending]), np.stack([p.labels for p in pending]),
            [seed_run.rngs["pretrain"] for seed_run in self.seed_runs], **recipe)
        for seed_run, history in zip(self.seed_runs, histories, strict=True):
            seed_run.pretrain_losses, seed_run.pending_pretraining = history, None

    @property
    def steps(self) -> int:
        """Environment steps taken (every seed takes the same)."""
        return self.seed_runs[0].steps

    @property
    def done(self) -> bool:
        """:attr:`Run.done` (every seed has the same plan)."""
        return self.seed_runs[0].done

    def next_report(self, every: int) -> int:
        """:meth:`Run.next_report`."""
        return self.seed_runs[0].next_report(every)

    # --- environment loop ------------------------------------------------------------------

    def _outputs_to_policy(self, outputs: np.ndarray) -> np.ndarray:
        """Behaviour-policy probabilities ``(S, n, A)`` from network outputs ``(S, n, A)``."""
        if self.coach:
            return torch.softmax(torch.as_tensor(outputs), dim=-1).numpy()
        return np.stack([seed_run.learner.probabilities_from_values(out)
                         for seed_run, out in zip(self.seed_runs, outputs, strict=True)])

    def _encode(self, obs: np.ndarray) -> np.ndarray:
        """The learner inputs ``(S, ..., in)`` of the seeds' raw observations ``(S, ..., obs_dim)``:
        one call of the seeds' shared encoder (the same frozen map for every seed of a domain),
        or each seed's own encoder on its rows where the seeds built their own."""
        if self._encoder is None:
            return np.stack([seed_run.encode(o) for seed_run, o in zip(self.seed_runs, obs, strict=True)])
        flat = obs.reshape(-1, obs.shape[-1])
        return np.asarray(self._encoder(flat), dtype=np.float32).reshape(*obs.shape[:-1], -1)

    def _env_step(self) -> None:
        start = time.perf_counter()
        inputs = self._encode(np.stack([seed_run.obs for seed_run in self.seed_runs]))  # (S, in)
        outputs = self.learner.outputs(inputs[:, None])[:, 0]  # (S, A)
        if self.coach:
            probs = torch.softmax(torch.as_tensor(outputs), dim=-1).numpy()
            actions, log_probs = act_rows(probs, self._policy_rngs)
            chosen = zip(actions.tolist(), log_probs.tolist(), strict=True)
        else:
            chosen = (seed_run.learner.act_from_values(outputs[k], seed_run.rngs["policy"])
                      for k, seed_run in enumerate(self.seed_runs))
        experts = [None] * len(self.seed_runs)
        if self.seed_runs[0].channel.asks_now:  # every seed's channel asks at the same steps
            observations = np.stack([seed_run.obs for seed_run in self.seed_runs])
            experts = np.asarray(self.seed_runs[0].teacher.act(observations)).tolist()
        due = [seed_run._record_step(inputs[k], action, log_prob, experts[k])
               for k, (seed_run, (action, log_prob)) in enumerate(zip(self.seed_runs, chosen, strict=True))]
        self._clock.lap("env", start)
        if any(due):
            if not all(due):
                raise RuntimeError("the seeds of a batched run must start updating at the same step")
            self._update(inputs)

    def _update(self, current_obs: np.ndarray) -> None:
        """One minibatch update of every seed (see :meth:`Run._update`)."""
        lap, clock = self._clock.lap, time.perf_counter()
        index = np.stack([seed_run._sample_index() for seed_run in self.seed_runs])  # (S, m) into each buffer
        states, actions, stored = self.storage.queried(index)
        if self.seed_by_seed:
            self._update_seed_by_seed(index, states, actions, stored, current_obs)
            lap("update", clock)
            return
        clock = lap("update", clock)
        clean, flipped, labels, predicted = batched_select(
            self.classifier, [seed_run.noise_filter for seed_run in self.seed_runs], states, actions, stored)
        clock = lap("filter", clock)
        kept = np.concatenate([clean, flipped], axis=1)  # (S, k) into each minibatch
        filtered = self.storage.batch(np.take_along_axis(index, kept, axis=1), labels)
        clock = lap("update", clock)
        metrics = batched_selection_metrics(clean, flipped, labels, predicted, stored,
                                          self.storage.truth(index))
        clock = lap("filter", clock)
        result = self.learner.update(filtered, current_obs)
        clock = lap("update", clock)
        if self.seed_runs[0].noise_filter.online and kept.shape[1] > 0:
            # B_c comes first in every filtered batch; "clean" trains on it alone (Run._update)
            n = kept.shape[1] if self.config.classifier_online_data == "filtered" else clean.shape[1]
            self.classifier.train_online(np.ascontiguousarray(filtered.states[:, :n, -1]),
                                         np.ascontiguousarray(filtered.actions[:, :n, -1]),
                                         np.ascontiguousarray(filtered.labels[:, :n]))
            clock = lap("filter", clock)
        for k, seed_run in enumerate(self.seed_runs):
            seed_run._count_update(metrics[k], result.loss[k], result.entropy[k])
        lap("update", clock)

    def _update_seed_by_seed(self, index: np.ndarray, states: np.ndarray, actions: np.ndarray,
                         stored: np.ndarray, current_obs: np.ndarray) -> None:
        """:meth:`_update` for the filters beyond the paper's: the batched classifier(s) rank
        the seeds' minibatches ``index`` ``(S, m)`` (queried ``states`` ``(S, m, in)``,
        ``actions`` and ``stored`` labels ``(S, m)``); each seed's filter chooses with its own
        rule (``rank``); the padded filtered batches train the batched learner; Co-teaching's
        batched classifiers cross-train."""
        s = len(self.seed_runs)
        losses, classes = self.classifier.losses(states, actions, stored)  # (S, m) each
        if self.peer is not None:
            losses = np.stack([losses, self.peer.losses(states, actions, stored)[0]], axis=1)
        predicted = np.where(classes == 1, 1, -1)
        selections = [seed_run.noise_filter.rank(losses[k], stored[k], predicted[k])
                      for k, seed_run in enumerate(self.seed_runs)]
        filtered = self._padded_batch(index, selections)
        truth = self.storage.truth(index)
        metrics = [filter_metrics(seed_run.noise_filter, selections[k], stored[k], truth[k])
                   for k, seed_run in enumerate(self.seed_runs)]
        result = self.learner.update(filtered, current_obs)
        if self.peer is not None:
            if self.seed_runs[0].noise_filter.cross_training:
                rows = np.arange(s)[:, None]
                mine = np.stack([sel.peers[0] for sel in selections])
                theirs = np.stack([sel.peers[1] for sel in selections])
                self.classifier.train_online(states[rows, theirs], actions[rows, theirs],
                                             stored[rows, theirs])
                self.peer.train_online(states[rows, mine], actions[rows, mine], stored[rows, mine])
            for seed_run in self.seed_runs:
                seed_run.noise_filter.count_update()
        for k, seed_run in enumerate(self.seed_runs):
            seed_run._count_update(metrics[k], result.loss[k], result.entropy[k])

    def _padded_batch(self, index: np.ndarray, selections: list[Selection]) -> BatchedMinibatch:
        """The seeds' filtered batches (events ``index[k, sel.index]`` with ``sel.labels``) as
        one :class:`BatchedMinibatch` of the largest kept count; shorter seeds are padded with
        events whose mask is all False and label 0 (they count for nothing)."""
        s, width = len(selections), max(len(sel.index) for sel in selections)
        soft = any(np.asarray(sel.labels).dtype.kind == "f" for sel in selections)
        kept = np.zeros((s, width), dtype=np.int64)
        labels = np.zeros((s, width), dtype=np.float64 if soft else np.int64)
        valid = np.zeros((s, width), dtype=bool)
        for k, sel in enumerate(selections):
            n = len(sel.index)
            kept[k, :n], labels[k, :n], valid[k, :n] = sel.index, sel.labels, True
        batch = self.storage.batch(np.take_along_axis(index, kept, axis=1), labels)
        return batch if valid.all() else batch._replace(mask=batch.mask & valid[:, :, None])

    # --- evaluation ------------------------------------------------------------------------

    def episode_returns(self, policies: tuple[str, ...] = EVAL_POLICIES, vector: bool = True
                        ) -> dict[str, np.ndarray]:
        """Every seed's :meth:`Run.episode_returns`: ``{policy: (S, eval_episodes)}``, every
        policy's and seed's episodes in lockstep (:func:`candere.runs.evaluation.batched_lockstep_returns`),
        one batched forward per policy and time step over every seed's episodes."""
        seed_runs = self.seed_runs

        def act(policy: str, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
            inputs = self._encode(obs)
            outputs = self.learner.outputs(inputs)  # (S, E, A): every row, live or not
            if policy == "greedy":
                return outputs.argmax(axis=-1)[live]
            probs = self._outputs_to_policy(outputs)
            if probs.shape[-1] >= ROW_EXACT_WIDTH:  # seed by seed, as the rows' sums may differ
                return np.concatenate([run.learner.sample_from_probabilities(p[m], run.rngs["eval"])
                                       for run, p, m in zip(seed_runs, probs, live, strict=True) if m.any()])
            draws = np.concatenate([seed_run.rngs["eval"].random(int(n))  # each seed's stream, as alone
                                    for seed_run, n in zip(seed_runs, live.sum(axis=1), strict=True) if n])
            return inverse_cdf(probs[live], draws)  # (n_live, A), seed-major

        n = len(policies) * len(seed_runs) * len(seed_runs[0].eval_seeds)
        key = (n, vector)
        if key not in self._eval_pool:
            self._eval_pool[key] = ReusedEpisodes(make_episodes(seed_runs[0].domain, n, vector))
        return batched_lockstep_returns(self._eval_pool[key], [seed_run.eval_seeds for seed_run in seed_runs],
                                      policies, act)

    def evaluate(self) -> list[dict[str, float]]:
        """Every seed's :meth:`Run.evaluate` (greedy and sampled), batched."""
        if self.static:
            return [seed_run.evaluate() for seed_run in self.seed_runs]
        by_policy = self.episode_returns()
        out = []
        for k, seed_run in enumerate(self.seed_runs):
            returns = by_policy[seed_run.config.eval_policy][k]
            success = seed_run.domain.success_return
            seed_run.last_eval = {
                "eval/return_mean": float(returns.mean()),
                "eval/return_std": float(returns.std()),
                "eval/success_rate": float(np.mean(returns >= success)) if success is not None else NAN,
                "eval/greedy_return_mean": float(by_policy["greedy"][k].mean()),
                "eval/sampled_return_mean": float(by_policy["sample"][k].mean()),
            }
            assert set(seed_run.last_eval) == set(EVAL_METRICS)
            out.append(seed_run.last_eval)
        release_freed_heap()
        return out

    # --- reporting -------------------------------------------------------------------------

    def advance(self, n_steps: int) -> list[dict[str, float]]:
        """Take ``n_steps`` environment steps in every seed; each seed's metrics, in seed order
        (the keys of :meth:`Run.advance`; ``time/steps_per_second`` is per seed, the other
        ``time/*`` values are each seed's share of the batch's seconds: divided by S)."""
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        if self.static:
            return [seed_run.advance(n_steps) for seed_run in self.seed_runs]
        start = time.perf_counter()
        self._clock = WindowStats()
        for _ in range(n_steps):
            self._env_step()
            if self.steps % self.config.eval_every == 0:
                clock = time.perf_counter()
                self.evaluate()
                self._clock.lap("eval", clock)
        reported = time.perf_counter()
        elapsed = reported - start
        reports = [seed_run._report(n_steps) for seed_run in self.seed_runs]
        share = 1.0 / len(self.seed_runs)
        times = {**self._clock.time_metrics(elapsed, share),
                 "time/setup_seconds": self._setup_seconds * share}
        self._setup_seconds = 0.0
        times["time/report_seconds"] = (time.perf_counter() - reported) * share
        for report in reports:
            report.update(times)
            report["time/steps_per_second"] = n_steps / elapsed if elapsed > 0 else NAN
        return reports

    # --- state -----------------------------------------------------------------------------

    def sync_seed_runs(self) -> None:
        """Write the batched networks into the seeds' own networks."""
        for batched in (self.learner, self.classifier, self.peer):
            if batched is not None:
                batched.sync_seed_runs()

    def state_dict(self) -> dict:
        """``{"seeds", "per_seed"}``: each seed's state in :meth:`Run.state_dict` format."""
        if self.static:
            return {"seeds": list(self.seeds),
                    "per_seed": [seed_run.state_dict() for seed_run in self.seed_runs]}
        self.sync_seed_runs()
        learner_opt = self.learner.seed_states()
        filter_opt = self.classifier.seed_states() if self.classifier is not None else None
        peer_opt = self.peer.seed_states() if self.peer is not None else None
        states = []
        for k, seed_run in enumerate(self.seed_runs):
            state = seed_run.state_dict()
            state["learner"] = {"network": {n: t.clone() for n, t in state["learner"]["network"].items()},
                                "optimizer": learner_opt[k]}
            if filter_opt is not None:
                state["filter"] = {**state["filter"],
                                   "classifier": {n: t.clone()
                                                  for n, t in state["filter"]["classifier"].items()},
                                   "optimizer": filter_opt[k]}
            if peer_opt is not None:
                state["filter"].update(peer={n: t.clone() for n, t in state["filter"]["peer"].items()},
                                       peer_optimizer=peer_opt[k])
            states.append(state)
        return {"seeds": list(self.seeds), "per_seed": states}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned into a batched run of the same config and
        seeds."""
        if list(state["seeds"]) != self.seeds:
            raise ValueError(f"the saved state holds seeds {state['seeds']}, this run {self.seeds}")
        started = time.perf_counter()
        states = state["per_seed"] if "per_seed" in state else state["lanes"]  # "lanes": before the rename
        for seed_run, seed_state in zip(self.seed_runs, states, strict=True):
            seed_run.load_state_dict(seed_state)
        if self.static:
            return
        self.learner.load_from_seed_runs([seed_run.learner.network for seed_run in self.seed_runs],
                                     [seed_run.learner.optimizer.state_dict() for seed_run in self.seed_runs])
        if self.classifier is not None:
            self.classifier.load_from_seed_runs(
                [seed_run.noise_filter.classifier.net for seed_run in self.seed_runs],
                [seed_run.noise_filter.optimizer.state_dict() for seed_run in self.seed_runs])
        if self.peer is not None:
            self.peer.load_from_seed_runs(
                [seed_run.noise_filter.peer.classifier.net for seed_run in self.seed_runs],
                [seed_run.noise_filter.peer.optimizer.state_dict() for seed_run in self.seed_runs])
        self._setup_seconds += time.perf_counter() - started

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` (torch.save)."""
        torch.save(self.state_dict(), Path(path))

    def restore(self, path: str | Path) -> None:
        """Load a file written by :meth:`save` (a file this package wrote: full unpickling)."""
        self.load_state_dict(torch.load(Path(path), weights_only=False))

    def close(self) -> None:
        """Close the seeds' environments and the evaluation episodes."""
        for seed_run in self.seed_runs:
            seed_run.env.close()
        for episodes in self._eval_pool.values():
            episodes.release()
        self._eval_pool.clear()
