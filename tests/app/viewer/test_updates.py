"""The scene's node updates (:mod:`app.viewer.scene.updates`) send what viser's own setters send: on a
real viser server, a websocket client receives the same messages for the same moves and points, a
new tab gets them in the scene it is sent on connecting, and an unchanged pose sends nothing."""

from __future__ import annotations

import contextlib
import io
import math
import time

import numpy as np
import pytest
import viser
import websockets.sync.client
from support.viewer_client import SUBPROTOCOL, camera_message, received
from support.waiting import wait_until

from app.viewer.scene.bodies import yaw_quaternion
from app.viewer.scene.updates import set_points, set_position, set_wxyz

POSE_MESSAGES = {"SetPositionMessage", "SetOrientationMessage"}


@pytest.fixture
def server():
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


@contextlib.contextmanager
def tab(server: viser.ViserServer):
    """A viewer websocket straight to ``server``, counted as connected (and, on leaving, gone)."""
    before = len(server.get_clients())
    ws = websockets.sync.client.connect(
        f"ws://127.0.0.1:{server.get_port()}", subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=10
    )
    try:
        ws.send(camera_message())
        assert wait_until(lambda: len(server.get_clients()) > before, timeout=10)
        yield ws
    finally:
        ws.close()
        assert wait_until(lambda: len(server.get_clients()) == before, timeout=10)


def arriving(ws, keep, count: int, timeout: float = 10.0) -> list:
    """The first ``count`` items ``keep`` makes of the messages ``ws`` receives (a list from a list of
    messages), waiting up to ``timeout`` [s] for them, so a slow server's late batch is not missed."""
    got, end = [], time.monotonic() + timeout
    while len(got) < count and time.monotonic() < end:
        got += keep(received(ws, 0.1))
    assert len(got) == count, got
    return got


def updates(messages: list[dict]) -> list[dict]:
    return [m for m in messages if m["type"] == "SceneNodeUpdateMessage"]


def poses(messages: list[dict]) -> list[tuple]:
    """(type, node name, value) of each pose message, in order."""
    key = {"SetPositionMessage": "position", "SetOrientationMessage": "wxyz"}
    return [(m["type"], m["name"], tuple(m[key[m["type"]]])) for m in messages if m["type"] in POSE_MESSAGES]


def test_the_setters_send_what_visers_own_setters_send(server):
    ours = server.scene.add_frame("/ours", show_axes=False)
    theirs = server.scene.add_frame("/theirs", show_axes=False)
    moves = [((0.1 * k, 1.0 - 0.05 * k, 0.02), yaw_quaternion(0.3 * k)) for k in range(1, 6)]
    with tab(server) as ws:
        received(ws, 0.5)  # the scene on connecting
        got = []
        for position, wxyz in moves:  # one batch each (queued moves of a node fold into the last)
            with server.atomic():
                set_position(ours, position)
                set_wxyz(ours, wxyz)
                theirs.position = position
                theirs.wxyz = wxyz
            got += arriving(ws, poses, 4)
    mine = [(kind, value) for kind, name, value in got if name == "/ours"]
    viser_s = [(kind, value) for kind, name, value in got if name == "/theirs"]
    assert len(mine) == 2 * len(moves) and mine == viser_s
    np.testing.assert_allclose(ours.position, moves[-1][0])
    np.testing.assert_allclose(ours.wxyz, moves[-1][1])


def test_an_unchanged_pose_sends_nothing_and_a_new_tab_gets_the_last_one(server):
    node = server.scene.add_frame("/node", show_axes=False)
    with tab(server) as ws:
        received(ws, 0.5)
        set_position(node, (0.5, 0.25, 0.0))
        set_wxyz(node, yaw_quaternion(math.pi / 3))
        arriving(ws, poses, 2)
        for _ in range(3):
            set_position(node, np.array([0.5, 0.25, 0.0]))
            set_wxyz(node, yaw_quaternion(math.pi / 3))
        assert poses(received(ws, 0.5)) == [], "the same pose again sends nothing"
    with tab(server) as late:
        on_connecting = [p for p in poses(received(late, 1.0)) if p[1] == "/node"]
    assert on_connecting[-2:] == [
        ("SetPositionMessage", "/node", (0.5, 0.25, 0.0)),
        ("SetOrientationMessage", "/node", tuple(yaw_quaternion(math.pi / 3))),
    ]


def test_points_are_sent_as_visers_points_setter_sends_them(server):
    segments = np.zeros((1, 2, 3))
    ours = server.scene.add_arrows("/ours", segments, (255, 0, 0), shaft_radius=0.01, head_radius=0.02)
    theirs = server.scene.add_arrows("/theirs", segments, (255, 0, 0), shaft_radius=0.01, head_radius=0.02)
    trail = server.scene.add_line_segments("/trail", np.zeros((1, 2, 3)), (0, 255, 0))
    with tab(server) as ws:
        received(ws, 0.5)
        got = []
        for k in range(1, 4):
            arrow = np.array([[[0.1 * k, 0.2, 0.05], [0.3 * k, 0.4, 0.05]]])
            set_points(ours, arrow)
            theirs.points = arrow
            set_points(trail, np.repeat(arrow, k + 1, axis=0))  # a trail grows
            got += arriving(ws, updates, 3)
            np.testing.assert_array_equal(ours.points, theirs.points)
            assert ours.points.dtype == theirs.points.dtype == np.float32
        set_points(ours, arrow)
        assert updates(received(ws, 0.5)) == [], "the same points again"
    # The arrays travel as binary attachments; the messages name the node, the field and its type.
    sent = [(m["name"], sorted(m["updates"]), m["updates"]["points"]["dtype"]) for m in got]
    assert sent.count(("/ours", ["points"], "<f4")) == sent.count(("/theirs", ["points"], "<f4")) == 3
    assert sent.count(("/trail", ["points"], "<f4")) == 3
    assert trail.points.shape == (4, 2, 3)
