"""The algorithms of the paper as configurations of one run, not as copies of code.

Every algorithm is a learner (COACH or TAMER) with or without the CANDERE noise filter, and
with one of the two ways the baselines use the pretraining data:

- ``deep_coach`` / ``deep_tamer``: the first queries are noise-free, as many as the
  pretraining dataset holds *labels* (``pretrain_size * n_actions``: the classifier of
  CANDERE learns from that many labelled pairs, so the baseline gets the same number of
  clean labels, on the states it visits, as the paper's text says);
- ``*_preload``: the pretraining dataset's labelled pairs are placed in the buffer;
- ``candere_*``: the pretraining dataset pretrains the classifier of the noise filter.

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
    label: str = field(kw_only=True)
    """The paper's name, for legends and tables, e.g. ``"CANDERE-COACH (w/o AR)"``."""
    color: str = field(kw_only=True)
    """Hex colour of the algorithm's curves (``"#rrggbb"``), the same in every figure."""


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
