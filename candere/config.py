"""The configuration of one run: a frozen dataclass, built from a plain dict (Tune's config).

Fields left at ``None`` take the per-domain value of the paper's appendix tables
(:data:`DOMAIN_HYPERPARAMETERS`) when the run is built (:meth:`RunConfig.resolved`). A key
that is not a field, or a value out of range, fails here with a clear message, before any
work starts.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

from candere.algorithms import get_algorithm
from candere.domains import check_sampler, domain_names, get_domain
from candere.feedback import check_budget
from candere.noise import NOISE_KINDS

DOMAIN_HYPERPARAMETERS: dict[str, dict] = {
    # Appendix "COACH Hyperparameters" tables. Pretraining sizes are the summary table's for
    # DoorKey and LunarLander; CartPole's 30 is the size of the paper's budget study.
    "cartpole": {"budget": 1000, "pretrain_size": 30, "classifier_online_lr": 0.01,
                 "relabel_rate": 0.6, "pretrain_loss": "cross_entropy"},
    "doorkey": {"budget": 500, "pretrain_size": 12, "classifier_online_lr": 0.001,
                "relabel_rate": 0.8, "pretrain_loss": "focal"},
    "lunarlander": {"budget": 5000, "pretrain_size": 150, "classifier_online_lr": 0.001,
                    "relabel_rate": 0.6, "pretrain_loss": "focal"},
}

DOMAIN_DEFAULT = "default"
"""``budget`` value meaning the domain's budget of the appendix tables (``None`` is unlimited)."""
ESTIMATE = "estimate"
"""``assumed_noise`` value: the filter estimates the noise rate online instead of being told it."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one run (one curve of one seed)."""

    domain: str = "cartpole"
    """Registered domain name (``candere.domains.domain_names()``)."""
    algorithm: str = "candere_coach"
    """One of ``candere.algorithms.ALGORITHMS``."""
    noise: float = 0.3
    """Feedback noise rate p in [0, 0.5): each label is flipped with probability p."""
    noise_model: str = "symmetric"
    """``symmetric`` (the paper's), ``asymmetric`` or ``state_dependent``."""
    noise_negative: float | None = None
    """Asymmetric noise only: flip rate of -1 labels (``noise`` is then the +1 rate)."""
    assumed_noise: float | str | None = None
    """Noise rate the filter assumes (remember rate 1 - p); default: the true mean rate;
    ``"estimate"``: estimated online (``candere.noise_estimate``, ``filter/estimated_noise``)."""
    budget: int | str | None = DOMAIN_DEFAULT
    """Maximum number of labels; ``None``: unlimited; ``"default"``: the domain's budget."""
    frequency: int = 10
    """The teacher is queried every ``frequency``-th environment step."""
    pretrain_size: int | None = None
    """States in the pretraining dataset (each labelled for every action); 0 = none."""
    pretrain_noise: float = 0.0
    """Label-noise rate of the pretraining dataset (paper's noisy-pretraining study)."""
    pretrain_sampler: str = "appendix"
    """Pretraining-state distribution: ``appendix`` (the paper's, per domain) or a name of
    ``candere.domains.STATE_SAMPLERS`` (``mixed_policy``, ``uniform_box``)."""
    seed: int = 0
    """Seed of every random draw of the run."""
    steps: int = 30_000
    """Planned environment steps (the CLI and the Tune trainable stop here)."""

    actor_hidden: tuple[int, ...] = (1024, 1024)
    """Hidden widths of the COACH actor / TAMER H-model (paper: 2 x 1024, ReLU)."""
    actor_lr: float = 5e-5
    """Adam learning rate of the actor / H-model."""
    batch_size: int = 256
    """Feedback events per minibatch update."""
    min_buffer: int | None = None
    """Updates start once the buffer holds this many events; ``None``: ``batch_size``."""
    window: int = 10
    """Eligibility window (steps before and including the queried step)."""
    trace_decay: float = 0.35
    """Eligibility trace decay lambda."""
    buffer_capacity: int = 20_000
    """Feedback events kept (FIFO)."""

    classifier_hidden: tuple[int, ...] = (64, 64)
    classifier_pretrain_epochs: int = 100
    classifier_pretrain_lr: float = 1e-3
    classifier_pretrain_batch: int = 8
    """Minibatch size of pretraining (see docs/reading.md for why not full-batch)."""
    classifier_online_lr: float | None = None
    """Adam learning rate of online training; ``None``: the domain's (0.01 / 0.001)."""
    pretrain_loss: str | None = None
    """``cross_entropy`` or ``focal``; ``None``: the domain's (CartPole CE, others focal)."""
    focal_gamma: float = 2.0
    relabel_rate: float | None = None
    """Active relabelling rate R'; ``None``: the domain's (0.6, DoorKey 0.8)."""

    tamer_epsilon: float = 0.1
    """Deep TAMER: probability of a uniformly random action during training."""

    eval_every: int = 1000
    """Environment steps between evaluations of the greedy policy."""
    eval_episodes: int = 10
    """Episodes per evaluation."""

    teacher_record: str | None = None
    """A recorded teaching run (directory written by ``python -m candere.teach``) replayed as
    the teacher: its labels at its steps, instead of the scripted teacher's schedule."""

    @classmethod
    def from_dict(cls, values: dict) -> RunConfig:
        """Build from a plain dict; unknown keys are an error that lists the known ones."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown run setting(s) {', '.join(unknown)}; known settings: {', '.join(sorted(known))}"
            )
        values = dict(values)
        for key in ("actor_hidden", "classifier_hidden"):
            if key in values and not isinstance(values[key], tuple):
                values[key] = tuple(int(v) for v in values[key])
        config = cls(**values)
        config.validate()
        return config

    def to_dict(self) -> dict:
        """Plain dict (JSON-friendly) of every field."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad value and what is allowed."""
        if self.domain not in domain_names():
            raise ValueError(f"unknown domain {self.domain!r}; known domains: {', '.join(domain_names())}")
        get_algorithm(self.algorithm)
        check_sampler(get_domain(self.domain), self.pretrain_sampler)
        if self.noise_model not in NOISE_KINDS:
            raise ValueError(f"unknown noise_model {self.noise_model!r}; known: {', '.join(NOISE_KINDS)}")
        if isinstance(self.assumed_noise, str) and self.assumed_noise != ESTIMATE:
            raise ValueError(f"assumed_noise must be a rate in [0, 0.5), None or {ESTIMATE!r}, "
                             f"got {self.assumed_noise!r}")
        for name in ("noise", "pretrain_noise", "noise_negative", "assumed_noise"):
            value = getattr(self, name)
            if value is not None and value != ESTIMATE and not 0.0 <= float(value) < 0.5:
                raise ValueError(f"{name} must be in [0, 0.5), got {value}")
        if self.budget != DOMAIN_DEFAULT:
            check_budget(self.budget)
        positive = ("frequency", "steps", "batch_size", "window", "buffer_capacity",
                    "eval_every", "eval_episodes")
        for name in positive:
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value}")
        if self.pretrain_size is not None and (int(self.pretrain_size) != self.pretrain_size
                                               or self.pretrain_size < 0):
            raise ValueError(f"pretrain_size must be an integer >= 0, got {self.pretrain_size}")
        if self.min_buffer is not None and self.min_buffer < 1:
            raise ValueError(f"min_buffer must be >= 1, got {self.min_buffer}")
        if not 0.0 <= self.trace_decay <= 1.0:
            raise ValueError(f"trace_decay must be in [0, 1], got {self.trace_decay}")
        if not 0.0 <= self.tamer_epsilon <= 1.0:
            raise ValueError(f"tamer_epsilon must be in [0, 1], got {self.tamer_epsilon}")
        if self.relabel_rate is not None and not 0.0 <= self.relabel_rate <= 1.0:
            raise ValueError(f"relabel_rate must be in [0, 1], got {self.relabel_rate}")
        if self.pretrain_loss not in (None, "cross_entropy", "focal"):
            raise ValueError(f"pretrain_loss must be cross_entropy or focal, got {self.pretrain_loss!r}")
        spec = get_algorithm(self.algorithm)
        if spec.noise_filter or spec.preload:
            if self.pretrain_size == 0:
                raise ValueError(f"{self.algorithm} needs a pretraining dataset: pretrain_size must be >= 1")
        if self.noise_model == "asymmetric" and self.noise_negative is None:
            raise ValueError("asymmetric noise needs noise_negative (the flip rate of -1 labels)")
        if self.teacher_record is not None and not isinstance(self.teacher_record, str):
            raise ValueError(f"teacher_record must be a directory path (a string), "
                             f"got {self.teacher_record!r}")

    def resolved(self) -> RunConfig:
        """A copy with every ``None`` default replaced by the domain's or derived value."""
        self.validate()
        defaults = DOMAIN_HYPERPARAMETERS.get(self.domain, DOMAIN_HYPERPARAMETERS["cartpole"])
        changes = {}
        if self.budget == DOMAIN_DEFAULT:
            changes["budget"] = defaults["budget"]
        for key in ("pretrain_size", "classifier_online_lr", "relabel_rate", "pretrain_loss"):
            if getattr(self, key) is None:
                changes[key] = defaults[key]
        if self.min_buffer is None:
            changes["min_buffer"] = self.batch_size
        return dataclasses.replace(self, **changes)

