"""The live guidance's fallback: a policy that fails in flight is replaced by the
``zero`` baseline with a notice, and nothing non-finite reaches the physics."""

import numpy as np
import torch

from app.session.guidance import FALLBACK_POLICY, Guidance
from policies.d4pg.networks import Actor
from sim.twin import TwinWorld


def nan_weights(path):
    """A real actor's weights with one NaN: its actions are NaN for every observation."""
    state = Actor((16, 16)).state_dict()
    state["net.0.weight"][0, 0] = float("nan")
    torch.save(state, path)
    return path


def test_a_policy_giving_nan_is_replaced_by_the_fallback(tmp_path):
    guidance, world = Guidance(str(nan_weights(tmp_path / "broken.pt"))), TwinWorld()
    world.reset(seed=3)
    assert guidance.name == "broken" and guidance.notice == ""
    action = guidance.act(world.observation(), world.act)
    assert guidance.name == FALLBACK_POLICY
    assert "'broken' failed" in guidance.notice and FALLBACK_POLICY in guidance.notice
    np.testing.assert_array_equal(action, 0.0)
    assert np.isfinite(world.observation()).all()


def test_a_refused_post_capture_effort_takes_the_same_fallback():
    guidance, world = Guidance("classical"), TwinWorld()
    world.reset(seed=3)
    # The twin refuses a post-capture effort before the capture: the policy's step fails.
    assert guidance.act_post_capture(world.observation(), world.act_post_capture) is None
    assert guidance.name == FALLBACK_POLICY
    assert "'classical' failed after the capture" in guidance.notice
    assert "captured target" in guidance.notice
