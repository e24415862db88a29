"""Manual guidance ("You fly"): the command path and its bounds, the refusals (API and viewer),
the score term by term, and in real Chromium the keys, the handle, a scripted capture and the
leaderboard. Real server (uvicorn, LiveSession over the pymunk twin, viser) on loopback."""

from __future__ import annotations

import itertools
import math
import re
import time

import httpx
import numpy as np
import pytest
import websockets.exceptions
import websockets.sync.client
from support.browser import (
    JS_CAMERA_POSITION,
    drag_mouse,
    new_context,
    node_screen_point,
    number_box,
    wait_for_still_camera,
)
from support.sessions import TEST_SESSION, fresh_episode
from support.viewer_client import drag_message, gui_update, received, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer, ServerOptions
from app.session.limits import EASY_START, EASY_START_FIELDS
from app.session.live import LiveSession
from app.session.manual import BRAKE, KEYS, MANUAL, MANUAL_SPEED, PAD_BUTTONS, ManualGuidance, check_command
from app.session.runs import RecordedRun, RunStart
from app.session.score import TERM_LABELS, learned_run, score_markdown, start_key
from app.viewer.scene.manual import HANDLE_NAME
from sim import params as P
from sim.initial_conditions import InitialConditions
from sim.kinematics import docking_port, end_effector
from sim.realism import get_realism
from sim.task import REWARD_TERMS, evaluate, observe

JSON = {"Content-Type": "application/json"}
VIEWPORT = {"width": 1000, "height": 640}
"""Small, so software WebGL keeps up on two cores."""


# ---------------------------------------------------------------------------------------- unit
def random_observations(n: int, seed: int = 0) -> np.ndarray:
    """Observations of ``n`` random states, rates up to twice the velocity gate."""
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(0.3, 3.2, n), rng.uniform(0.3, 2.1, n), rng.uniform(-4, 4, (n, 4))])
    qd = rng.uniform(-2, 2, (n, 6)) * P.VELOCITY_LIMITS
    tp = np.column_stack([rng.uniform(0.3, 3.2, n), rng.uniform(0.3, 2.1, n), rng.uniform(-4, 4, n)])
    tv = np.zeros((n, 3))
    return observe(q, qd, tp, tv)


def test_a_held_key_never_exceeds_the_policys_bounds():
    """Every combination of held keys, with the handle far away and a pad press or the brake on
    top, gives actions within the bounds; a held key gives its axis exactly its bound."""
    manual = ManualGuidance()
    manual.active = True
    obs = random_observations(64)
    for codes in itertools.chain(itertools.combinations(KEYS, 1), itertools.combinations(KEYS, 2), [tuple(KEYS)]):
        command = np.zeros(6)
        for code in codes:
            axis, sign = KEYS[code]
            command[axis] = sign * P.ACTION_BOUNDS[axis]
        manual.set_command(check_command(command))
        for goal, pad in ((None, None), ((0.1, 2.3), next(iter(PAD_BUTTONS))), ((3.4, 0.1), BRAKE)):
            manual.set_goal(goal)
            if pad is not None:
                manual.press_pad(pad)
            action = manual(obs)
            assert action.shape == (len(obs), 6)
            assert np.all(np.abs(action) <= P.ACTION_BOUNDS), (codes, goal, pad)
            held = command != 0
            np.testing.assert_array_equal(action[:, held], np.broadcast_to(command[held], (len(obs), held.sum())))
    manual.set_command(np.zeros(6))
    manual.set_goal((3.4, 2.3))
    assert np.all(np.abs(manual(obs)) <= P.ACTION_BOUNDS)  # the handle alone, far away: clipped too


@pytest.mark.parametrize(
    "value, words",
    [
        ([float("nan"), 0, 0, 0, 0, 0], "not finite"),
        ([0, float("inf"), 0, 0, 0, 0], "not finite"),
        ([1e300, 0, 0, 0, 0, 0], "beyond ±0.02"),
        ([0, 0, 0, 0, 0, 0.1000001], "beyond ±0.1"),
        ([0, 0, 0, 0, 0], "must have 6 numbers"),
        ([0] * 7, "must have 6 numbers"),
        ("000000", "must be a list"),
        ({"x": 1}, "must be a list"),
        (None, "must be a list"),
        ([0, 0, "1", 0, 0, 0], "acceleration[2] (base rotation) must be a number, got '1'"),
        ([True, 0, 0, 0, 0, 0], "must be a number, got True"),
        ([[0], 0, 0, 0, 0, 0], "must be a number"),
    ],
)
def test_a_bad_command_is_refused_naming_the_value(value, words):
    with pytest.raises(ValueError) as err:
        check_command(value)
    assert words in str(err.value)


def test_the_score_terms_are_the_rewards_own_terms():
    """The task's reward is the sum of its terms, in the order the panel labels them."""
    assert tuple(TERM_LABELS) == REWARD_TERMS
    rng = np.random.default_rng(3)
    ic = InitialConditions.from_fields(**EASY_START_FIELDS)
    n = 200
    q = np.repeat(ic.q, n, axis=0) + rng.normal(0, 0.05, (n, 6))
    qd = rng.normal(0, 0.05, (n, 6))
    tp = np.repeat(ic.target_pose, n, axis=0)
    tv = np.zeros((n, 3))
    for variant in P.TASK_VARIANTS.values():
        result = evaluate(q, qd, tp, tv, rng.integers(0, 3, n), rng.random(n) < 0.5, np.ones(n), variant)
        assert result.reward_terms.shape == (n, len(REWARD_TERMS))
        np.testing.assert_allclose(result.reward_terms.sum(axis=1), result.reward, atol=1e-12)
        captured = result.outcome == 1
        assert captured.any() and (~captured).any()
        np.testing.assert_array_equal(result.reward_terms[captured, 1], P.CAPTURE_REWARD)


def test_manual_commands_fly_the_policys_controller_and_the_easy_start_captures():
    """Chosen, ``manual`` sets half speed and holds its command for whole guidance steps, through
    the twin's controller; with the handle on the port it captures from the easy start, and the
    live score's terms add up to the return."""
    session = LiveSession("zero", initial_condition=EASY_START)
    with pytest.raises(ValueError, match="choose it as the policy first"):
        session.manual.set_command(np.zeros(6))
    session.set_policy(MANUAL)
    assert session.snapshot()["speed"] == MANUAL_SPEED
    session.pause()
    session.manual.set_command([0.02, 0, 0, 0, 0, 0])
    record = session.step_once()
    assert (record["a_x"], record["a_y"]) == (0.02, 0.0)
    assert record["u_x"] > 0  # the controller turned it into thrust along +x
    session.manual.set_command(np.zeros(6))
    session.reset(EASY_START)
    port = docking_port(session.generalised_state()[2][None])[0]
    session.manual.set_goal(port + np.array([0.01, 0.0]))
    for _ in range(100):
        record = session.step_once()
        if record["status"] == "captured":
            break
    snap = session.snapshot()
    assert snap["outcome"] == "captured", snap["docking_distance"]
    terms = snap["return_terms"]
    assert terms["approach"] == P.MIDWAY_REWARD and terms["capture"] == P.CAPTURE_REWARD
    assert sum(terms.values()) == pytest.approx(snap["episode_return"], abs=1e-9)
    assert session.manual.state()["goal"] is not None
    session.set_policy("zero")
    assert not session.manual.state()["active"] and session.manual.state()["goal"] is None


# ---------------------------------------------------------------------------------------- API and viewer
@pytest.fixture(scope="module")
def server():
    with PlaygroundServer(**TEST_SESSION) as srv:
        yield srv


def manual_session(server):
    fresh_episode(server.session)
    server.session.set_policy(MANUAL)
    return server.session


def notices(ws, seconds: float) -> list[dict]:
    return [m["props"] for m in received(ws, seconds) if m["type"] == "NotificationShowMessage"]


def test_bad_commands_from_the_api_are_refused_and_nothing_reaches_the_physics(server):
    session = manual_session(server)
    session.step_once()  # paused at a guidance step's end: the next step takes the command below
    with httpx.Client(base_url=server.url, timeout=30.0) as api:
        assert api.post("/api/manual", json={"acceleration": [0, 0.02, 0, 0, 0, 0]}).status_code == 200
        before = session.manual.state()
        bad = [
            {"acceleration": [0.5, 0, 0, 0, 0, 0]},
            {"acceleration": [1e300, 0, 0, 0, 0, 0]},
            {"acceleration": [0, 0, 0]},
            {"acceleration": ["a", 0, 0, 0, 0, 0]},
            {"acceleration": "fast"},
            {"acceleration": [0] * 6, "extra": 1},
            {"goal": [1e9, 1.0]},
            {"goal": [1.0]},
        ]
        for body in bad:
            reply = api.post("/api/manual", json=body)
            assert reply.status_code == 422, (body, reply.text)
            assert reply.json()["detail"]
        for raw in ('{"acceleration": [NaN, 0, 0, 0, 0, 0]}', '{"acceleration": [0, Infinity, 0, 0, 0, 0]}', "{"):
            reply = api.post("/api/manual", content=raw, headers=JSON)
            assert reply.status_code == 422, raw
        assert "beyond ±0.02 m/s²" in api.post("/api/manual", json=bad[1]).json()["detail"]
        nan = api.post("/api/manual", content=b'{"acceleration": [NaN,0,0,0,0,0]}', headers=JSON)
        assert "finite" in nan.json()["detail"] and nan.json()["errors"][0]["got"] == "nan"
        assert session.manual.state() == before
        record = api.post("/api/step").json()["records"][0]
        assert [record[k] for k in ("a_x", "a_y", "a_c", "a_1", "a_2", "a_3")] == [0, 0.02, 0, 0, 0, 0]
        assert all(math.isfinite(v) for v in session.generalised_state()[0])
        for name in ("<b>x</b>", "a" * 40, "", "tab\tname", 7):
            assert api.post("/api/manual/pilot", json={"name": name}).status_code == 422, name
        assert api.post("/api/manual/pilot", json={"name": "  Ada L. "}).json()["pilot"] == "Ada L."
        assert api.post("/api/policy", json={"name": "zero"}).status_code == 200
        reply = api.post("/api/manual", json={"acceleration": [0] * 6})
        assert reply.status_code == 409 and "manual" in reply.json()["detail"]
        assert api.get("/api/manual").json()["keys"]["KeyL"] == [0, 1.0]


def test_bad_handle_drags_and_pad_presses_from_the_viewer_are_refused(server):
    session = manual_session(server)
    session.pause()
    session.manual.set_goal((1.5, 1.0))
    panel = server.viewer.gui.control.manual
    with viewer(server) as ws:  # a non-finite number is a malformed frame: the relay closes that tab
        ws.send(drag_message("start", (1.5, 1.0), (float("nan"), 1.0), node=HANDLE_NAME))
        with pytest.raises(websockets.exceptions.ConnectionClosed):
            while True:
                ws.recv(timeout=10)
    assert session.manual.state()["goal"] == [1.5, 1.0]
    dropped = server.guard.dropped_messages
    with viewer(server) as ws:
        ws.send(drag_message("start", (1.5, 1.0), (1e30, 1e30), node=HANDLE_NAME))  # off the table: refused
        ws.send(gui_update(panel.pad, value="warp"))
        ws.send(gui_update(panel.pilot, value="<script>"))
        ws.send(gui_update(panel.let_go, value="yes"))
        refused = []
        assert wait_until(lambda: refused.extend(notices(ws, 0.5)) or len(refused) >= 4, timeout=15), refused
        assert any("off the table" in n["body"] for n in refused)
        assert session.manual.state()["goal"] == [1.5, 1.0] and session.manual.pilot != "<script>"
        assert server.guard.dropped_messages == dropped + 3  # the drag passed the guard, the handle refused it
        ws.send(drag_message("update", (1.5, 1.0), (1.6, 1.1), node=HANDLE_NAME))  # a good drag acts
        assert wait_until(lambda: session.manual.state()["goal"] == [1.6, 1.1], timeout=10)
        ws.send(gui_update(panel.pad, value=BRAKE))
        assert wait_until(lambda: session.manual.state()["brake_steps"] > 0, timeout=10)


# ---------------------------------------------------------------------------------------- browser
def page_point(page, frame, name: str, offset=(0.0, 0.0)):
    """Page coordinates of a point in scene node ``name``'s frame inside the viewer iframe."""
    box = page.locator("#viewer").bounding_box()
    x, y = node_screen_point(frame, name, offset)
    return box["x"] + x, box["y"] + y


@pytest.fixture(scope="module")
def landing(server, chromium):
    context = new_context(chromium, viewport=VIEWPORT)
    page = context.new_page()
    page.set_default_timeout(120_000)  # software WebGL on a shared machine
    page.goto(f"{server.url}/")
    page.wait_for_function("() => document.getElementById('viewer').src.includes('/viser/')")
    frame = page.locator("#viewer").element_handle().content_frame()
    frame.wait_for_function("() => window.__viserMutable?.nodeRefFromName?.['/chaser/body']")
    page.wait_for_function("() => Object.keys(window.capturelabManual?.keys || {}).length > 0")
    wait_for_still_camera(frame)
    yield page, frame
    context.close()


def hold(page, key: str, seconds: float) -> None:
    page.keyboard.down(key)
    time.sleep(seconds)
    page.keyboard.up(key)


@pytest.mark.browser
def test_held_keys_move_the_chaser_and_the_arm_and_not_the_camera(server, landing):
    page, frame = landing
    session = manual_session(server)
    session.set_speed(2.0)
    page.mouse.click(*page_point(page, frame, "/table/top", (1.5, 1.0)))  # empty table: focus inside the viewer
    assert page.evaluate("() => document.activeElement.id") == "viewer"
    camera = frame.evaluate(JS_CAMERA_POSITION)
    session.reset("ic1")  # a fresh episode now (page work is slow under software WebGL)
    q0 = session.generalised_state()[0].copy()
    page.keyboard.down("KeyL")  # base +x
    assert wait_until(lambda: session.manual.state()["held"] == [P.ACTION_BOUNDS[0], 0, 0, 0, 0, 0], timeout=5)
    time.sleep(1.5)
    page.keyboard.up("KeyL")
    assert wait_until(lambda: session.manual.state()["held"] == [0.0] * 6, timeout=5)  # released: zero
    q1 = session.generalised_state()[0].copy()
    assert q1[0] - q0[0] > 0.03 and abs(q1[1] - q0[1]) < 0.01, (q1 - q0, session.snapshot()["phase"])
    hold(page, "KeyR", 1.0)  # shoulder +
    assert wait_until(lambda: session.generalised_state()[0][3] - q1[3] > 0.05, timeout=5)
    records = session.records()
    assert max(abs(r["a_x"]) for r in records) == P.ACTION_BOUNDS[0]
    assert all(abs(r["a_1"]) <= P.ACTION_BOUNDS[3] for r in records)
    np.testing.assert_allclose(frame.evaluate(JS_CAMERA_POSITION), camera, atol=1e-6)


@pytest.mark.browser
def test_dragging_the_handle_moves_the_end_effector_that_way(server, landing):
    page, frame = landing
    session = manual_session(server)
    session.set_speed(2.0)
    frame.wait_for_function(f"() => window.__viserMutable?.nodeRefFromName?.['{HANDLE_NAME}']?.visible", timeout=10_000)
    session.reset("ic1")
    time.sleep(0.5)
    ee0 = end_effector(session.generalised_state()[0][None])[0]
    drag_mouse(page, page_point(page, frame, HANDLE_NAME), page_point(page, frame, HANDLE_NAME, (0.0, -0.12)), 12)
    goal = session.manual.state()["goal"]
    assert goal is not None and goal[1] < ee0[1] - 0.06, (goal, ee0)
    assert wait_until(lambda: end_effector(session.generalised_state()[0][None])[0][1] < ee0[1] - 0.04, timeout=10)


@pytest.mark.browser
def test_a_scripted_manual_run_captures_from_the_easy_start_and_tops_the_leaderboard(server, landing):
    page, frame = landing
    session = manual_session(server)
    session.set_speed(2.0)
    name = number_box(frame, "Your name")  # the input beside the label
    name.fill("Ada")
    name.press("Tab")
    assert wait_until(lambda: session.manual.pilot == "Ada", timeout=10)
    frame.wait_for_function(f"() => window.__viserMutable?.nodeRefFromName?.['{HANDLE_NAME}']?.visible", timeout=10_000)
    session.reset(EASY_START)
    time.sleep(0.5)
    port = docking_port(session.generalised_state()[2][None])[0]
    handle = np.array(session.manual.state()["goal"] or end_effector(session.generalised_state()[0][None])[0])
    aim = port + np.array([0.01, 0.0]) - handle  # just inside the cone's apex
    drag_mouse(page, page_point(page, frame, HANDLE_NAME), page_point(page, frame, HANDLE_NAME, tuple(aim)), 15)
    assert wait_until(lambda: session.snapshot()["outcome"] == "captured", timeout=30), session.snapshot()
    entry = wait_until(lambda: session.leaderboard.entries(), timeout=10)[0]
    assert entry["pilot"] == "Ada" and entry["outcome"] == "captured" and entry["start"] == EASY_START
    board = frame.get_by_text("Leaderboard", exact=False).first
    assert wait_until(lambda: "Ada" in frame.locator("body").inner_text(), timeout=10), board
    learned = wait_until(lambda: session.leaderboard.entries()[0]["learned"], timeout=60)
    assert "episode_return" in learned and math.isfinite(learned["episode_return"])
    with httpx.Client(base_url=server.url) as api:
        top = api.get("/api/leaderboard").json()["entries"][0]
    assert top["pilot"] == "Ada" and top["learned"]["policy"] == "d4pg"


# ---------------------------------------------------------------------------------------- classroom mode
TOKEN = "manual-classroom-42"


def test_in_classroom_mode_a_read_only_tab_cannot_fly_by_hand():
    """Without the token the page's key commands (POST /api/manual), a handle drag and a pad press
    from a watching tab are refused and change nothing; with the token they act."""
    with PlaygroundServer(ServerOptions(token=TOKEN), **TEST_SESSION) as classroom:
        session = manual_session(classroom)
        session.manual.set_goal((1.5, 1.0))
        before = session.manual.state()
        with httpx.Client(base_url=classroom.url, timeout=30.0) as api:
            command = {"acceleration": [0.02, 0, 0, 0, 0, 0]}
            assert api.post("/api/manual", json=command).status_code == 401
            assert api.post("/api/manual/pilot", json={"name": "Eve"}).status_code == 401
            dropped = classroom.guard.dropped_messages
            with viewer(classroom) as ws:  # no token: a watching tab
                panel = classroom.viewer.gui.control.manual
                ws.send(drag_message("start", (1.5, 1.0), (1.7, 1.1), node=HANDLE_NAME))
                ws.send(gui_update(panel.pad, value=BRAKE))
                ws.send(gui_update(panel.pilot, value="Eve"))
                assert wait_until(lambda: classroom.guard.dropped_messages >= dropped + 3, timeout=15)
                assert any(n["title"] == "Watching (read-only)" for n in notices(ws, 1.0))
            assert session.manual.state() == before
            good = {"Authorization": f"Bearer {TOKEN}"}
            assert api.post("/api/manual", json=command, headers=good).json()["held"][0] == 0.02


@pytest.mark.slow
def test_the_learned_reference_flies_the_episodes_own_start_and_lab_condition():
    """The leaderboard's reference is flown from the recorded start, target spin override
    included, under the lab condition the episode ended in; each start and condition is its
    own cached reference."""
    config = LiveSession().config
    plain = RecordedRun(RunStart("random", None, 11))
    spun = RecordedRun(RunStart("random", None, 11, target_spin=math.radians(-3.0)))
    ideal, delay = get_realism("ideal"), get_realism("delay")
    keys = {start_key(run, condition) for run in (plain, spun) for condition in (ideal, delay)}
    assert len(keys) == 4
    runs = {
        (name, condition.name): learned_run(run, config, condition)
        for name, run in (("plain", plain), ("spun", spun))
        for condition in (ideal, delay)
    }
    for run in runs.values():
        assert run["policy"] == "d4pg" and math.isfinite(run["episode_return"])
        assert run["outcome"] in ("captured", "collided", "off_table", "timeout")
    returns = {key: run["episode_return"] for key, run in runs.items()}
    assert returns[("spun", "ideal")] != returns[("plain", "ideal")]
    assert returns[("plain", "delay")] != returns[("plain", "ideal")]
    # Flown again, a reference is the same (the cache is of a deterministic run).
    assert learned_run(spun, config, ideal)["episode_return"] == returns[("spun", "ideal")]


def test_leaving_manual_gives_back_the_speed_it_had():
    session = LiveSession("zero", initial_condition=EASY_START)
    session.set_speed(2.0)
    session.set_policy(MANUAL)
    assert session.snapshot()["speed"] == MANUAL_SPEED
    session.set_policy("zero")
    assert session.snapshot()["speed"] == 2.0, "the speed before manual comes back"
    session.set_policy(MANUAL)
    session.set_speed(1.5)  # a person chose a speed while flying: it stays
    session.set_policy("classical")
    assert session.snapshot()["speed"] == 1.5
    session.set_policy("zero")
    assert session.snapshot()["speed"] == 1.5, "only leaving manual gives a speed back"


def test_every_score_row_shows_its_label_and_its_value():
    terms = {key: -0.25 * (i + 1) for i, key in enumerate(REWARD_TERMS)}
    rows = score_markdown(terms, 12.5).splitlines()[4:-1]  # the term rows, between the head and the total
    assert len(rows) == len(REWARD_TERMS)
    for row, key in zip(rows, REWARD_TERMS, strict=True):
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", row)[1:-1]]
        assert cells == [TERM_LABELS[key], f"{terms[key]:+.2f}"], row
    assert "(|h|)" in TERM_LABELS["post_capture_spin"], "the label keeps its symbol, escaped in the table"
