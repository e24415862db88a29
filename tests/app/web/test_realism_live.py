"""The lab's imperfections switched live: ``POST /api/realism`` against a real server (uvicorn, the
LiveSession over the pymunk twin, viser) in classroom mode, the Lab tab's rules as the viewer guard
applies them, and :meth:`app.session.live.LiveSession.set_realism` on the physics itself."""

from __future__ import annotations

import json
import math

import httpx
import numpy as np
import pytest
import websockets.sync.client
from support.sessions import TEST_SESSION, fresh_episode
from support.viewer_client import SUBPROTOCOL, camera_message, decode_batch, gui_update
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.live import LiveSession
from app.viewer.panel.lab import IMPERFECTIONS
from sim import params as P
from sim.realism import REALISM, configured_realism

TOKEN = "realism-test-token"
GOOD = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def classroom():
    """Classroom mode on loopback: every POST needs the token."""
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as server:
        yield server


@pytest.fixture()
def world(classroom):
    """``classroom`` running a fresh IC 1 episode of the ideal twin."""
    classroom.session.set_realism("ideal")
    fresh_episode(classroom.session)
    return classroom


def physics(server) -> dict:
    """What a refused request must not touch: the condition, the twin's lab physics and its state."""
    session = server.session
    with session.lock:
        world = session._world
        return {
            "tracking_gain": world.tracking_gain,
            "realism": world.realism.settings(),
            "lab": world.lab.realism.settings(),
            "gravity": tuple(world.scene.space.gravity),
            "damping": world.scene.space.damping,
        }


def assert_still_stepping(server) -> None:
    t0 = server.session.time
    assert wait_until(lambda: server.session.time > t0 + 0.1, timeout=5), "the world stopped stepping"
    q, qd, tp, tv = server.session.generalised_state()
    assert all(np.isfinite(x).all() for x in (q, qd, tp, tv))


# ---------------------------------------------------------------------------------------- the API
def test_get_lists_the_condition_its_levels_and_the_readout_without_a_token(world):
    reply = httpx.get(f"{world.url}/api/realism", timeout=30).json()
    assert reply["realism"] == REALISM["ideal"].settings()
    assert set(reply["bundles"]) == set(REALISM)
    assert reply["levels"]["table_slope"] == {
        "kind": "number",
        "unit": "m/s^2",
        "min": 0.0,
        "max": 0.01,
        "min_exclusive": False,
    }
    assert reply["levels"]["discrete_thrusters"] == {"kind": "switch", "unit": ""}
    assert len(reply["readout"]["thrusters_open"]) == P.THRUSTERS_PER_PLATFORM


def test_post_needs_the_token_and_switches_bundle_and_levels(world):
    url = f"{world.url}/api/realism"
    assert httpx.post(url, json={"bundle": "slope"}, timeout=30).status_code == 401
    assert (
        httpx.post(url, json={"bundle": "slope"}, headers={"Authorization": "Bearer no"}, timeout=30).status_code == 403
    )
    assert world.session.realism.name == "ideal"
    reply = httpx.post(url, json={"bundle": "slope"}, headers=GOOD, timeout=30)
    assert reply.status_code == 200 and reply.json()["realism"]["name"] == "slope"
    assert world.session.realism == REALISM["slope"]
    body = {"bundle": "thrusters", "settings": {"pressure_drop": 0.3, "plume_efficiency": 0.2}}
    reply = httpx.post(url, json=body, headers=GOOD, timeout=30).json()["realism"]
    assert (reply["name"], reply["discrete_thrusters"], reply["pressure_drop"], reply["plume_efficiency"]) == (
        "custom",
        True,
        0.3,
        0.2,
    )
    reply = httpx.post(
        url, json={"settings": {"pressure_drop": 0.1, "plume_efficiency": 0.0}}, headers=GOOD, timeout=30
    )
    assert reply.json()["realism"]["name"] == "pressure_drop"  # levels equal to a bundle's carry its name
    with world.session.lock:
        assert world.session._world.lab.realism == REALISM["pressure_drop"]  # the physics flies it now
    assert httpx.post(url, json={"bundle": "ideal"}, headers=GOOD, timeout=30).json()["realism"]["name"] == "ideal"
    assert_still_stepping(world)


def test_plume_avoidance_is_set_live_and_reaches_the_allocation(world):
    url = f"{world.url}/api/realism"
    reply = httpx.post(url, json={"bundle": "plume", "settings": {"plume_avoidance": 1.0}}, headers=GOOD, timeout=30)
    assert reply.status_code == 200
    # plume avoidance is the chaser's setting, not an imperfection: the condition keeps its name
    assert (reply.json()["realism"]["name"], reply.json()["realism"]["plume_avoidance"]) == ("plume", 1.0)
    with world.session.lock:
        assert world.session._world.lab.allocator.avoidance == 1.0  # the physics allocates with it now
    assert httpx.get(url, timeout=30).json()["realism"]["plume_avoidance"] == 1.0
    assert httpx.post(url, json={"bundle": "ideal"}, headers=GOOD, timeout=30).json()["realism"]["name"] == "ideal"
    assert_still_stepping(world)


BAD = {
    "negative level": ({"settings": {"table_slope": -0.001}}, "table_slope", "-0.001"),
    "negative drag": ({"settings": {"bearing_drag_rate": -1}}, "bearing_drag_rate", "-1"),
    "negative friction component": (
        {"settings": {"joint_coulomb_friction": [0.001, -0.001, 0.0]}},
        "joint_coulomb_friction",
        "-0.001",
    ),
    "NaN": ('{"settings": {"plume_efficiency": NaN}}', "plume_efficiency", "nan"),
    "infinity": ('{"settings": {"bearing_drag_rate": Infinity}}', "bearing_drag_rate", "inf"),
    "minus infinity in a vector": (
        '{"settings": {"chaser_com_offset": [0.0, -Infinity]}}',
        "chaser_com_offset",
        "-inf",
    ),
    "beyond the range": ({"settings": {"plume_efficiency": 1.5}}, "plume_efficiency", "1.5"),
    "a plume avoidance beyond its range": ({"settings": {"plume_avoidance": 12}}, "plume_avoidance", "12"),
    "unknown bundle": ({"bundle": "moon-base"}, "moon-base", "spot-lab"),
    "unknown setting": ({"settings": {"gravity": 9.81}}, "gravity", "table_slope"),
    "name is not a setting": ({"settings": {"name": "ideal"}}, "'name'", "expected some of"),
    "text for a number": ({"settings": {"table_slope": "steep"}}, "table_slope", "'steep'"),
    "a switch given a number": ({"settings": {"discrete_thrusters": 1}}, "discrete_thrusters", "1"),
    "a vector of the wrong length": ({"settings": {"target_com_offset": [0.001]}}, "target_com_offset", "[0.001]"),
    "a fractional delay": ({"settings": {"action_delay_steps": 1.5}}, "action_delay_steps", "1.5"),
    "a period not dividing the step": ({"settings": {"modulation_period": 0.03}}, "modulation_period", "0.03"),
    "a bundle that is not text": ({"bundle": 3}, "bundle", "string"),
    "an unknown key": ({"bundle": "slope", "slope": 1}, "slope", "Extra inputs"),
    "a tracking gain above 1": ({"bundle": "ideal", "tracking_gain": 1.5}, "tracking_gain", "1.5"),
    "a negative tracking gain": ({"tracking_gain": -0.1}, "tracking_gain", "-0.1"),
    "a tracking gain as text": ({"tracking_gain": "0.5"}, "tracking_gain", "valid number"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_requests_get_422_naming_the_value_and_nothing_reaches_the_physics(world, case):
    body, field, value = BAD[case]
    world.session.set_realism("thrusters")  # not the default, so a reset to ideal would show too
    before = physics(world)
    content = body if isinstance(body, str) else json.dumps(body)
    reply = httpx.post(
        f"{world.url}/api/realism",
        content=content.encode(),
        headers={**GOOD, "Content-Type": "application/json"},
        timeout=30,
    )
    assert reply.status_code == 422, reply.text
    detail = reply.json()["detail"]
    assert field in detail and value in detail, detail
    assert physics(world) == before
    assert_still_stepping(world)


# ---------------------------------------------------------------------------------------- the viewer
def viewer_tab(server, token: str):
    """A controlling tab's viewer websocket through the relay, its camera reported."""
    url = server.url.replace("http://", "ws://") + f"/viser?token={token}"
    ws = websockets.sync.client.connect(url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=10)
    ws.send(camera_message())
    assert wait_until(lambda: len(server.viewer.server.get_clients()) > 0, timeout=10)
    return ws


def refusals(ws, count: int, timeout: float = 15.0) -> list[str]:
    """The bodies of the next ``count`` "Not applied" notices the tab is shown."""
    found: list[str] = []

    def enough():
        try:
            raw = ws.recv(timeout=0.5)
        except TimeoutError:
            return False
        found.extend(
            m["props"]["body"]
            for m in decode_batch(raw)
            if m["type"] == "NotificationShowMessage" and m["props"]["title"] == "Not applied"
        )
        return len(found) >= count

    assert wait_until(enough, timeout=timeout, interval=0.0), found
    return found


def test_the_lab_tab_refuses_bad_values_from_a_tab_in_the_apis_words(world):
    lab = world.viewer.gui.lab
    rules = {handle._impl.uuid: rule for handle, rule in world.viewer.gui.inputs()}
    slope = lab.dials["Slope (mm/s²)"]
    cases = [
        (slope, math.nan, "table_slope", {"table_slope": math.nan}),
        (slope, -2.0, "table_slope", {"table_slope": -0.002}),
        (lab.dials["Drag rate (× the lab's)"], math.inf, "bearing_drag_rate", {"bearing_drag_rate": math.inf}),
        (lab.bundle, "moon-base", "moon-base", None),
    ]
    world.session.set_realism("slope")  # its levels act only while it is on
    for handle, value, name, settings in cases:
        with pytest.raises(ValueError) as refusal:
            rules[handle._impl.uuid](value)
        assert name in str(refusal.value)
        body = {"bundle": value} if settings is None else {"settings": settings}
        reply = httpx.post(
            f"{world.url}/api/realism",
            content=json.dumps(body).encode(),  # json.dumps writes NaN and Infinity as Python's json reads them
            headers={**GOOD, "Content-Type": "application/json"},
            timeout=30,
        )
        assert reply.status_code == 422 and str(refusal.value) in reply.json()["detail"]
    for handle, value in ((slope, "steep"), (lab.toggles["thrusters"], "yes"), (slope, True)):
        with pytest.raises(ValueError, match=repr(value)):
            rules[handle._impl.uuid](value)

    before = physics(world)
    with viewer_tab(world, TOKEN) as ws:
        bad = [(slope, math.nan), (slope, -2.0), (lab.toggles["plume"], "yes"), (lab.bundle, "moon-base")]
        for handle, value in bad:
            ws.send(gui_update(handle, value=value))
        shown = refusals(ws, len(bad))
        assert any("nan" in text for text in shown) and any("moon-base" in text for text in shown), shown
        assert physics(world) == before
        ws.send(gui_update(slope, value=0.5))  # a good value from the same tab acts
        assert wait_until(lambda: world.session.realism.table_slope == pytest.approx(5e-4), timeout=10)
    assert_still_stepping(world)


def test_every_imperfection_of_the_tab_switches_its_bundle_and_every_level_is_accepted_at_its_ends():
    ideal = REALISM["ideal"]
    for imperfection in IMPERFECTIONS:
        initial = {d.label: d.initial for d in imperfection.dials}
        on = configured_realism(ideal, None, imperfection.changes(True, initial))
        assert on is REALISM[imperfection.bundle] and imperfection.is_on(on)  # the lab's values, exactly
        off = configured_realism(on, None, imperfection.changes(False, initial))
        assert off is ideal and not imperfection.is_on(off)
        for dial in imperfection.dials:
            for shown in (dial.start, dial.high):
                changes = imperfection.changes(
                    True, {d.label: d.initial for d in imperfection.dials} | {dial.label: shown}
                )
                condition = REALISM["ideal"].with_changes(**changes)  # accepted by the rule
                assert dial.shown(condition) == pytest.approx(shown), dial.label


# ---------------------------------------------------------------------------------------- the session
def steps(session: LiveSession, n: int) -> list[dict]:
    return [session.step_once() for _ in range(n)]


def without_ids(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "episode_id"} for r in records]


def test_slope_pushes_the_free_bodies_down_the_table_and_ideal_again_is_bit_for_bit_the_ideal_twin():
    ideal = LiveSession("d4pg", initial_condition="ic1")
    assert ideal.snapshot()["policy"] == "d4pg"
    reference = steps(ideal, 15)

    session = LiveSession("zero", initial_condition="ic1")
    steps(session, 2)
    session.set_realism("slope")  # live, in mid-episode
    _, _, _, v0 = session.generalised_state()
    t0 = session.time
    steps(session, 10)
    _, _, _, v1 = session.generalised_state()
    a = np.array(REALISM["slope"].slope_acceleration)
    np.testing.assert_allclose((v1[:2] - v0[:2]) / (session.time - t0), a, rtol=1e-6)  # the free target

    session.set_policy("d4pg")
    session.reset("ic1")
    sloped = steps(session, 15)
    assert without_ids(sloped) != without_ids(reference)
    assert session.set_realism("ideal").name == "ideal"
    session.reset("ic1")
    assert without_ids(steps(session, 15)) == without_ids(reference)


def test_switching_while_the_loop_runs_never_breaks_the_world():
    with LiveSession("d4pg", initial_condition="ic1", speed=10.0, auto_restart=True) as session:
        for name in ["spot-lab", "thrusters", "plume", "ideal", "joint_friction", "delay", "spot-lab", "ideal"] * 2:
            session.set_realism(name)
            t0 = session.time
            assert wait_until(lambda t0=t0: session.time != t0, timeout=5), session.snapshot()
        assert "stopped" not in (session.snapshot()["policy_notice"] or "")  # the loop never failed
        q, qd, tp, tv = session.generalised_state()
        assert all(np.isfinite(x).all() for x in (q, qd, tp, tv))
        assert session.realism.name == "ideal"


# ------------------------------------------------------------------------ the controller's tracking feedback
def test_the_tracking_feedback_is_set_live_over_the_api_and_from_the_lab_tab(world):
    """``tracking_gain`` in ``POST /api/realism`` and the Lab tab's slider set the controller's
    feedback for the next guidance step; GET reports it; the world keeps stepping."""
    assert httpx.get(f"{world.url}/api/realism", timeout=30).json()["tracking_gain"] == 0.0
    reply = httpx.post(f"{world.url}/api/realism", json={"tracking_gain": 0.5}, timeout=30)
    assert reply.status_code == 401  # classroom mode: the token
    reply = httpx.post(
        f"{world.url}/api/realism", json={"bundle": "joint_friction", "tracking_gain": 0.5}, headers=GOOD, timeout=30
    )
    assert reply.status_code == 200 and reply.json()["tracking_gain"] == 0.5
    assert reply.json()["realism"]["name"] == "joint_friction" and world.session.config.tracking_gain == 0.5
    assert_still_stepping(world)
    lab = world.viewer.gui.lab
    assert wait_until(lambda: lab.tracking.value == 0.5, timeout=10)  # the tab follows the API
    with viewer_tab(world, TOKEN) as ws:
        ws.send(gui_update(lab.tracking, value=2.0))  # beyond the range: refused in the API's words
        assert any("tracking_gain" in text for text in refusals(ws, 1))
        assert world.session.tracking_gain == 0.5
        ws.send(gui_update(lab.tracking, value=0.0))
        assert wait_until(lambda: world.session.tracking_gain == 0.0, timeout=10)
    assert httpx.get(f"{world.url}/api/realism", timeout=30).json()["tracking_gain"] == 0.0
    assert_still_stepping(world)


def test_the_live_tracking_feedback_reaches_the_twins_controller():
    """Set live under joint friction, the feedback integrates a correction on the joints at once (the
    learned guidance flying); set back to 0 it flies the feed-forward controller again, no correction."""

    def correction_after(session, steps: int) -> np.ndarray:
        for _ in range(steps):
            session.step_once()
        with session.lock:
            return session._world._controller.correction.copy()

    session = LiveSession("d4pg", initial_condition="ic1", lab_policy=None)
    session.set_realism("joint_friction")
    assert (correction_after(session, 10) == 0).all()
    assert session.set_tracking_gain(0.5) == 0.5
    assert np.abs(correction_after(session, 10)[0, 3:5]).max() > 1e-4
    session.set_tracking_gain(0.0)
    assert (correction_after(session, 3) == 0).all() and session.config.tracking_gain == 0.0
    with pytest.raises(ValueError, match="tracking_gain"):
        session.set_tracking_gain(float("nan"))
    assert session.tracking_gain == 0.0
