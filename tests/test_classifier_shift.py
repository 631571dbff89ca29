"""The classifier-shift diagnostic: its accuracy measure by hand, and the shift it exists to show."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from candere.diagnostics.classifier_shift import pair_accuracy, shift_table


class _Says:
    """A stand-in classifier that predicts +1 exactly for the pairs (state row, action) listed."""

    def __init__(self, positive: set[tuple[float, int]]):
        self.positive = positive

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        plus = [(float(s[0]), int(a)) in self.positive for s, a in zip(states, actions, strict=True)]
        plus = torch.tensor(plus, dtype=torch.float32)
        return torch.stack([1 - plus, plus], dim=1)


def test_pair_accuracy_counts_every_action_of_every_state(threshold_teacher):
    states = np.array([[-1.0, 0, 0, 0], [2.0, 0, 0, 0]], dtype=np.float32)  # expert: 0, then 1
    perfect = _Says({(-1.0, 0), (2.0, 1)})
    assert pair_accuracy(perfect, threshold_teacher, states, 2) == 1.0
    # Right on state 0 (both pairs), says +1 for both actions of state 1: 3 of 4 pairs right.
    assert pair_accuracy(_Says({(-1.0, 0), (2.0, 0), (2.0, 1)}), threshold_teacher, states, 2) == 0.75


@pytest.mark.integration
def test_box_pretraining_is_worse_on_visited_states(threshold_teacher):
    # The teacher's boundary is cart position 0. The appendix box spreads the 40 pretraining
    # states over +-2.4, while episodes of any policy keep the cart within a few tenths of 0,
    # right at the boundary: the same classifier must score lower there.
    row = shift_table("cartpole", ["appendix"], [40], seeds=2, n_states=400, teacher=threshold_teacher)[0]
    assert row["sampler"] == "appendix" and row["pretrain_size"] == 40
    assert row["own sampler"] > 0.9
    assert row["random policy"] < row["own sampler"] - 0.1


def test_the_shift_table_scores_the_classifier_on_the_input_a_run_gives_it(cartpole_teacher):
    raw = shift_table("cartpole", ["appendix"], [10], 1, n_states=200, teacher=cartpole_teacher,
                      observation="raw")
    scaled = shift_table("cartpole", ["appendix"], [10], 1, n_states=200,
                         teacher=cartpole_teacher, observation="scaled")
    assert raw[0].keys() == scaled[0].keys()
    assert raw[0]["expert"] != scaled[0]["expert"]  # another input, another classifier
    with pytest.raises(ValueError, match="unknown observation 'nope' for domain cartpole"):
        shift_table("cartpole", ["appendix"], [10], 1, n_states=50, teacher=cartpole_teacher,
                    observation="nope")
