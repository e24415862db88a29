"""A viewer tab without a browser: the frames a viser client sends and receives, for tests
and benchmarks that talk to the playground's ``/viser`` websocket directly."""

from __future__ import annotations

import time

import msgspec
import numpy as np
import viser
import websockets.sync.client
import zstandard
from viser import _messages

from .waiting import wait_until

SUBPROTOCOL = f"viser-v{viser.__version__}"
"""The websocket subprotocol a viser client of this version asks for."""


def encode(message: _messages.Message) -> bytes:
    """One client -> server frame."""
    return msgspec.msgpack.encode(message.as_serializable_dict())


def decode_batch(raw: bytes, decompressor: zstandard.ZstdDecompressor | None = None) -> list[dict]:
    """The messages of one server -> client frame (viser's zstd msgpack layout)."""
    decompressor = decompressor or zstandard.ZstdDecompressor()
    size = int.from_bytes(raw[:8], "little")
    compressed = int.from_bytes(raw[8:16], "little")
    inner = decompressor.decompress(raw[16 : 16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


def camera_message(position=(1.75, 1.2, 7.5)) -> bytes:
    """The camera report a browser sends on connecting (viser counts a client as connected after
    it) or when a person moves the camera (``position`` [m])."""
    return encode(
        _messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=tuple(position),
            fov=0.52,
            near=0.01,
            far=100.0,
            image_height=720,
            image_width=700,
            look_at=(1.75, 1.2, 0.0),
            up_direction=(0.0, 1.0, 0.0),
        )
    )


def drag_message(phase: str, grab: np.ndarray, pointer: np.ndarray, node: str = "/chaser/body") -> bytes:
    """The drag message a browser sends for a plain left drag on a scene node."""
    return encode(
        _messages.SceneNodeDragMessage(
            phase=phase,
            name=node,
            instance_index=None,
            start_position=(float(grab[0]), float(grab[1]), 0.05),
            start_screen_pos=(0.0, 0.0),
            end_position=(float(pointer[0]), float(pointer[1]), 0.05),
            end_screen_pos=(0.0, 0.0),
            button="left",
            modifier=None,
        )
    )


def gui_update(handle, **updates) -> bytes:
    """A GUI update for ``handle`` (a server-side viser GUI handle) naming any of its fields."""
    return encode(_messages.GuiUpdateMessage(handle._impl.uuid, updates))


def viewer(server, token: str | None = None):
    """A tab's viewer websocket through the relay, camera reported (so viser counts it connected)."""
    query = f"?token={token}" if token else ""
    ws = websockets.sync.client.connect(
        server.url.replace("http://", "ws://") + "/viser" + query,
        subprotocols=[SUBPROTOCOL],
        max_size=None,
        open_timeout=10,
    )
    ws.send(camera_message())
    assert wait_until(lambda: len(server.viewer.server.get_clients()) > 0, timeout=10)
    return ws


def received(ws, seconds: float) -> list[dict]:
    """The messages the tab receives in ``seconds``."""
    found, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            raw = ws.recv(timeout=max(0.01, end - time.monotonic()))
        except TimeoutError:
            break
        found += decode_batch(raw)
    return found
