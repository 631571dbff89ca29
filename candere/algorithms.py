"""The algorithms of the paper as configurations of one run, not as copies of code.

Every algorithm is a learner (COACH or TAMER) with or without the CANDERE noise filter, and
with one of the two ways the baselines use the pretraining data:

- ``deep_coach`` / ``deep_tamer``: the first queries are noise-free, as many as the
  pretraining dataset holds *labels* (``pretrain_size * n_actions``: the classifier of
  CANDERE learns from that many labelled pairs, so the baseline gets the same number of
  clean labels, on the states it visits, as the paper's text says);
- ``*_preload``: the pretraining dataset's labelled pairs are placed in the buffer;
- ``candere_*``: the pretraining dataset pretrains the classifier of the noise filter.

Beyond the paper (docs/beyond.md): learners that put the classifier to another use
(``selection``: posterior label weights, Co-teaching, class-wise small-loss selection, or the
frozen classifier pretrained on mixed-policy states), and two references that take no
feedback at all (``reference``: the pretrained classifier acting alone, and the actor
behaviour-cloned on the clean set).

Each algorithm's record (:class:`AlgorithmSpec`) also holds how figures and tables show it:
the paper's name (``label``) and one colour-blind-safe colour (``color``), the same in every
figure. :data:`ALGORITHMS` is the one list of algorithms; other modules read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class AlgorithmSpec:
    """What one algorithm switches on, and how figures and tables name and draw it."""

    learner: str
    """``"coach"`` or ``"tamer"``."""
    noise_filter: bool = False
    """CANDERE classifier in front of the learner."""
    relabel: bool = False
    """Active relabelling (off: "w/o AR")."""
    online: bool = False
    """Online training of the classifier (off: "w/o OT")."""
    preload: bool = False
    """Pretraining pairs placed in the feedback buffer."""
    clean_start: bool = False
    """The first ``pretrain_size * n_actions`` labels are noise-free."""
    selection: str = field(default="small_loss", kw_only=True)
    """How the noise filter uses its classifier (one of :data:`SELECTIONS`; with
    ``noise_filter``): ``small_loss`` keeps the lowest-loss share and, with ``relabel``, flips
    the highest-loss pairs (CANDERE); ``class_wise`` keeps the lowest-loss share within each
    label class; ``posterior`` keeps every pair, weighted by its expected true label;
    ``co_teaching`` ranks with two classifiers, each training on the other's small-loss share."""
    pretrain_sampler: str | None = field(default=None, kw_only=True)
    """The pretraining-state sampler the algorithm stands for (``None``: the run's
    ``pretrain_sampler``); it replaces the run's ``appendix`` default, an explicit other
    sampler wins (``candere.config.RunConfig.resolved``)."""
    reference: str | None = field(default=None, kw_only=True)
    """A reference without feedback (one of :data:`REFERENCES`; ``None``: a learner): the
    teacher is never asked (the feedback channel's budget is 0) and the policy is the
    pretrained classifier's ``argmax_a P(+1 | s, a)`` (``classifier``) or the actor
    behaviour-cloned on the pretraining set's +1 pairs (``cloning``)."""
    label: str = field(kw_only=True)
    """The paper's name, for legends and tables, e.g. ``"CANDERE-COACH (w/o AR)"``."""
    color: str = field(kw_only=True)
    """Hex colour of the algorithm's curves (``"#rrggbb"``), the same in every figure."""

    def __post_init__(self) -> None:
        if self.selection not in SELECTIONS:
            raise ValueError(f"unknown selection {self.selection!r}; allowed: {', '.join(SELECTIONS)}")
        if self.reference not in (None, *REFERENCES):
            raise ValueError(f"unknown reference {self.reference!r}; allowed: None, {', '.join(REFERENCES)}")

    @property
    def uses_pretraining(self) -> bool:
        """Whether the run builds the pretraining dataset (filter, preload or a reference)."""
        return self.noise_filter or self.preload or self.reference is not None

    @property
    def uses_feedback(self) -> bool:
        """Whether the teacher is asked at all (every algorithm but the references)."""
        return self.reference is None


SELECTIONS = ("small_loss", "class_wise", "posterior", "co_teaching")
"""The noise filter's uses of its classifier (:attr:`AlgorithmSpec.selection`)."""
REFERENCES = ("classifier", "cloning")
"""The references without feedback (:attr:`AlgorithmSpec.reference`)."""
_MIXED = "mixed_policy"
"""The sampler of the learners beyond the paper: states of 50 % expert / 50 % random
trajectories (the appendix's for DoorKey and LunarLander; for CartPole the diagnosis's,
docs/reproduction.md "Why the 40 % CartPole claims fail here")."""


# Colours: seaborn's "colorblind" palette (Okabe-Ito family) plus black; a TAMER variant takes
# the lighter or related shade of its COACH counterpart where the palette has one.
ALGORITHMS: dict[str, AlgorithmSpec] = {
    "deep_coach": AlgorithmSpec("coach", clean_start=True, label="Deep COACH", color="#d55e00"),
    "deep_coach_preload": AlgorithmSpec("coach", preload=True, label="Deep COACH (Preload)",
                                        color="#de8f05"),
    "candere_coach": AlgorithmSpec("coach", noise_filter=True, relabel=True, online=True,
                                   label="CANDERE-COACH", color="#0173b2"),
    "candere_coach_no_ar": AlgorithmSpec("coach", noise_filter=True, online=True,
                                         label="CANDERE-COACH (w/o AR)", color="#029e73"),
    "candere_coach_no_ar_no_ot": AlgorithmSpec("coach", noise_filter=True,
                                               label="CANDERE-COACH (w/o AR, w/o OT)",
                                               color="#cc78bc"),
    "deep_tamer": AlgorithmSpec("tamer", clean_start=True, label="Deep TAMER", color="#949494"),
    "deep_tamer_preload": AlgorithmSpec("tamer", preload=True, label="Deep TAMER (Preload)",
                                        color="#000000"),
    "candere_tamer": AlgorithmSpec("tamer", noise_filter=True, relabel=True, online=True,
                                   label="CANDERE-TAMER", color="#56b4e9"),
    "candere_tamer_no_ar": AlgorithmSpec("tamer", noise_filter=True, online=True,
                                         label="CANDERE-TAMER (w/o AR)", color="#ca9161"),
    "candere_tamer_no_ar_no_ot": AlgorithmSpec("tamer", noise_filter=True,
                                               label="CANDERE-TAMER (w/o AR, w/o OT)",
                                               color="#fbafe4"),
    # Beyond the paper (docs/beyond.md); colours from Paul Tol's muted palette.
    "frozen_mixed_coach": AlgorithmSpec("coach", noise_filter=True, pretrain_sampler=_MIXED,
                                        label="Frozen mixed-policy classifier COACH",
                                        color="#332288"),
    "posterior_coach": AlgorithmSpec("coach", noise_filter=True, selection="posterior",
                                     pretrain_sampler=_MIXED, label="Posterior-weighted COACH",
                                     color="#882255"),
    "coteaching_coach": AlgorithmSpec("coach", noise_filter=True, online=True,
                                      selection="co_teaching", pretrain_sampler=_MIXED,
                                      label="Co-teaching COACH", color="#44aa99"),
    "classwise_coach": AlgorithmSpec("coach", noise_filter=True, selection="class_wise",
                                     pretrain_sampler=_MIXED, label="Class-wise small-loss COACH",
                                     color="#117733"),
    # The follow-up hypothesis of docs/beyond.md "A follow-up learner", chosen from the beyond
    # grid's results and tested on fresh seeds: Preload's clean pairs in the actor's buffer,
    # every label weighted by the frozen mixed-policy classifier's posterior.
    "posterior_preload_coach": AlgorithmSpec("coach", noise_filter=True, selection="posterior",
                                             preload=True, pretrain_sampler=_MIXED,
                                             label="Posterior-weighted Preload COACH",
                                             color="#cc6677"),
    "classifier_policy": AlgorithmSpec("coach", reference="classifier", pretrain_sampler=_MIXED,
                                       label="Classifier alone (reference)", color="#ddcc77"),
    "behaviour_cloning": AlgorithmSpec("coach", reference="cloning", pretrain_sampler=_MIXED,
                                       label="Behaviour cloning (reference)", color="#aa4499"),
}
"""Every algorithm by its config name (``RunConfig.algorithm``), in the order of the CLI."""

ALGORITHM_LABELS: dict[str, str] = {name: spec.label for name, spec in ALGORITHMS.items()}
"""``{algorithm: label}``, a view of :data:`ALGORITHMS`."""
ALGORITHM_COLORS: dict[str, str] = {name: spec.color for name, spec in ALGORITHMS.items()}
"""``{algorithm: hex colour}``, a view of :data:`ALGORITHMS`."""


def get_algorithm(name: str) -> AlgorithmSpec:
    """The spec of ``name``; an unknown name lists the known ones."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"unknown algorithm {name!r}; known algorithms: {', '.join(ALGORITHMS)}"
        ) from None
