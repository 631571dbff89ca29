"""The algorithms of the paper as configurations of one run, not as copies of code.

Every algorithm is a learner (COACH or TAMER) with or without the CANDERE noise filter, and
with one of the two ways the baselines use the pretraining data:

- ``deep_coach`` / ``deep_tamer``: the first queries are noise-free, as many as the
  pretraining dataset holds *labels* (``pretrain_size * n_actions``: the classifier of
  CANDERE learns from that many labelled pairs, so the baseline gets the same number of
  clean labels, on the states it visits, as the paper's text says);
- ``*_preload``: the pretraining dataset's labelled pairs are placed in the buffer;
- ``candere_*``: the pretraining dataset pretrains the classifier of the noise filter.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AlgorithmSpec:
    """What one algorithm switches on."""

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


ALGORITHMS: dict[str, AlgorithmSpec] = {
    "deep_coach": AlgorithmSpec("coach", clean_start=True),
    "deep_coach_preload": AlgorithmSpec("coach", preload=True),
    "candere_coach": AlgorithmSpec("coach", noise_filter=True, relabel=True, online=True),
    "candere_coach_no_ar": AlgorithmSpec("coach", noise_filter=True, online=True),
    "candere_coach_no_ar_no_ot": AlgorithmSpec("coach", noise_filter=True),
    "deep_tamer": AlgorithmSpec("tamer", clean_start=True),
    "deep_tamer_preload": AlgorithmSpec("tamer", preload=True),
    "candere_tamer": AlgorithmSpec("tamer", noise_filter=True, relabel=True, online=True),
    "candere_tamer_no_ar": AlgorithmSpec("tamer", noise_filter=True, online=True),
    "candere_tamer_no_ar_no_ot": AlgorithmSpec("tamer", noise_filter=True),
}


def get_algorithm(name: str) -> AlgorithmSpec:
    """The spec of ``name``; an unknown name lists the known ones."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"unknown algorithm {name!r}; known algorithms: {', '.join(ALGORITHMS)}"
        ) from None
