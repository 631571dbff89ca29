"""The switches of the reading study: each changes exactly the point of the paper it names."""

from __future__ import annotations

import numpy as np
import pytest

from candere.config import RunConfig
from candere.runs.run import Run
from tests.test_run import SMALL


def test_clean_start_counts_pairs_or_states():
    pairs = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach"}))
    states = Run(RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "clean_start_unit": "states"}))
    assert pairs.channel.clean_first == 10 * 2 and states.channel.clean_first == 10


def test_clean_start_noise_pretrain_flips_the_start_at_the_pretraining_rate():
    base = {**SMALL, "algorithm": "deep_coach", "pretrain_noise": 0.3}
    noisy = Run(RunConfig.from_dict({**base, "clean_start_noise": "pretrain"}))
    assert noisy.channel.clean_first == 20 and noisy.channel.clean_flip == 0.3
    assert Run(RunConfig.from_dict(base)).channel.clean_flip == 0.0
    labels = [noisy.channel.step(np.zeros(4), 0) for _ in range(200)]
    start = [fb for fb in labels if fb is not None][:20]
    assert len(start) == 20 and any(fb.noisy_label != fb.true_label for fb in start)


def test_batch_unit_rows_samples_batch_size_over_window_events():
    config = RunConfig.from_dict({**SMALL, "algorithm": "deep_coach", "batch_size": 40, "batch_unit": "rows"})
    assert config.events_per_batch == 4 and config.resolved().min_buffer == 4
    run = Run(config)
    sizes = []
    original = run.buffer.sample_indices
    run.buffer.sample_indices = lambda n, rng: sizes.append(n) or original(n, rng)
    run.advance(100)
    assert sizes and set(sizes) == {4}
    assert run.updates == 100 - 40 + 1  # updates from the step the 4th label arrived (step 39)


class OnlineSpy:
    """Records the labels the filter's online step is given."""

    def __init__(self, noise_filter):
        self.calls: list[int] = []
        self.inner = noise_filter.train_online
        noise_filter.train_online = self

    def __call__(self, states, actions, labels):
        self.calls.append(len(labels))
        return self.inner(states, actions, labels)


@pytest.mark.parametrize(("data", "expected"), [("filtered", 15), ("clean", 12), ("none", None)])
def test_classifier_online_data(data, expected):
    # m = 16, p = 0.3: |B_c| = ceil(0.7 * 16) = 12, |B_n| = round(0.6 * 0.3 * 16) = 3
    run = Run(RunConfig.from_dict({**SMALL, "algorithm": "candere_coach", "classifier_online_data": data}))
    spy = OnlineSpy(run.noise_filter)
    before = [p.detach().clone() for p in run.noise_filter.classifier.parameters()]
    run.advance(200)
    changed = any(not np.array_equal(a.numpy(), b.detach().numpy())
                  for a, b in zip(before, run.noise_filter.classifier.parameters(), strict=True))
    if expected is None:
        assert not changed
    else:
        assert changed and spy.calls and set(spy.calls) == {expected}


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"batch_unit": "pairs"}, "batch_unit must be one of events, rows, got 'pairs'"),
        ({"classifier_online_data": "all"}, "classifier_online_data must be one of filtered, clean, none"),
        ({"clean_start_unit": "labels"}, "clean_start_unit must be one of pairs, states, got 'labels'"),
    ],
)
def test_bad_switch_values_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        RunConfig.from_dict(values)
