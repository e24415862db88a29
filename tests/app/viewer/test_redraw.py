"""The viewer redraws only what changed (a real server, a real viser viewer, a websocket client
counting what it receives): a paused world's scene is drawn once and then not again, and a move
or a step while paused is drawn at once."""

from __future__ import annotations

import contextlib
import io
import time

import httpx
import viser
from support.sessions import TEST_SESSION
from support.viewer_client import received, viewer
from support.waiting import wait_until

from app.server import PlaygroundServer
from app.session.live import LiveSession
from app.viewer.scene.bodies import PlaygroundScene

SCENE_MESSAGES = {"SetPositionMessage", "SetOrientationMessage", "SceneNodeUpdateMessage"}
"""viser's messages that move a scene node or change its props."""


def scene_messages(ws, seconds: float) -> int:
    return sum(m["type"] in SCENE_MESSAGES for m in received(ws, seconds))


def test_the_scene_knows_when_a_frame_would_draw_nothing_new():
    """On a viser server of its own, drawn only here (no render thread), from a session not running."""
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene, session = PlaygroundScene(server), LiveSession("zero", initial_condition="ic1")
        scene.update(session.frame())
        scene.update(session.frame(), now=time.monotonic() + 1.0)  # the trails' points sent
        assert scene.unchanged(session.frame()), "not running: the same instant"
        session.step_once()
        assert not scene.unchanged(session.frame()), "a step moves time on"
        scene.update(session.frame(), now=time.monotonic() + 2.0)
        assert scene.unchanged(session.frame())
        session.set_pose("target", 2.0, 1.0, 0.3)
        assert not scene.unchanged(session.frame()), "a move while paused"
        scene.update(session.frame(), now=time.monotonic() + 3.0)
        assert scene.unchanged(session.frame())
        scene.show_impulse((1.0, 1.0), (0.1, 0.0), time.monotonic())
        assert not scene.unchanged(session.frame()), "an impulse arrow is fading"
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def test_a_paused_world_is_drawn_once_and_a_change_while_paused_at_once():
    options = dict(TEST_SESSION, policy="classical")  # the chaser flies, so every frame moves something
    with (
        PlaygroundServer(**options) as server,
        httpx.Client(base_url=server.url, timeout=30) as api,
        viewer(server) as ws,
    ):
        received(ws, 1.0)  # the scene as it is, on connecting
        assert scene_messages(ws, 1.0) > 10, "a flying world is redrawn many times a second"
        assert api.post("/api/pause").status_code == 200
        time.sleep(0.5)
        received(ws, 0.5)  # the last frames before the pause
        assert scene_messages(ws, 1.5) == 0, "nothing changes, nothing is sent"
        move = {"kind": "move", "body": "chaser", "x": 1.0, "y": 0.8, "angle_deg": 20.0}
        assert api.post("/api/perturb", json=move).status_code == 200
        assert scene_messages(ws, 1.0) > 0, "a move while paused is drawn"
        assert scene_messages(ws, 1.0) == 0
        assert api.post("/api/step", json={"steps": 1}).status_code == 200
        assert scene_messages(ws, 1.0) > 0, "so is a step"
        assert api.post("/api/resume").status_code == 200
        assert wait_until(lambda: scene_messages(ws, 0.5) > 3, timeout=10), "and the world running again"
