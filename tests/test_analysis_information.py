"""Teacher information: capacities and bit counts by hand or by an independent route, and the
column, table and figure ``python -m analysis`` writes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

from analysis.pipeline import run_analysis
from analysis.settings import Settings
from analysis.studies.information import (
    asymmetric_capacity,
    binary_entropy,
    grid_information,
    information_table,
    main,
    planned_labels,
    pretraining_state_bits,
    state_dependent_capacity,
    symmetric_capacity,
    teacher_bits,
)
from analysis.synthetic import write_synthetic_experiment


def h2(p: float) -> float:
    return 0.0 if p in (0.0, 1.0) else -p * math.log2(p) - (1 - p) * math.log2(1 - p)


def test_symmetric_capacity_is_the_issues_table():
    for p, bits in ((0.1, 0.531), (0.2, 0.278), (0.3, 0.119), (0.4, 0.029)):
        assert symmetric_capacity(p) == pytest.approx(1 - h2(p))
        assert round(symmetric_capacity(p), 3) == bits
    assert symmetric_capacity(0.0) == 1.0
    np.testing.assert_allclose(binary_entropy([0.0, 0.5, 1.0]), [0.0, 1.0, 0.0])


def test_asymmetric_capacity_by_two_independent_routes():
    assert asymmetric_capacity(0.3, 0.3) == pytest.approx(symmetric_capacity(0.3), abs=1e-10)
    # the Z channel (-1 labels never flipped): C = log2(1 + (1 - p) p^(p / (1 - p)))
    p = 0.3
    assert asymmetric_capacity(p, 0.0) == pytest.approx(math.log2(1 + (1 - p) * p ** (p / (1 - p))), abs=1e-9)
    # a grid over the share of +1 truths
    a, b = 0.35, 0.1
    pis = np.linspace(0, 1, 200_001)
    info = [h2(pi * (1 - a) + (1 - pi) * b) - pi * h2(a) - (1 - pi) * h2(b) for pi in pis[::50]]
    assert asymmetric_capacity(a, b) == pytest.approx(max(info), abs=1e-6)
    with pytest.raises(ValueError, match=r"p_negative must be in \[0, 0.5\), got 0.6"):
        asymmetric_capacity(0.1, 0.6)


def test_state_dependent_capacity_is_the_mean_and_at_least_that_of_the_mean_rate():
    assert state_dependent_capacity(np.array([0.0, 0.5])) == pytest.approx(0.5)
    flips = np.array([0.01, 0.05, 0.3, 0.45])
    assert state_dependent_capacity(flips) >= symmetric_capacity(flips.mean())
    with pytest.raises(ValueError, match="at least one flip probability"):
        state_dependent_capacity(np.array([]))


def brute_force_state_bits(n: int, q: float) -> float:
    """I(expert action; its n noisy one-hot labels) by enumerating every label vector."""
    info = 0.0
    for y in itertools.product((0, 1), repeat=n):
        given = [math.prod((1 - q) if y[j] == (j == x) else q for j in range(n)) for x in range(n)]
        marginal = sum(given) / n
        info += sum(g / n * math.log2(g / marginal) for g in given if g > 0)
    return info


@pytest.mark.parametrize(("n", "q"), [(2, 0.0), (2, 0.2), (3, 0.2), (4, 0.1), (7, 0.0), (7, 0.3)])
def test_pretraining_state_bits_against_enumeration(n, q):
    assert pretraining_state_bits(n, q) == pytest.approx(brute_force_state_bits(n, q), abs=1e-9)


def test_pretraining_state_bits_by_hand():
    assert pretraining_state_bits(2) == 1.0  # CartPole: N states, N bits
    assert pretraining_state_bits(7) == pytest.approx(math.log2(7))
    assert pretraining_state_bits(4, 0.5 - 1e-12) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="n_actions must be an integer >= 2, got 1"):
        pretraining_state_bits(1)


def cartpole(algorithm: str, noise: float = 0.4, **changes) -> dict:
    return {"domain": "cartpole", "algorithm": algorithm, "noise": noise, "budget": 1000,
            "pretrain_size": 30, "pretrain_noise": 0.0, "variant": "default", **changes}


def test_teacher_bits_of_the_fig_all_plot_cartpole_conditions_by_hand():
    c40 = 1 - h2(0.4)
    candere = teacher_bits(cartpole("candere_coach"), 1000)
    assert candere.pretraining_bits == 30.0 and candere.clean_labels == 0
    assert candere.teacher_bits == pytest.approx(30 + 1000 * c40)  # 59.0
    deep = teacher_bits(cartpole("deep_coach"), 1000)  # 60 clean labels (N x |A|), 940 noisy
    assert (deep.clean_labels, deep.noisy_labels, deep.pretraining_bits) == (60, 940, 0.0)
    assert deep.teacher_bits == pytest.approx(60 + 940 * c40)
    states = teacher_bits(cartpole("deep_coach", variant="clean_start_states"), 1000)
    assert (states.clean_labels, states.noisy_labels) == (30, 970)
    reference = teacher_bits(cartpole("classifier_policy"), 1000)
    assert reference.teacher_bits == 30.0 and reference.labels == 0
    plain = teacher_bits(cartpole("deep_coach", pretrain_size=0), 1000)  # fig:exp1: no clean start
    assert plain.teacher_bits == pytest.approx(1000 * c40)
    noisy_start = teacher_bits(cartpole("deep_coach", pretrain_noise=0.2,
                                        overrides="clean_start_noise=pretrain"), 1000)
    assert noisy_start.clean_label_bits == pytest.approx(60 * (1 - h2(0.2)))  # 16.7 of 60
    assert teacher_bits(cartpole("deep_coach", pretrain_noise=0.2), 1000).clean_label_bits == 60.0
    noisy_set = teacher_bits(cartpole("candere_coach", pretrain_noise=0.2), 1000)
    assert noisy_set.pretraining_bits == pytest.approx(30 * brute_force_state_bits(2, 0.2))
    doorkey = teacher_bits({**cartpole("deep_coach_preload", 0.3), "domain": "doorkey", "pretrain_size": 12,
                            "budget": 500}, 500)
    assert doorkey.pretraining_bits == pytest.approx(12 * math.log2(7))


def test_teacher_bits_of_other_noise_models_through_overrides():
    asym = teacher_bits(cartpole("candere_coach", 0.3,
                                 overrides="noise_model=asymmetric+noise_negative=0.1"), 100)
    assert asym.bits_per_noisy_label == pytest.approx(asymmetric_capacity(0.3, 0.1))
    with pytest.raises(ValueError, match="asymmetric noise needs noise_negative"):
        teacher_bits(cartpole("candere_coach", overrides={"noise_model": "asymmetric"}), 10)


def test_planned_labels():
    assert planned_labels(1000, 15_000, 10) == 1000
    assert planned_labels(5000, 30_000, 10) == 3000  # LunarLander at the local preset
    assert planned_labels(None, 15_000, 10) == planned_labels(math.nan, 15_000, 10) == 1500


def test_grid_information_of_the_beyond_grid():
    table = grid_information("beyond", "local")
    assert len(table) == 40
    row = table[(table["algorithm"] == "posterior_coach") & (table["noise"] == 0.4)].iloc[0]
    assert row["teacher_bits"] == pytest.approx(30 + 1000 * (1 - h2(0.4)))


def test_information_command_prints_a_table_and_refuses_bad_input(capsys):
    assert main(["fig:all_plot", "--preset", "local"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| domain |") and "Deep COACH (Preload)" in out
    with pytest.raises(SystemExit) as stopped:
        main(["no_such_grid"])
    assert stopped.value.code == 2
    assert "unknown grid 'no_such_grid'" in capsys.readouterr().err


def constant_curve(condition: dict, seed: int, steps: np.ndarray) -> dict[str, np.ndarray]:
    """Return 100 * (seed + 1) throughout; labels one per 10 steps up to a budget of 1000."""
    return {"eval/return_mean": np.full(steps.shape, 100.0 * (seed + 1)),
            "feedback/used": np.minimum(steps // 10, 1000)}


@pytest.mark.integration
def test_information_table_from_stored_results(tmp_path):
    conditions = [cartpole("candere_coach"), cartpole("deep_coach"), cartpole("behaviour_cloning")]
    write_synthetic_experiment(tmp_path / "exp", conditions, seeds=(0, 1), steps=(5000, 10_000, 15_000),
                               curve=constant_curve)
    settings = Settings(formats=("png",), n_resamples=100, labels=())  # no paper figure: fast
    out = run_analysis([str(tmp_path / "exp")], tmp_path / "out", settings)
    assert {p.name for p in out["information"]} == {"teacher_information.csv", "teacher_information.png"}
    assert {p.name for p in out["beyond"]} == {"beyond.png"}
    table = pd.read_csv(tmp_path / "out" / "teacher_information.csv").set_index("algorithm")
    c40 = 1 - h2(0.4)
    assert table.loc["candere_coach", "teacher_bits"] == pytest.approx(30 + 1000 * c40)
    assert table.loc["deep_coach", "teacher_bits"] == pytest.approx(60 + 940 * c40)
    # a reference is credited with the pretraining set only, whatever feedback/used says
    assert table.loc["behaviour_cloning", "teacher_bits"] == 30.0
    assert table.loc["candere_coach", "final"] == 150.0 and table.loc["candere_coach", "n_seeds"] == 2
    assert table.loc["candere_coach", "area"] == 150.0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "teacher_information.png" in report and "beyond.png" in report


def test_information_table_of_nothing_is_empty():
    assert information_table(pd.DataFrame()).empty
