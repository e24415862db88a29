"""The live guidance's fallback (a policy that fails in flight is replaced by the ``zero``
baseline with a notice, and nothing non-finite reaches the physics) and its swap to the lab
policy under a lab condition."""

import numpy as np
import torch

from app.session.guidance import FALLBACK_POLICY, LAB_POLICY, Guidance
from app.session.live import LiveSession
from policies.d4pg.networks import Actor
from policies.registry import available_policies, flight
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


def test_a_lab_condition_swaps_d4pg_for_the_lab_policy_and_ideal_swaps_it_back():
    """``lab_policy`` (here ``classical``, a policy every checkout has) flies in place of ``d4pg``
    while a lab condition is on, with a notice naming both; a policy chosen by hand stays."""
    session = LiveSession("d4pg", initial_condition="ic1", lab_policy="classical")
    events = []
    session.subscribe(events.append)
    session.set_tracking_gain(0.3)
    assert session.set_realism("spot-lab").name == "spot-lab"
    assert session.tracking_gain == 0.3  # classical's card names no flight: the controller stays as set
    snap = session.snapshot()
    assert snap["policy"] == "classical" and "'spot-lab' is on" in snap["policy_notice"]
    assert "'classical' flies in place of 'd4pg'" in snap["policy_notice"]
    assert {"type": "settings", "changes": {"realism": "spot-lab", "policy": "classical"}} in events
    session.set_realism(changes={"joint_coulomb_friction": [0.0, 0.0, 0.0]})  # still a lab condition: custom
    assert session.snapshot()["policy"] == "classical" and "'custom' is on" in session.snapshot()["policy_notice"]
    session.set_realism("ideal")
    assert session.snapshot()["policy"] == "d4pg" and session.snapshot()["policy_notice"] == ""
    # Chosen by hand under a lab condition, d4pg stays, and so does zero when ideal comes back.
    session.set_realism("plume")
    session.set_policy("d4pg")
    session.set_realism("spot-lab")
    assert session.snapshot()["policy"] == "d4pg"
    session.set_policy("zero")
    session.set_realism("ideal")
    assert session.snapshot()["policy"] == "zero"
    # No lab policy: nothing swaps.
    plain = LiveSession("d4pg", initial_condition="ic1", lab_policy=None)
    plain.set_realism("spot-lab")
    assert plain.snapshot()["policy"] == "d4pg" and plain.snapshot()["policy_notice"] == ""


def test_the_shipped_lab_policy_is_the_default_swap_exactly_when_it_ships():
    session = LiveSession("d4pg", initial_condition="ic1")
    shipped = LAB_POLICY in available_policies()
    session.set_realism("spot-lab")
    assert session.snapshot()["policy"] == (LAB_POLICY if shipped else "d4pg")


def test_the_shipped_lab_policy_flies_as_its_card_says_and_ideal_gives_the_gain_back():
    how = flight(LAB_POLICY)
    assert how.tracking_gain > 0 and how.plume_avoidance > 0  # the lab's policy flies with both
    session = LiveSession("d4pg", initial_condition="ic1")
    events = []
    session.subscribe(events.append)
    session.set_tracking_gain(0.2)
    session.set_realism("spot-lab")
    snap = session.snapshot()
    assert snap["policy"] == LAB_POLICY and f"k = {how.tracking_gain:g}" in snap["policy_notice"]
    assert f"λ = {how.plume_avoidance:g}" in snap["policy_notice"]
    assert (session.realism.name, session.realism.plume_avoidance) == ("spot-lab", how.plume_avoidance)
    assert session.tracking_gain == how.tracking_gain
    changes = {"realism": "spot-lab", "policy": LAB_POLICY, "tracking_gain": how.tracking_gain}
    assert {"type": "settings", "changes": changes} in events
    session.set_realism("plume")  # another bundle while it flies: flown the same way
    assert (session.realism.name, session.realism.plume_avoidance) == ("plume", how.plume_avoidance)
    session.set_realism(changes={"plume_avoidance": 0.0})  # set by hand: kept
    assert session.realism.plume_avoidance == 0.0
    session.set_realism("ideal")
    assert session.snapshot()["policy"] == "d4pg" and session.tracking_gain == 0.2
    assert session.realism.plume_avoidance == 0.0
    # A gain changed by hand while the lab policy flew stays when ideal comes back.
    session.set_realism("spot-lab")
    session.set_tracking_gain(0.8)
    session.set_realism("ideal")
    assert session.tracking_gain == 0.8
