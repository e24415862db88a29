"""The server closed to cross-site control, oversized and mistyped requests, and crafted viewer
messages: a real server (uvicorn, the LiveSession over the pymunk twin, viser) on loopback,
attacked with httpx and raw websockets. After every attack the world is unchanged and still
stepping, and every control of the panel is as it was."""

from __future__ import annotations

import json
import logging
import time

import httpx
import msgspec
import pytest
import websockets.sync.client
from support.sessions import TEST_SESSION, fresh_episode
from support.viewer_client import SUBPROTOCOL, camera_message, drag_message, encode, gui_update, received, viewer
from support.waiting import wait_until
from viser import _messages
from websockets.exceptions import ConnectionClosed, InvalidStatus

from app.access.viewer_guard import decode_frame
from app.server import PlaygroundServer, ServerOptions
from app.session.limits import MAX_BODY_BYTES
from app.session.schemas import MAX_TARGET_SPIN_DEG_S
from policies.registry import SHIPPED_WEIGHTS
from sim import params as P

TOKEN = "security-test-token"
GOOD = {"Authorization": f"Bearer {TOKEN}"}
JSON = {"Content-Type": "application/json"}
EVIL = "http://evil.example"
LAB_ORIGIN = "http://lab.example:9000"
LAB_HOST = "lab.example"
POSTS = {
    "/api/pause": None,
    "/api/resume": None,
    "/api/reset": {"preset": "ic3"},
    "/api/step": {"steps": 2},
    "/api/spin": {"deg_per_s": 12},
    "/api/speed": {"factor": 3},
    "/api/policy": {"name": "random"},
    "/api/perturb": {"kind": "move", "body": "chaser", "x": 1.0, "y": 0.7, "angle_deg": 45},
}


@pytest.fixture(scope="module")
def classroom():
    """Classroom mode on loopback (``--token``), one extra origin and host name allowed."""
    options = ServerOptions(token=TOKEN, allow_origins=(LAB_ORIGIN,), allow_hosts=(LAB_HOST,))
    with PlaygroundServer(options, **TEST_SESSION) as server:
        yield server


@pytest.fixture(scope="module")
def open_server():
    """The default: loopback, no token, every tab steers."""
    with PlaygroundServer(**TEST_SESSION) as server:
        yield server


@pytest.fixture()
def world(classroom):
    """``classroom``, running from a fresh IC 1 episode at 1x with the zero policy (which never
    thrusts, so the chaser stays exactly where it is while the loop runs)."""
    return fresh(classroom)


def fresh(server):
    fresh_episode(server.session)
    return server


def state(server) -> dict:
    """What an attack might change: settings, the chaser's state, the target's position and spin."""
    s = server.session.snapshot()
    settings = {k: s[k] for k in ("episode_id", "paused", "speed", "policy", "initial_condition", "auto_restart")}
    return {**settings, "chaser": s["chaser"], "target": (s["target"]["x"], s["target"]["y"], s["target"]["omega"])}


def handles(server) -> dict:
    """Every input handle of the panel: its fields, callback lists by length."""
    out = {}
    for uuid, handle in server.viewer.server.gui._gui_input_handle_from_uuid.items():
        fields = {k: v for k, v in vars(handle._impl).items() if k not in ("update_timestamp", "sync_cb")}
        out[uuid] = {k: (len(v) if isinstance(v, list) else v) for k, v in fields.items()}
    return out


def assert_untouched(server, before: dict, panel: dict | None = None) -> None:
    """The world and the panel are as ``before`` and ``panel``, and the loop still steps."""
    assert state(server) == before
    if panel is not None:
        assert handles(server) == panel
    t0 = server.session.time
    assert wait_until(lambda: server.session.time > t0 + 0.1, timeout=5), "the world stopped stepping"


def ws_url(server, path: str) -> str:
    return server.url.replace("http://", "ws://") + path


# ---------------------------------------------------------------------------------------- Origin
@pytest.mark.parametrize("mode", ["classroom", "open"])
def test_a_page_of_another_site_cannot_steer(request, mode):
    server = fresh(request.getfixturevalue("classroom" if mode == "classroom" else "open_server"))
    before = state(server)
    with httpx.Client(base_url=server.url, headers=GOOD, timeout=30) as api:
        for path, body in POSTS.items():
            for content_type in ("text/plain", "application/json"):
                content = json.dumps(body or {}).encode()
                headers = {"Origin": EVIL, "Content-Type": content_type}
                reply = api.post(path, content=content, headers=headers)
                assert reply.status_code == 403, (path, reply.text)
                assert "--allow-origin http://evil.example" in reply.json()["detail"]
    assert_untouched(server, before)


def test_own_and_allowed_origins_and_scripts_may_steer(world):
    session = world.session
    with httpx.Client(base_url=world.url, headers=GOOD, timeout=30) as api:
        for origin in (world.url, LAB_ORIGIN, None):
            headers = {} if origin is None else {"Origin": origin}
            reply = api.post("/api/spin", json={"deg_per_s": 7.5}, headers=headers)
            assert reply.status_code == 200, (origin, reply.text)
            session.set_target_spin(0.0)
        assert api.get("/api/state", headers={"Origin": EVIL}).status_code == 200  # reading is not steering


@pytest.mark.parametrize("path", ["/api/stream", "/viser"])
def test_websockets_from_another_site_are_refused(world, path):
    before = state(world)
    with pytest.raises(InvalidStatus) as refused:
        websockets.sync.client.connect(ws_url(world, path), origin=EVIL, subprotocols=[SUBPROTOCOL], open_timeout=10)
    assert refused.value.response.status_code == 403
    assert b"--allow-origin" in refused.value.response.body
    with websockets.sync.client.connect(
        ws_url(world, path), origin=world.url, subprotocols=[SUBPROTOCOL], open_timeout=10
    ) as ws:
        assert ws.recv(timeout=10)  # the page's own origin is served
    assert_untouched(world, before)


# ---------------------------------------------------------------------------------------- Host
def test_a_foreign_host_name_is_refused(world):
    """DNS rebinding: a page whose name now points at this machine still sends its own Host."""
    before = state(world)
    with httpx.Client(base_url=world.url, headers=GOOD, timeout=30) as api:
        for path in ("/", "/api/state", "/viser/"):
            reply = api.get(path, headers={"Host": f"evil.example:{world.port}"})
            assert reply.status_code == 403 and "--allow-host evil.example" in reply.json()["detail"], path
        assert api.post("/api/pause", headers={"Host": "evil.example"}).status_code == 403
        for host in (f"localhost:{world.port}", f"127.0.0.1:{world.port}", f"{LAB_HOST}:9000"):
            assert api.get("/api/state", headers={"Host": host}).status_code == 200, host
    with pytest.raises(InvalidStatus):
        websockets.sync.client.connect(
            ws_url(world, "/viser"), additional_headers={"Host": "evil.example"}, open_timeout=10
        )
    assert_untouched(world, before)


# ---------------------------------------------------------------------------------------- bodies
def test_a_huge_body_is_refused_before_it_is_read_or_the_token_checked(world):
    before = state(world)
    with httpx.Client(base_url=world.url, timeout=60) as api:
        for headers in ({}, GOOD):  # 413, not 401: the body is refused before the token is looked at
            reply = api.post(
                "/api/spin", content=b"x" * (20 * 1024 * 1024), headers={"Content-Type": "application/json", **headers}
            )
            assert reply.status_code == 413 and len(reply.content) < 200, reply.text[:300]
            assert str(MAX_BODY_BYTES) in reply.json()["detail"]

        def chunks():  # no Content-Length: counted while it arrives
            for _ in range(8):
                yield b" " * (MAX_BODY_BYTES // 4)

        assert api.post("/api/spin", content=chunks(), headers=GOOD).status_code == 413
        fits = b'{"deg_per_s": 1' + b" " * (MAX_BODY_BYTES - 100) + b"}"
        assert (
            api.post("/api/spin", content=fits, headers={"Content-Type": "application/json", **GOOD}).status_code == 200
        )
    world.session.set_target_spin(before["target"][2])
    assert_untouched(world, before)


def test_error_replies_quote_only_an_excerpt_of_a_bad_value(world):
    before = state(world)
    with httpx.Client(base_url=world.url, headers=GOOD, timeout=30) as api:
        for body in ({"deg_per_s": "9" * 30_000}, {"name": "p" * 30_000}, {"preset": "x" * 30_000}):
            path = {"deg_per_s": "/api/spin", "name": "/api/policy", "preset": "/api/reset"}[next(iter(body))]
            reply = api.post(path, json=body)
            assert reply.status_code == 422 and len(reply.content) < 1500, (path, len(reply.content))
    assert_untouched(world, before)


@pytest.mark.parametrize(
    "path, body",
    [
        ("/api/spin", {"deg_per_s": "5"}),
        ("/api/spin", {"deg_per_s": True}),
        ("/api/speed", {"factor": "2"}),
        ("/api/speed", {"factor": False}),
        ("/api/step", {"steps": "5"}),
        ("/api/step", {"steps": True}),
        ("/api/step", {"steps": 2.5}),
        ("/api/reset", {"preset": "random", "seed": "7"}),
        ("/api/perturb", {"kind": "impulse", "body": "chaser", "impulse_x": "0.1", "impulse_y": 0}),
    ],
)
def test_strings_and_booleans_are_not_numbers(world, path, body):
    before = state(world)
    reply = httpx.post(f"{world.url}{path}", json=body, headers=GOOD, timeout=30)
    assert reply.status_code == 422, reply.text
    field = next(k for k in body if k not in ("kind", "body", "preset"))
    assert field in reply.json()["detail"]
    assert_untouched(world, before)


# ---------------------------------------------------------------------------------------- the viewer
def notifications(ws, seconds: float) -> list[dict]:
    """Notifications (``{title, body, ...}``) the tab is shown in ``seconds``."""
    return [m["props"] for m in received(ws, seconds) if m["type"] == "NotificationShowMessage"]


def crafted(gui) -> list[bytes]:
    """Messages a crafted tab might send: handle fields, presses, bad and good-looking values, a drag."""
    return [
        gui_update(gui.control.top_view, update_cb=[]),
        gui_update(gui.control.top_view, removed=True),
        gui_update(gui.control.pause, update_cb=[]),
        gui_update(gui.control.pause, disabled=True),
        gui_update(gui.control.spin, min=-1000.0, max=1000.0),
        gui_update(gui.control.pause, value=True),
        gui_update(gui.control.reset, value=True),
        gui_update(gui.control.push, value=True),
        gui_update(gui.control.policy, value=str(SHIPPED_WEIGHTS)),
        gui_update(gui.control.policy, value="/etc/passwd"),
        gui_update(gui.control.policy, value="random"),
        gui_update(gui.control.spin, value=12.0),
        gui_update(gui.control.spin, value="abc"),
        gui_update(gui.control.speed, value=5.0),
        gui_update(gui.control.seed, value=1e308),
        gui_update(gui.control.initial_condition, value="bogus"),
        gui_update(gui.control.auto_restart, value=True),
        gui_update(gui.episodes.ghost.start, value=True),
        gui_update(gui.episodes.ghost.clear, value=True),
        drag_message("start", (1.2, 1.2), (1.6, 1.0)),
        drag_message("end", (1.2, 1.2), (1.6, 1.0)),
    ]


def test_a_read_only_tab_changes_nothing_not_even_a_control(world):
    gui = world.viewer.gui
    world.session.set_auto_restart(False)
    before, panel = state(world), handles(world)
    dropped = world.guard.dropped_messages
    with viewer(world) as ws:
        for message in crafted(gui):
            ws.send(message)
        assert wait_until(lambda: any(n["title"] == "Watching (read-only)" for n in notifications(ws, 0.5)), 15)
        (client,) = world.viewer.server.get_clients().values()
        ws.send(gui_update(gui.control.orbit, value=True))  # this tab turns orbiting on (else the camera is locked)
        assert wait_until(lambda: any(n["title"] == "Orbiting on" for n in notifications(ws, 0.5)), 15)

        def orbited():  # the person moves the camera away (the viewer fits the top view once first)
            ws.send(camera_message(position=(0.5, 0.5, 3.0)))
            received(ws, 0.3)
            return tuple(client.camera.position) == (0.5, 0.5, 3.0)

        assert wait_until(orbited, timeout=10)
        ws.send(gui_update(gui.control.top_view, value=True))  # Top view, acting on this tab alone, brings it back
        assert wait_until(lambda: any(m["type"] == "SetCameraPositionMessage" for m in received(ws, 0.5)), timeout=10)
    assert world.guard.dropped_messages == dropped + len(crafted(gui))
    assert len(gui.control.pause._impl.update_cb) == 1 and not gui.control.top_view._impl.removed
    assert_untouched(world, before, panel)


def test_a_controlling_tab_may_set_values_only_and_only_valid_ones(world):
    gui = world.viewer.gui
    before, panel = state(world), handles(world)
    with viewer(world, TOKEN) as ws:
        for message in crafted(gui)[:5]:  # updates of other fields than the value: dropped for every tab
            ws.send(message)
        bad = [
            (gui.control.policy, str(SHIPPED_WEIGHTS)),  # a path, even to real weights, is not a policy name
            (gui.control.spin, "abc"),
            (gui.control.speed, 50.0),
            (gui.control.seed, 1e308),
            (gui.control.initial_condition, "bogus"),
            (gui.control.auto_restart, "yes"),
            (gui.control.pause, "click"),
        ]
        for handle, value in bad:
            ws.send(gui_update(handle, value=value))
        refused = []

        def all_refused():
            refused.extend(n for n in notifications(ws, 0.5) if n["title"] == "Not applied")
            return len(refused) >= len(bad)

        assert wait_until(all_refused, timeout=15), refused
        assert any("policy" in n["body"] for n in refused)
        assert_untouched(world, before, panel)

        ws.send(gui_update(gui.control.spin, value=12.0))  # a valid value from this tab does act
        assert wait_until(lambda: abs(world.session.snapshot()["target_spin"] - 12.0 * P.DEG) < 1e-9)
    world.session.set_target_spin(before["target"][2])


def test_the_viewer_and_the_api_refuse_a_value_in_the_same_words(world):
    rules = {handle._impl.uuid: rule for handle, rule in world.viewer.gui.inputs()}
    gui = world.viewer.gui
    cases = [
        (gui.control.spin, 25.0, "/api/spin", {"deg_per_s": 25.0}),
        (gui.control.speed, 0.1, "/api/speed", {"factor": 0.1}),
        (gui.control.policy, "../../etc/passwd", "/api/policy", {"name": "../../etc/passwd"}),
        (gui.control.seed, -1, "/api/reset", {"preset": "random", "seed": -1}),
    ]
    for handle, value, path, body in cases:
        with pytest.raises(ValueError) as viewer_refusal:
            rules[handle._impl.uuid](value)
        reply = httpx.post(f"{world.url}{path}", json=body, headers=GOOD, timeout=30)
        assert reply.status_code == 422 and str(viewer_refusal.value) in reply.json()["detail"], path


def test_the_viewer_admits_only_the_relay(world):
    """The viser server listens on loopback, where any page could reach it: without the relay's
    key its connection is closed and its messages never act."""
    before, panel = state(world), handles(world)
    direct = f"ws://127.0.0.1:{world.viewer.port}/"
    with (
        websockets.sync.client.connect(direct, subprotocols=[SUBPROTOCOL], open_timeout=10) as ws,
        pytest.raises(ConnectionClosed),
    ):
        ws.send(camera_message())
        ws.send(gui_update(world.viewer.gui.control.pause, value=True))
        ws.send(drag_message("start", (1.2, 1.2), (1.6, 1.0)))
        for _ in range(100):
            ws.recv(timeout=5)
    assert_untouched(world, before, panel)


MALFORMED = {
    "text frame": "hello",
    "not msgpack": b"\xc1\xc1\xc1 garbage",
    "no type": msgspec.msgpack.encode({"uuid": "x"}),
    "unknown type": msgspec.msgpack.encode({"type": "NoSuchMessage"}),
    "wrong field type": msgspec.msgpack.encode(
        {**msgspec.msgpack.decode(camera_message()), "fov": "wide", "image_height": 1e308}
    ),
    "missing fields": msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": "x"}),
    "non-finite camera": msgspec.msgpack.encode({**msgspec.msgpack.decode(camera_message()), "fov": float("nan")}),
}


def test_malformed_viewer_frames_close_that_tab_with_one_log_line(open_server, caplog, capfd):
    server = fresh(open_server)
    before = state(server)
    for name, frame in MALFORMED.items():
        caplog.clear()
        with caplog.at_level(logging.DEBUG), viewer(server) as ws:
            ws.send(frame)
            with pytest.raises(ConnectionClosed):
                for _ in range(1000):
                    ws.recv(timeout=5)
            assert ws.close_code == 1008, name
            time.sleep(0.2)
        problems = [r for r in caplog.records if r.levelno >= logging.WARNING]
        assert len(problems) == 1 and "malformed" in problems[0].getMessage(), (name, problems)
        assert not any(r.exc_info for r in caplog.records), name
    assert "Traceback" not in capfd.readouterr().err
    with pytest.raises(Exception, match="text frame"):
        decode_frame("hello")
    assert_untouched(server, before)


# ---------------------------------------------------------------------------------------- model card
def test_the_model_card_route_serves_the_card_and_its_figures_only(world):
    if "d4pg" not in world.session.policy_names():
        pytest.skip("no trained policy is shipped")
    world.session.set_policy("d4pg")
    try:
        with httpx.Client(base_url=world.url, timeout=30) as api:
            assert api.get("/model-card/").status_code == 200
            for other in ("d4pg.pt", "model_card.json", "MODEL_CARD.md", "../trained/d4pg.pt", "%2e%2e/registry.py"):
                assert api.get(f"/model-card/{other}").status_code == 404, other
    finally:
        world.session.set_policy("zero")


@pytest.mark.slow
def test_the_guard_forgets_the_controls_viser_removed(world):
    """A tab in presentation mode has a "Leave presentation mode" button of its own; once the tab
    left presentation mode, or closed, the guard no longer knows that button, and a press on it
    does nothing."""
    guard, presentation, present = world.viewer.guard, world.viewer.presentation, world.viewer.gui.control.present
    before, tabs = guard.allowed, set(world.viewer.server.get_clients())
    with viewer(world, TOKEN) as ws:
        assert wait_until(lambda: set(world.viewer.server.get_clients()) - tabs, timeout=10)
        (tab,) = set(world.viewer.server.get_clients()) - tabs
        ws.send(gui_update(present, value=True))
        assert wait_until(lambda: presentation.active(tab), timeout=10)
        added = guard.allowed - before  # the overlay's shared controls and its own "Leave presentation mode"
        (leave,) = added & guard.per_tab
        assert len(added) == len(world.viewer.gui.control.overlay(tab)) + 1 == 8  # start, policy, five buttons, leave
        ws.send(encode(_messages.GuiUpdateMessage(leave, {"value": True})))
        assert wait_until(lambda: not presentation.active(tab), timeout=10)
        assert wait_until(lambda: guard.allowed == before, timeout=10)  # the overlay's removal lands after the flag
        ws.send(encode(_messages.GuiUpdateMessage(leave, {"value": True})))  # the removed button: dropped
        ws.send(gui_update(present, value=True))
        assert wait_until(lambda: presentation.active(tab), timeout=10)
        (again,) = (guard.allowed - before) & guard.per_tab
        assert again != leave
    assert wait_until(lambda: guard.allowed == before, timeout=10)  # closed while presenting
    assert not presentation.active(tab)


# ---------------------------------------------------------------------------------------- edge cases
ANSWER = "/api/lessons/answer"


def test_a_lone_surrogate_or_bad_utf8_in_a_body_is_a_short_422_and_the_connection_keeps_working(world):
    before = state(world)
    bad_bodies = (
        b'{"name": "\\ud800"}',  # a lone surrogate as a value
        b'{"\\udfff": 1}',  # as a key
        b'{"choice": "\\ud800", "key": "k"}',
        b'{"choice": "\xff\xfe"}',  # not UTF-8 at all
    )
    with httpx.Client(base_url=world.url, timeout=30) as api:
        for path in (*POSTS, ANSWER):
            for content in bad_bodies:
                reply = api.post(path, content=content, headers={"Content-Type": "application/json", **GOOD})
                assert reply.status_code == 422, (path, content, reply.text)
                detail = reply.json()["detail"]
                assert len(reply.content) < 200 and ("surrogate" in detail or "UTF-8" in detail), detail
                assert reply.headers.get("connection") != "close", "the connection stays open"
                assert api.get("/api/state").status_code == 200, "the next request on it is served"
        paired = api.post("/api/policy", content=b'{"name": "\\ud83d\\ude00"}', headers={**JSON, **GOOD})
        assert paired.status_code == 422 and "😀" in paired.text, "a pair is a character: an unknown policy"
    assert_untouched(world, before)


@pytest.mark.slow
def test_one_client_answers_at_most_once_per_connected_tab(world):
    runner = world.viewer.lessons
    with httpx.Client(base_url=world.url, timeout=30) as api:
        assert api.post("/api/lessons/start", json={"lesson": "push"}, headers=GOOD).status_code == 200
        assert api.post("/api/lessons/advance", headers=GOOD).json()["step"] == "predict"
        paused = state(world)
        with viewer(world) as ws:
            (client_id,) = world.viewer.server.get_clients()
            key = runner.answer_key(client_id)
            for i in range(200):  # one script, many posts: one tab's answer, the last one
                assert api.post(ANSWER, json={"choice": i % 3, "key": key}).status_code == 200
            assert api.get("/api/lessons/current").json()["answers_total"] == 1
            assert runner._counts == [0, 1, 0]
            for body in ({"choice": 0, "key": "made-up"}, {"choice": 0, "key": key + "x"}):
                reply = api.post(ANSWER, json=body)
                assert reply.status_code == 403 and "no connected viewer tab" in reply.json()["detail"]
            assert api.post(ANSWER, json={"choice": 0}).status_code == 422, "an answer names its tab's key"
            assert api.get("/api/lessons/current").json()["answers_total"] == 1
            ws.close()
        assert wait_until(lambda: not world.viewer.server.get_clients(), timeout=10)
        assert wait_until(lambda: api.post(ANSWER, json={"choice": 1, "key": key}).status_code == 403, timeout=10)
        assert api.get("/api/lessons/current").json()["answers_total"] == 0, "a tab that left takes its answer"
        assert state(world) == paused
    runner.stop()
    fresh_episode(world.session)
    assert_untouched(world, state(world))


def test_the_token_is_checked_before_the_body_is_parsed(world):
    before = state(world)
    malformed = {"Content-Type": "application/json"}
    with httpx.Client(base_url=world.url, timeout=30) as api:
        for path in (*POSTS, "/api/realism", "/api/manual", "/api/lessons/start"):
            for content in (b'{"oops', b"[1, 2", b'{"deg_per_s": "x"}'):
                assert api.post(path, content=content, headers=malformed).status_code == 401, path
                wrong = {**malformed, "Authorization": "Bearer wrong"}
                assert api.post(path, content=content, headers=wrong).status_code == 403, path
                if path not in ("/api/pause", "/api/resume"):  # routes without a body ignore it
                    reply = api.post(path, content=content, headers={**malformed, **GOOD})
                    assert reply.status_code == 422, (path, reply.text)
        assert api.post(ANSWER, content=b'{"oops', headers=malformed).status_code == 422, "answering is open"
    assert_untouched(world, before)


def test_a_deeply_nested_viewer_frame_closes_with_1008_and_one_log_line(open_server, caplog, capfd):
    server = fresh(open_server)
    before = state(server)
    nested = b"\x81\xa4type" + b"\x91" * 1000 + b"\xc0"  # a 1 KB map whose "type" is 1000 lists deep
    with caplog.at_level(logging.DEBUG), viewer(server) as ws:
        ws.send(nested)
        with pytest.raises(ConnectionClosed):
            for _ in range(1000):
                ws.recv(timeout=5)
        assert ws.close_code == 1008
        time.sleep(0.2)
    problems = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(problems) == 1 and "nested too deep" in problems[0].getMessage(), problems
    assert "Traceback" not in capfd.readouterr().err
    assert_untouched(server, before)


class Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


@pytest.mark.parametrize("path", ["/api/stream", "/viser"])
def test_an_invalid_utf8_text_frame_logs_one_line(open_server, path, capfd):
    server = fresh(open_server)
    before = state(server)
    handler, log = Records(), logging.getLogger("uvicorn.error")
    log.addHandler(handler)
    try:
        with websockets.sync.client.connect(ws_url(server, path), subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
            ws.send(b"\xff\xfe not UTF-8", text=True)
            with pytest.raises(ConnectionClosed):
                for _ in range(1000):
                    ws.recv(timeout=5)
            assert ws.close_code == 1007
        time.sleep(0.2)
    finally:
        log.removeHandler(handler)
    assert [r.getMessage() for r in handler.records] == [
        "a websocket text frame that is not UTF-8 was refused (closed with 1007)"
    ]
    assert not any(r.exc_info for r in handler.records)
    assert "Traceback" not in capfd.readouterr().err
    assert_untouched(server, before)


def test_errors_name_the_routes_own_ranges_and_integers_refuse_whole_floats(world):
    before, realism = state(world), world.session.realism
    with httpx.Client(base_url=world.url, headers=GOOD, timeout=30) as api:
        extra = api.post("/api/manual", json={"x": 1})
        assert extra.status_code == 422 and "allowed range" not in extra.json()["detail"], extra.text
        spin = api.post("/api/spin", json={"deg_per_s": 1e6}).json()["detail"]
        assert f"allowed range {-MAX_TARGET_SPIN_DEG_S:g} to {MAX_TARGET_SPIN_DEG_S:g} deg/s" in spin
        moved = api.post("/api/perturb", json={"kind": "move", "body": "chaser", "x": 99.0, "y": 1, "angle_deg": 0})
        assert f"allowed range 0 to {P.TABLE_X:g} m" in moved.json()["detail"]
        for path, body, field in (
            ("/api/step", {"steps": 2.0}, "steps"),
            ("/api/reset", {"preset": "random", "seed": 7.0}, "seed"),
            ("/api/realism", {"settings": {"action_delay_steps": 1.0}}, "action_delay_steps"),
            ("/api/realism", {"settings": {"action_delay_steps": True}}, "action_delay_steps"),
            (ANSWER, {"choice": 1.0, "key": "k"}, "choice"),
        ):
            reply = api.post(path, json=body)
            assert reply.status_code == 422 and field in reply.json()["detail"], (path, reply.text)
        delay = api.post("/api/realism", json={"settings": {"action_delay_steps": 1.0}}).json()["detail"]
        assert "allowed range 0 to 10 guidance steps" in delay
    assert world.session.realism == realism
    assert_untouched(world, before)
