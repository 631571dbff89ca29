"""S seeds of one condition advancing together, their networks as one stacked computation.

A :class:`BatchedRun` holds S *lanes*, each a single-seed :class:`candere.runs.run.Run` built
exactly as it would be alone (its own environment, teacher channel, buffer, pretraining,
filter settings and the per-seed random streams of ``candere.seeding.run_generators``), and
replaces the lanes' networks by stacked ones (:mod:`candere.learners.stacked`):

* acting: one batched forward for the S current observations, then each lane draws its
  action from its own ``policy`` stream exactly as :meth:`CoachLearner.act` /
  :meth:`TamerLearner.act` would (COACH: :func:`candere.learners.coach.act_rows`, the
  arithmetic of ``Generator.choice`` vectorised over the lanes, one ``random()`` per lane);
* everything else of an environment step is the single-seed code, per lane
  (:meth:`Run._record_step`: window, channel, buffer, environment, counters), and so are
  the minibatch indices (:meth:`Run._sample_index`, each lane's own ``sample`` stream); the
  lanes' buffers store into one :class:`candere.feedback.buffer.LanesStorage`, so the S minibatches
  are gathered with one fancy index per array;
* the noise filter: one batched classifier forward ranks every lane's minibatch; the
  selection is the single-seed rule (stable argsort, ``B_c`` / ``B_n``) applied to every
  lane at once, and its metrics are computed for all lanes at once with exactly the
  single-seed values (:func:`candere.filters.noise_filter.lanes_selection_metrics`); one stacked Adam
  step trains every lane's classifier online;
* the learner: one stacked loss (the sum of the lanes' losses, each normalised by its own
  event count; padded window slots masked) and one optimiser step for all lanes;
* evaluation: every lane's evaluation episodes of both policies in lockstep
  (:mod:`candere.runs.evaluation`; CartPole's advanced in one NumPy step), one stacked forward per
  policy and step; sampled evaluation draws from each lane's own ``eval`` stream as the
  single run does.

Seed ``k`` of a batch therefore makes the same random draws as seed ``k`` alone (episode
seeds, feedback noise, minibatch indices, policy and evaluation draws); its floating-point
trajectory can drift from the single run's because batched matrix multiplies sum in another
order (so eventually an action or a filter ranking may differ). The lanes of one condition
update at the same steps (same buffer schedule) and keep the same number of events (the
filter's sizes depend on the batch size only), which the stacked update checks.

The state of a batched run is the list of its lanes' single-seed states
(:meth:`Run.state_dict` format, the stacked weights and optimiser states sliced per seed),
so save / restore / continue is bit for bit. No Ray here.

Beyond the paper (docs/beyond.md): the filters other than CANDERE's (posterior weights,
class-wise selection, Co-teaching) rank every lane's minibatch with the stacked classifier(s)
and then apply the single-seed rule lane by lane (``rank``), since their kept counts or
weights differ between lanes; the lanes' filtered batches are padded to one size with events
that count for nothing (mask all False, label 0), and each lane's loss is normalised by its own
event count. Co-teaching's second classifiers are stacked too. The references take no feedback,
so nothing is stacked: each lane runs as the single-seed run it is (bit for bit).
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
from candere.feedback.buffer import LanesBatch, LanesStorage
from candere.feedback.channel import ScriptedTeacher
from candere.filters.build import filter_metrics
from candere.filters.classifier import pretrain_stacked_classifiers
from candere.filters.coteaching import CoTeachingFilter
from candere.filters.lanes import lanes_select
from candere.filters.noise_filter import NoiseFilter, Selection, lanes_selection_metrics
from candere.learners import CoachLearner
from candere.learners.base import ROW_EXACT_WIDTH, inverse_cdf
from candere.learners.coach import act_rows
from candere.learners.stacked import StackedClassifier, StackedCoach, StackedTamer
from candere.metrics import EVAL_METRICS
from candere.runs.evaluation import lanes_lockstep_returns, make_episodes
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
        seeds: the lanes' seeds, distinct.
        teacher: the scripted teacher shared by the lanes (default: the domain's expert).
        device: where the stacked networks live: ``"cpu"`` (default), ``"cuda"``, ``"auto"``.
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
        self.lanes = [Run(dataclasses.replace(base, seed=seed), teacher=teacher, defer_pretraining=True)
                      for seed in seeds]
        self._pretrain_lanes()
        self.config = dataclasses.replace(self.lanes[0].config, seed=seeds[0])
        self.device = resolve_device(device)
        # a reference (no feedback, no update): each lane advances as its own single-seed run
        self.static = not self.lanes[0].spec.uses_feedback
        self.learner = self.classifier = self.peer = None
        shared = all(lane.encode is self.lanes[0].encode for lane in self.lanes)
        self._encoder = self.lanes[0].encode if shared else None
        """The lanes' one encoder object, or ``None`` where each lane built its own."""
        self._eval_pool: dict[tuple[int, bool], ReusedEpisodes] = {}
        """The evaluation episodes, built at the first evaluation and reused by the next."""
        if self.static:
            return
        learners = [lane.learner for lane in self.lanes]
        self.coach = isinstance(learners[0], CoachLearner)
        self.learner = (StackedCoach if self.coach else StackedTamer)(learners, self.device)
        filters = [lane.noise_filter for lane in self.lanes]
        self.classifier = (StackedClassifier(filters, self.device)
                           if isinstance(filters[0], NoiseFilter) else None)
        # a filter beyond the paper's: its selection rule applied lane by lane (_update_per_lane)
        self.per_lane = isinstance(filters[0], NoiseFilter) and type(filters[0]) is not NoiseFilter
        if self.per_lane and filters[0].online:
            raise ValueError(f"seed-batched runs do not support online training of the "
                             f"{self.lanes[0].spec.selection} filter (its lanes keep batches of "
                             "different sizes); use one seed per trial")
        if isinstance(filters[0], CoTeachingFilter):
            self.peer = StackedClassifier([f.peer for f in filters], self.device)
        self._policy_rngs = [lane.rngs["policy"] for lane in self.lanes]
        self.storage = LanesStorage([lane.buffer for lane in self.lanes])
        self._clock = WindowStats()
        """The batch's seconds per part since the last report (the lanes' own stay unused)."""
        self._setup_seconds = time.perf_counter() - built

    def _pretrain_lanes(self) -> None:
        """Pretrain the lanes' classifiers that :class:`Run` left to the batch, stacked
        (:func:`candere.filters.classifier.pretrain_stacked_classifiers`)."""
        pending = [lane.pending_pretraining for lane in self.lanes]
        if pending[0] is None:
            return
        recipe = pending[0].recipe
        histories = pretrain_stacked_classifiers(
            [p.classifier for p in pending], np.stack([p.inputs for p in pending]),
            np.stack([p.actions for p in pending]), np.stack([p.labels for p in pending]),
            [lane.rngs["pretrain"] for lane in self.lanes], **recipe)
        for lane, history in zip(self.lanes, histories, strict=True):
            lane.pretrain_losses, lane.pending_pretraining = history, None

    @property
    def steps(self) -> int:
        """Environment steps taken (every lane takes the same)."""
        return self.lanes[0].steps

    @property
    def done(self) -> bool:
        """:attr:`Run.done` (every lane has the same plan)."""
        return self.lanes[0].done

    def next_report(self, every: int) -> int:
        """:meth:`Run.next_report`."""
        return self.lanes[0].next_report(every)

    # --- environment loop ------------------------------------------------------------------

    def _outputs_to_policy(self, outputs: np.ndarray) -> np.ndarray:
        """Behaviour-policy probabilities ``(S, n, A)`` from network outputs ``(S, n, A)``."""
        if self.coach:
            return torch.softmax(torch.as_tensor(outputs), dim=-1).numpy()
        return np.stack([lane.learner.probabilities_from_values(out)
                         for lane, out in zip(self.lanes, outputs, strict=True)])

    def _encode(self, obs: np.ndarray) -> np.ndarray:
        """The learner inputs ``(S, ..., in)`` of the lanes' raw observations ``(S, ..., obs_dim)``:
        one call of the lanes' shared encoder (the same frozen map for every seed of a domain),
        or each lane's own encoder on its rows where the lanes built their own."""
        if self._encoder is None:
            return np.stack([lane.encode(o) for lane, o in zip(self.lanes, obs, strict=True)])
        flat = obs.reshape(-1, obs.shape[-1])
        return np.asarray(self._encoder(flat), dtype=np.float32).reshape(*obs.shape[:-1], -1)

    def _env_step(self) -> None:
        start = time.perf_counter()
        inputs = self._encode(np.stack([lane.obs for lane in self.lanes]))  # (S, in)
        outputs = self.learner.outputs(inputs[:, None])[:, 0]  # (S, A)
        if self.coach:
            probs = torch.softmax(torch.as_tensor(outputs), dim=-1).numpy()
            actions, log_probs = act_rows(probs, self._policy_rngs)
            chosen = zip(actions.tolist(), log_probs.tolist(), strict=True)
        else:
            chosen = (lane.learner.act_from_values(outputs[k], lane.rngs["policy"])
                      for k, lane in enumerate(self.lanes))
        experts = [None] * len(self.lanes)
        if self.lanes[0].channel.asks_now:  # every lane's channel asks at the same steps
            observations = np.stack([lane.obs for lane in self.lanes])
            experts = np.asarray(self.lanes[0].teacher.act(observations)).tolist()
        due = [lane._record_step(inputs[k], action, log_prob, experts[k])
               for k, (lane, (action, log_prob)) in enumerate(zip(self.lanes, chosen, strict=True))]
        self._clock.lap("env", start)
        if any(due):
            if not all(due):
                raise RuntimeError("the lanes of a batched run must start updating at the same step")
            self._update(inputs)

    def _update(self, current_obs: np.ndarray) -> None:
        """One minibatch update of every lane (see :meth:`Run._update`)."""
        lap, clock = self._clock.lap, time.perf_counter()
        index = np.stack([lane._sample_index() for lane in self.lanes])  # (S, m) into each buffer
        states, actions, stored = self.storage.queried(index)
        if self.per_lane:
            self._update_per_lane(index, states, actions, stored, current_obs)
            lap("update", clock)
            return
        clock = lap("update", clock)
        clean, flipped, labels, predicted = lanes_select(
            self.classifier, [lane.noise_filter for lane in self.lanes], states, actions, stored)
        clock = lap("filter", clock)
        kept = np.concatenate([clean, flipped], axis=1)  # (S, k) into each minibatch
        filtered = self.storage.batch(np.take_along_axis(index, kept, axis=1), labels)
        clock = lap("update", clock)
        metrics = lanes_selection_metrics(clean, flipped, labels, predicted, stored,
                                          self.storage.truth(index))
        clock = lap("filter", clock)
        result = self.learner.update(filtered, current_obs)
        clock = lap("update", clock)
        if self.lanes[0].noise_filter.online and kept.shape[1] > 0:
            # B_c comes first in every filtered batch; "clean" trains on it alone (Run._update)
            n = kept.shape[1] if self.config.classifier_online_data == "filtered" else clean.shape[1]
            self.classifier.train_online(np.ascontiguousarray(filtered.states[:, :n, -1]),
                                         np.ascontiguousarray(filtered.actions[:, :n, -1]),
                                         np.ascontiguousarray(filtered.labels[:, :n]))
            clock = lap("filter", clock)
        for k, lane in enumerate(self.lanes):
            lane._count_update(metrics[k], result.loss[k], result.entropy[k])
        lap("update", clock)

    def _update_per_lane(self, index: np.ndarray, states: np.ndarray, actions: np.ndarray,
                         stored: np.ndarray, current_obs: np.ndarray) -> None:
        """:meth:`_update` for the filters beyond the paper's: the stacked classifier(s) rank
        the lanes' minibatches ``index`` ``(S, m)`` (queried ``states`` ``(S, m, in)``,
        ``actions`` and ``stored`` labels ``(S, m)``); each lane's filter chooses with its own
        rule (``rank``); the padded filtered batches train the stacked learner; Co-teaching's
        stacked classifiers cross-train."""
        s = len(self.lanes)
        losses, classes = self.classifier.losses(states, actions, stored)  # (S, m) each
        if self.peer is not None:
            losses = np.stack([losses, self.peer.losses(states, actions, stored)[0]], axis=1)
        predicted = np.where(classes == 1, 1, -1)
        selections = [lane.noise_filter.rank(losses[k], stored[k], predicted[k])
                      for k, lane in enumerate(self.lanes)]
        filtered = self._padded_batch(index, selections)
        truth = self.storage.truth(index)
        metrics = [filter_metrics(lane.noise_filter, selections[k], stored[k], truth[k])
                   for k, lane in enumerate(self.lanes)]
        result = self.learner.update(filtered, current_obs)
        if self.peer is not None:
            if self.lanes[0].noise_filter.cross_training:
                rows = np.arange(s)[:, None]
                mine = np.stack([sel.peers[0] for sel in selections])
                theirs = np.stack([sel.peers[1] for sel in selections])
                self.classifier.train_online(states[rows, theirs], actions[rows, theirs],
                                             stored[rows, theirs])
                self.peer.train_online(states[rows, mine], actions[rows, mine], stored[rows, mine])
            for lane in self.lanes:
                lane.noise_filter.count_update()
        for k, lane in enumerate(self.lanes):
            lane._count_update(metrics[k], result.loss[k], result.entropy[k])

    def _padded_batch(self, index: np.ndarray, selections: list[Selection]) -> LanesBatch:
        """The lanes' filtered batches (events ``index[k, sel.index]`` with ``sel.labels``) as
        one :class:`LanesBatch` of the largest kept count; shorter lanes are padded with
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
        """Every lane's :meth:`Run.episode_returns`: ``{policy: (S, eval_episodes)}``, every
        policy's and lane's episodes in lockstep (:func:`candere.runs.evaluation.lanes_lockstep_returns`),
        one stacked forward per policy and time step over every lane's episodes."""
        lanes = self.lanes

        def act(policy: str, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
            inputs = self._encode(obs)
            outputs = self.learner.outputs(inputs)  # (S, E, A): every row, live or not
            if policy == "greedy":
                return outputs.argmax(axis=-1)[live]
            probs = self._outputs_to_policy(outputs)
            if probs.shape[-1] >= ROW_EXACT_WIDTH:  # lane by lane, as the rows' sums may differ
                return np.concatenate([lane.learner.sample_from_probabilities(p[m], lane.rngs["eval"])
                                       for lane, p, m in zip(lanes, probs, live, strict=True) if m.any()])
            draws = np.concatenate([lane.rngs["eval"].random(int(n))  # each lane's stream, as alone
                                    for lane, n in zip(lanes, live.sum(axis=1), strict=True) if n])
            return inverse_cdf(probs[live], draws)  # (n_live, A), lane-major

        n = len(policies) * len(lanes) * len(lanes[0].eval_seeds)
        key = (n, vector)
        if key not in self._eval_pool:
            self._eval_pool[key] = ReusedEpisodes(make_episodes(lanes[0].domain, n, vector))
        return lanes_lockstep_returns(self._eval_pool[key], [lane.eval_seeds for lane in lanes],
                                      policies, act)

    def evaluate(self) -> list[dict[str, float]]:
        """Every lane's :meth:`Run.evaluate` (greedy and sampled), batched."""
        if self.static:
            return [lane.evaluate() for lane in self.lanes]
        by_policy = self.episode_returns()
        out = []
        for k, lane in enumerate(self.lanes):
            returns = by_policy[lane.config.eval_policy][k]
            success = lane.domain.success_return
            lane.last_eval = {
                "eval/return_mean": float(returns.mean()),
                "eval/return_std": float(returns.std()),
                "eval/success_rate": float(np.mean(returns >= success)) if success is not None else NAN,
                "eval/greedy_return_mean": float(by_policy["greedy"][k].mean()),
                "eval/sampled_return_mean": float(by_policy["sample"][k].mean()),
            }
            assert set(lane.last_eval) == set(EVAL_METRICS)
            out.append(lane.last_eval)
        return out

    # --- reporting -------------------------------------------------------------------------

    def advance(self, n_steps: int) -> list[dict[str, float]]:
        """Take ``n_steps`` environment steps in every lane; each lane's metrics, in seed order
        (the keys of :meth:`Run.advance`; ``time/steps_per_second`` is per seed, the other
        ``time/*`` values are each seed's share of the batch's seconds: divided by S)."""
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        if self.static:
            return [lane.advance(n_steps) for lane in self.lanes]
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
        reports = [lane._report(n_steps) for lane in self.lanes]
        share = 1.0 / len(self.lanes)
        times = {**self._clock.time_metrics(elapsed, share),
                 "time/setup_seconds": self._setup_seconds * share}
        self._setup_seconds = 0.0
        times["time/report_seconds"] = (time.perf_counter() - reported) * share
        for report in reports:
            report.update(times)
            report["time/steps_per_second"] = n_steps / elapsed if elapsed > 0 else NAN
        return reports

    # --- state -----------------------------------------------------------------------------

    def sync_lanes(self) -> None:
        """Write the stacked networks into the lanes' own networks."""
        for stacked in (self.learner, self.classifier, self.peer):
            if stacked is not None:
                stacked.sync_lanes()

    def state_dict(self) -> dict:
        """``{"seeds", "lanes"}``: each lane's state in :meth:`Run.state_dict` format."""
        if self.static:
            return {"seeds": list(self.seeds), "lanes": [lane.state_dict() for lane in self.lanes]}
        self.sync_lanes()
        learner_opt = self.learner.lane_states()
        filter_opt = self.classifier.lane_states() if self.classifier is not None else None
        peer_opt = self.peer.lane_states() if self.peer is not None else None
        lanes = []
        for k, lane in enumerate(self.lanes):
            state = lane.state_dict()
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
            lanes.append(state)
        return {"seeds": list(self.seeds), "lanes": lanes}

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned into a batched run of the same config and
        seeds."""
        if list(state["seeds"]) != self.seeds:
            raise ValueError(f"the saved state holds seeds {state['seeds']}, this run {self.seeds}")
        started = time.perf_counter()
        for lane, lane_state in zip(self.lanes, state["lanes"], strict=True):
            lane.load_state_dict(lane_state)
        if self.static:
            return
        self.learner.load_from_lanes([lane.learner.network for lane in self.lanes],
                                     [lane.learner.optimizer.state_dict() for lane in self.lanes])
        if self.classifier is not None:
            self.classifier.load_from_lanes(
                [lane.noise_filter.classifier.net for lane in self.lanes],
                [lane.noise_filter.optimizer.state_dict() for lane in self.lanes])
        if self.peer is not None:
            self.peer.load_from_lanes(
                [lane.noise_filter.peer.classifier.net for lane in self.lanes],
                [lane.noise_filter.peer.optimizer.state_dict() for lane in self.lanes])
        self._setup_seconds += time.perf_counter() - started

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` (torch.save)."""
        torch.save(self.state_dict(), Path(path))

    def restore(self, path: str | Path) -> None:
        """Load a file written by :meth:`save` (a file this package wrote: full unpickling)."""
        self.load_state_dict(torch.load(Path(path), weights_only=False))

    def close(self) -> None:
        """Close the lanes' environments and the evaluation episodes."""
        for lane in self.lanes:
            lane.env.close()
        for episodes in self._eval_pool.values():
            episodes.release()
        self._eval_pool.clear()
