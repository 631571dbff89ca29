"""The ``scaled`` learner input: the observation over the domain's half-widths, seen alike by
the actor, the buffer and the classifier; the teacher keeps the raw observation."""

from __future__ import annotations

import numpy as np
import pytest

from candere.config import RunConfig
from candere.environments.domains import CARTPOLE_STATE_HIGH, LUNARLANDER_HALF_WIDTHS, get_domain
from candere.environments.inputs import SCALED_INPUT, ScaledObservation
from candere.runs.run import Run


def test_scaled_observation_by_hand():
    encode = ScaledObservation((2.0, 0.5))
    out = encode(np.array([[1.0, 1.0], [-4.0, 0.25]]))
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.array([[0.5, 2.0], [-2.0, 0.5]], dtype=np.float32))
    with pytest.raises(ValueError, match="positive numbers"):
        ScaledObservation((1.0, 0.0))


def test_cartpole_and_lunarlander_offer_scaled_with_their_bounds():
    cartpole = get_domain("cartpole").learner_input(SCALED_INPUT)
    assert cartpole.dim == 4
    np.testing.assert_allclose(cartpole.build_encoder()(np.array([CARTPOLE_STATE_HIGH])), [[1, 1, 1, 1]])
    import gymnasium

    env = gymnasium.make("LunarLander-v3")
    np.testing.assert_allclose(env.observation_space.high, LUNARLANDER_HALF_WIDTHS, rtol=1e-6)
    env.close()
    assert get_domain("lunarlander").learner_input(SCALED_INPUT).dim == 8
    with pytest.raises(ValueError, match="unknown observation 'scaled' for domain doorkey"):
        RunConfig(domain="doorkey", observation="scaled")


@pytest.mark.integration
def test_a_scaled_run_stores_scaled_inputs_and_differs_from_raw(cartpole_teacher):
    base = dict(domain="cartpole", algorithm="candere_coach", noise=0.3, steps=200, seed=3,
                actor_hidden=(16,), batch_size=8, eval_every=200, eval_episodes=2)
    scaled = Run(RunConfig(**base, observation="scaled"), teacher=cartpole_teacher)
    raw = Run(RunConfig(**base, observation="raw"), teacher=cartpole_teacher)
    scaled.advance(200)
    raw.advance(200)
    assert isinstance(scaled.encode, ScaledObservation)
    half = np.asarray(CARTPOLE_STATE_HIGH, dtype=np.float32)
    kept, plain = scaled.buffer.state_dict(), raw.buffer.state_dict()
    assert kept["size"] > 0 and plain["size"] > 0
    # both runs start from the same reset state (same seed): the first event's window holds it,
    # scaled in one buffer and raw in the other; after the first action the paths may part
    first_scaled = kept["states"][0][kept["mask"][0].astype(bool)]
    first_raw = plain["states"][0][plain["mask"][0].astype(bool)]
    matches = [np.allclose(a * half, b, rtol=1e-5, atol=1e-6)
               for a, b in zip(first_scaled, first_raw, strict=False)]
    assert any(matches)
