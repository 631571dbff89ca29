"""One run: domain, teacher, feedback channel, buffer, noise filter and learner, wired.

:class:`Run` advances by a given number of environment steps and returns a flat dict of
the metrics of :mod:`candere.metrics`. Its whole state saves and restores, so a restored
run continues exactly as one that never stopped (``state_dict`` / ``load_state_dict``,
``save`` / ``restore``). No Ray here: the Tune trainable is a thin adapter over this class.

Per environment step (Algorithm 1): the agent samples an action from its policy; the
feedback channel may label the (state, action) pair; a labelled event enters the buffer with
its eligibility window; once the buffer holds ``min_buffer`` events, one minibatch is
sampled, filtered (CANDERE) and used for one learner update and, with online training, one
classifier update. After the budget is spent, updates go on from the buffer.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from candere.algorithms import get_algorithm
from candere.config import ESTIMATE, EVAL_POLICIES, RunConfig
from candere.environments.domains import get_domain
from candere.feedback.buffer import FeedbackBuffer
from candere.feedback.channel import FeedbackChannel, FeedbackSource, ScriptedTeacher
from candere.feedback.datasets import build_pretraining_dataset
from candere.feedback.noise_setup import build_noise_model
from candere.filters.build import build_filter, filter_metrics
from candere.filters.classifier import FeedbackClassifier, pretrain_classifier
from candere.filters.noise_estimate import NoiseRateEstimator, cross_validated_accuracy
from candere.filters.noise_filter import NoiseFilter, PassThroughFilter
from candere.learners.build import build_learner
from candere.learners.references import ClassifierPolicy, behaviour_clone
from candere.metrics import EVAL_METRICS, FILTER_METRICS
from candere.runs.evaluation import lockstep_returns, make_episodes
from candere.runs.heap import release_freed_heap
from candere.runs.window import NAN, WindowStats
from candere.seeding import run_generators


class PendingPretraining(NamedTuple):
    """A classifier's pretraining left to the caller (``Run(defer_pretraining=True)``)."""

    classifier: FeedbackClassifier
    inputs: np.ndarray
    """``(n, input_dim)``: the pairs' states as the classifier sees them."""
    actions: np.ndarray
    """``(n,)``."""
    labels: np.ndarray
    """``(n,)`` in {-1, +1}."""
    recipe: dict
    """Keyword arguments of :func:`candere.filters.classifier.pretrain_classifier`."""


class Run:
    """A learning run that advances step by step and reports metrics.

    Args:
        config: the run's settings (defaults resolved here).
        teacher: the scripted teacher; default: the committed expert of the domain.
        source: a teacher that decides itself when to label (:class:`candere.feedback.channel.FeedbackSource`,
            e.g. a person at the page of ``candere.teach``); ``teacher`` then gives reference
            labels only. Default: the record of ``config.teacher_record`` if set, else none.
        defer_pretraining: leave the noise filter's classifier untrained and keep its
            pretraining in :attr:`pending_pretraining` (the pairs, as the classifier sees them,
            and the recipe), for a caller that pretrains the classifiers of several seeds at
            once (:class:`candere.runs.batched.BatchedRun`); the ``pretrain`` stream is then
            drawn from in the same order as when the run pretrains itself. Only for the
            filters with one classifier and an assumed noise rate; otherwise ignored.
    """

    def __init__(self, config: RunConfig, teacher: ScriptedTeacher | None = None,
                 source: FeedbackSource | None = None, defer_pretraining: bool = False):
        from candere.teachers import Teacher
        from candere.teachers.features import learner_encoder

        built = time.perf_counter()
        self.config = config = config.resolved()
        self.spec = get_algorithm(config.algorithm)
        self.domain = domain = get_domain(config.domain)
        self.teacher = teacher if teacher is not None else Teacher.load(config.domain)
        self.rngs = rngs = run_generators(config.seed)
        learner_input = domain.learner_input(config.observation)
        # The frozen map from raw observations to the learner's (and classifier's) input; the
        # teacher and the environment keep the raw observation.
        self.encode = learner_encoder(learner_input)

        torch_seed = int(rngs["torch"].integers(2**63 - 1))
        with torch.random.fork_rng():
            torch.manual_seed(torch_seed)
            self.learner = build_learner(config, domain, learner_input.dim)
            classifier = FeedbackClassifier(learner_input.dim, domain.n_actions, config.classifier_hidden)
            peer = (FeedbackClassifier(learner_input.dim, domain.n_actions, config.classifier_hidden)
                    if self.spec.selection == "co_teaching" else None)

        noise = build_noise_model(config, domain, self.teacher, rngs["noise"])
        clean_first = 0
        if self.spec.clean_start:
            per_state = domain.n_actions if config.clean_start_unit == "pairs" else 1
            clean_first = config.pretrain_size * per_state
        if source is None and config.teacher_record is not None:
            from candere.teachers.record import RecordedTeacher

            source = RecordedTeacher.load(config.teacher_record, domain)
        budget = config.budget if self.spec.uses_feedback else 0  # a reference asks nothing
        clean_flip = config.pretrain_noise if config.clean_start_noise == "pretrain" else 0.0
        self.channel = FeedbackChannel(
            self.teacher, noise, rngs["channel"], config.frequency, budget, clean_first, source,
            clean_flip,
        )
        self.buffer = FeedbackBuffer(config.buffer_capacity, config.window, learner_input.dim)

        self.noise_filter: NoiseFilter | PassThroughFilter = PassThroughFilter()
        self.pretrain_losses: list[float] = []
        self.pending_pretraining: PendingPretraining | None = None
        if self.spec.uses_pretraining:
            dataset = build_pretraining_dataset(
                domain, self.teacher, config.pretrain_size, rngs["pretrain"], config.pretrain_noise,
                config.pretrain_sampler,
            )
            pair_inputs = self.encode(dataset.states)
            if self.spec.preload:
                self.buffer.add_pairs(pair_inputs, dataset.actions, dataset.labels,
                                      dataset.true_labels, domain.n_actions)
            recipe = {"epochs": config.classifier_pretrain_epochs, "lr": config.classifier_pretrain_lr,
                      "batch_size": config.classifier_pretrain_batch}
            if self.spec.reference == "cloning":
                self.pretrain_losses = behaviour_clone(self.learner.network, pair_inputs, dataset.actions,
                                                       dataset.labels, rngs["pretrain"], **recipe)
            defer = (defer_pretraining and self.spec.noise_filter and peer is None
                     and config.assumed_noise != ESTIMATE and self.spec.reference is None)
            if defer:
                self.pending_pretraining = PendingPretraining(
                    classifier, pair_inputs, dataset.actions, dataset.labels,
                    {**recipe, "loss": config.pretrain_loss, "focal_gamma": config.focal_gamma})
            elif self.spec.noise_filter or self.spec.reference == "classifier":
                self.pretrain_losses = pretrain_classifier(
                    classifier, pair_inputs, dataset.actions, dataset.labels, rngs["pretrain"],
                    **recipe, loss=config.pretrain_loss, focal_gamma=config.focal_gamma,
                )
            if self.spec.reference == "classifier":
                self.learner = ClassifierPolicy(classifier)
            if self.spec.noise_filter:
                assumed = config.assumed_noise if config.assumed_noise is not None else noise.mean_rate
                if assumed == ESTIMATE:
                    assumed = self._noise_estimator(dataset, pair_inputs, learner_input.dim)
                if peer is not None:
                    pretrain_classifier(peer, pair_inputs, dataset.actions, dataset.labels,
                                        rngs["pretrain"], **recipe, loss=config.pretrain_loss,
                                        focal_gamma=config.focal_gamma)
                self.noise_filter = build_filter(config, classifier, assumed, peer)

        self.eval_seeds = [int(s) for s in rngs["eval"].integers(2**31 - 1, size=config.eval_episodes)]
        self.env = domain.make_env()
        self.steps = 0
        self.episodes = 0
        self.updates = 0
        self.labels_wrong = 0
        self.labels_positive = 0
        self.last_eval = {key: NAN for key in EVAL_METRICS}
        self._stats = WindowStats()
        self._start_episode()
        self._setup_seconds = time.perf_counter() - built
        """Seconds of building (or restoring) not yet reported (``time/setup_seconds``)."""

    def _noise_estimator(self, dataset, pair_inputs: np.ndarray, input_dim: int) -> NoiseRateEstimator:
        """The online noise-rate estimator, with the classifier recipe's cross-validated accuracy
        (on the pretraining pairs as the classifier sees them: ``pair_inputs`` ``(n, input_dim)``)."""
        config, domain = self.config, self.domain
        rng = self.rngs["estimate"]
        with torch.random.fork_rng():
            torch.manual_seed(int(rng.integers(2**63 - 1)))
            accuracy = cross_validated_accuracy(
                lambda: FeedbackClassifier(input_dim, domain.n_actions, config.classifier_hidden),
                pair_inputs, dataset.actions, dataset.labels, rng,
                epochs=config.classifier_pretrain_epochs, lr=config.classifier_pretrain_lr,
                batch_size=config.classifier_pretrain_batch, loss=config.pretrain_loss,
                focal_gamma=config.focal_gamma,
            )
        return NoiseRateEstimator(accuracy)

    # --- environment loop ------------------------------------------------------------------

    def _start_episode(self) -> None:
        self.episode_seed = int(self.rngs["env"].integers(2**31 - 1))
        self.obs, _ = self.env.reset(seed=self.episode_seed)
        self.episode_actions: list[int] = []
        self.episode_return = 0.0
        self.window: deque = deque(maxlen=self.config.window)

    def _env_step(self) -> None:
        start = time.perf_counter()
        learner_obs = self.encode(self.obs)
        action, log_prob = self.learner.act(learner_obs, self.rngs["policy"])
        due = self._record_step(learner_obs, action, log_prob)
        self._stats.lap("env", start)
        if due:
            self._update(learner_obs)

    def _record_step(self, learner_obs: np.ndarray, action: int, log_prob: float,
                     expert_action: int | None = None) -> bool:
        """Everything of an environment step after the agent has chosen ``action``: the window,
        the feedback channel, the buffer, the environment, the episode counters. Returns whether
        a minibatch update is due (shared with :class:`candere.runs.batched.BatchedRun`, which
        may pass the teacher's action on this step: :meth:`FeedbackChannel.step`)."""
        obs = self.obs
        self.window.append((learner_obs, action, log_prob))
        feedback = self.channel.step(obs, action, expert_action)
        if feedback is not None:
            states, actions, log_probs = zip(*self.window, strict=True)
            self.buffer.add(np.stack(states), np.array(actions), np.array(log_probs, dtype=np.float32),
                            feedback.noisy_label, feedback.true_label)
            self.labels_wrong += feedback.noisy_label != feedback.true_label
            self.labels_positive += feedback.noisy_label > 0
            self.noise_filter.observe_labels(learner_obs[None], np.array([action]),
                                             np.array([feedback.noisy_label]))
        self.obs, reward, terminated, truncated, _ = self.env.step(action)
        self.episode_actions.append(action)
        self.episode_return += float(reward)
        self.steps += 1
        if terminated or truncated:
            self.episodes += 1
            self._stats.add({"train/episode_return_mean": self.episode_return})
            self._start_episode()
        return len(self.buffer) >= self.config.min_buffer

    def _sample_index(self) -> np.ndarray:
        """The buffer indices ``(m,)`` of the next minibatch (the ``sample`` stream's draw)."""
        return self.buffer.sample_indices(self.config.events_per_batch, self.rngs["sample"])

    def _sample_batch(self):
        """The next minibatch of the buffer and its ground truth (for metrics only)."""
        index = self._sample_index()
        return self.buffer.batch(index), self.buffer.truth(index)

    def _update(self, current_obs: np.ndarray) -> None:
        """One minibatch update; ``current_obs`` is the learner input of the state just acted on
        (Deep COACH's entropy bonus at the current state)."""
        lap, clock = self._stats.lap, time.perf_counter()
        batch, truth = self._sample_batch()  # truth: metrics only, never passed to filter or learner
        stored = batch.labels
        clock = lap("update", clock)
        queried = (batch.queried_states, batch.queried_actions)
        selection = self.noise_filter.select(*queried, stored)
        clock = lap("filter", clock)
        batch = batch.subset(selection.index).with_labels(selection.labels)
        clock = lap("update", clock)
        metrics = filter_metrics(self.noise_filter, selection, stored, truth)
        clock = lap("filter", clock)
        result = self.learner.update(batch, current_obs)
        clock = lap("update", clock)
        if self.noise_filter.online:
            online = batch if self.config.classifier_online_data == "filtered" else \
                batch.subset(np.arange(len(selection.clean)))  # B_c comes first in the batch
            self.noise_filter.train_online(online.queried_states, online.queried_actions, online.labels)
            clock = lap("filter", clock)
        self.noise_filter.after_update(*queried, stored, selection)
        self._count_update(metrics, result.loss, result.entropy)
        lap("update", clock)

    def _count_update(self, metrics: dict, loss: float, entropy: float) -> None:
        """Add one update's ``filter/*`` metrics and its learner loss and entropy to the window."""
        self.updates += 1
        metrics["learner/loss"] = float(loss)
        metrics["learner/entropy"] = float(entropy)
        self._stats.add(metrics)

    # --- evaluation ------------------------------------------------------------------------

    def episode_returns(self, policies: tuple[str, ...] = EVAL_POLICIES, vector: bool = True
                        ) -> dict[str, np.ndarray]:
        """Returns ``{policy: (eval_episodes,)}`` of the frozen policy acting ``greedy`` or by
        ``sample``, on fresh episodes, one per evaluation seed, all in lockstep
        (:func:`candere.runs.evaluation.lockstep_returns`; ``vector``: the domain's NumPy episodes
        where it has them). Sampling draws from the run's evaluation stream (saved and
        restored with the run)."""
        def act(policy: str, obs: np.ndarray) -> np.ndarray:
            inputs = self.encode(obs)
            if policy == "greedy":
                return self.learner.greedy(inputs)
            return self.learner.sample(inputs, self.rngs["eval"])

        episodes = make_episodes(self.domain, len(policies) * len(self.eval_seeds), vector)
        return lockstep_returns(episodes, self.eval_seeds, policies, act)

    def _episode_returns(self, policy: str) -> np.ndarray:
        """Returns ``(eval_episodes,)`` of one policy (:meth:`episode_returns`)."""
        return self.episode_returns((policy,))[policy]

    def evaluate(self) -> dict[str, float]:
        """Evaluate the frozen policy both greedily and sampled; ``eval/return_mean`` (and its
        std and success rate) are those of the configured ``eval_policy``."""
        by_policy = self.episode_returns()
        returns = by_policy[self.config.eval_policy]
        success = self.domain.success_return
        self.last_eval = {
            "eval/return_mean": float(returns.mean()),
            "eval/return_std": float(returns.std()),
            "eval/success_rate": float(np.mean(returns >= success)) if success is not None else NAN,
            "eval/greedy_return_mean": float(by_policy["greedy"].mean()),
            "eval/sampled_return_mean": float(by_policy["sample"].mean()),
        }
        release_freed_heap()
        return self.last_eval

    # --- reporting -------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """Whether the run has taken its planned ``config.steps``: every runner stops here."""
        return self.steps >= self.config.steps

    def next_report(self, every: int) -> int:
        """Steps to advance for the next report: ``every``, fewer to stop at ``config.steps``
        (at least 1, so a finished run asked to go on takes one more step)."""
        return max(1, min(every, self.config.steps - self.steps))

    def advance(self, n_steps: int, on_step: Callable[[int], None] | None = None) -> dict[str, float]:
        """Take ``n_steps`` environment steps; metrics of this window (keys: candere.metrics).

        The frozen policy is evaluated whenever the step count reaches a multiple of
        ``eval_every``; the ``eval/*`` values are those of the latest evaluation.
        ``on_step``, if given, is called with the run's step count after each environment
        step (and its evaluation, if one was due): a progress display's hook.
        """
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        for _ in range(n_steps):
            self._env_step()
            if self.steps % self.config.eval_every == 0:
                start = time.perf_counter()
                self.evaluate()
                self._stats.lap("eval", start)
            if on_step is not None:
                on_step(self.steps)
        return self._report(n_steps)

    def _report(self, n_steps: int) -> dict[str, float]:
        """This window's metrics (keys: candere.metrics); starts the next window."""
        started = time.perf_counter()
        stats, self._stats = self._stats, WindowStats()
        elapsed = started - stats.started
        used = self.channel.used
        remaining = self.channel.remaining
        metrics = {
            "env/steps": self.steps,
            "env/episodes": self.episodes,
            "train/episode_return_mean": stats.mean("train/episode_return_mean"),
            **self.last_eval,
            "feedback/used": used,
            "feedback/remaining": -1 if remaining is None else remaining,
            "feedback/wrong_share": self.labels_wrong / used if used else NAN,
            "feedback/positive_share": self.labels_positive / used if used else NAN,
            "buffer/size": len(self.buffer),
            "learner/updates": self.updates,
            "learner/loss": stats.mean("learner/loss"),
            "learner/entropy": stats.mean("learner/entropy"),
            "feedback/record_mismatches": getattr(self.channel.source, "mismatches", NAN),
        }
        for key in FILTER_METRICS:
            metrics[key] = stats.mean(key)
        metrics["time/steps_per_second"] = n_steps / elapsed if elapsed > 0 else NAN
        metrics.update(stats.time_metrics(elapsed))
        metrics["time/setup_seconds"], self._setup_seconds = self._setup_seconds, 0.0
        metrics["time/report_seconds"] = time.perf_counter() - started
        return metrics

    # --- state -----------------------------------------------------------------------------

    def state_dict(self) -> dict:
        """Networks, optimisers, buffer, every generator, counters, and the open episode."""
        return {
            "config": self.config.to_dict(),
            "learner": self.learner.state_dict(),
            "filter": self.noise_filter.state_dict(),
            "buffer": self.buffer.state_dict(),
            "channel": self.channel.state_dict(),
            "rngs": {name: rng.bit_generator.state for name, rng in self.rngs.items()},
            "counters": {"steps": self.steps, "episodes": self.episodes, "updates": self.updates,
                         "labels_wrong": self.labels_wrong, "labels_positive": self.labels_positive},
            "last_eval": dict(self.last_eval),
            "episode": {"seed": self.episode_seed, "actions": list(self.episode_actions),
                        "return": self.episode_return, "obs": self.obs.copy(),
                        "window": list(self.window)},
            "stats": {"sums": dict(self._stats.sums), "counts": dict(self._stats.counts)},
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned into a run built from the same config.

        The open episode's environment state is rebuilt by resetting with the episode's seed
        and replaying its actions (the domains are deterministic given the seed).
        """
        started = time.perf_counter()
        if state["config"] != self.config.to_dict():
            raise ValueError("the saved state belongs to a run with a different config")
        self.learner.load_state_dict(state["learner"])
        self.noise_filter.load_state_dict(state["filter"])
        self.buffer.load_state_dict(state["buffer"])
        self.channel.load_state_dict(state["channel"])
        for name, rng_state in state["rngs"].items():
            self.rngs[name].bit_generator.state = rng_state
        for name, value in state["counters"].items():
            setattr(self, name, value)
        self.last_eval = dict(state["last_eval"])
        episode = state["episode"]
        self.episode_seed = episode["seed"]
        obs, _ = self.env.reset(seed=self.episode_seed)
        for action in episode["actions"]:
            obs, *_ = self.env.step(action)
        if not np.array_equal(obs, episode["obs"]):
            raise RuntimeError("replaying the open episode did not reproduce its observation")
        self.obs = obs
        self.episode_actions = list(episode["actions"])
        self.episode_return = episode["return"]
        self.window = deque(episode["window"], maxlen=self.config.window)
        self._stats = WindowStats()
        self._stats.sums, self._stats.counts = dict(state["stats"]["sums"]), dict(state["stats"]["counts"])
        self._setup_seconds += time.perf_counter() - started

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` (torch.save)."""
        torch.save(self.state_dict(), Path(path))

    def restore(self, path: str | Path) -> None:
        """Load a file written by :meth:`save` (a file this package wrote: full unpickling)."""
        self.load_state_dict(torch.load(Path(path), weights_only=False))

