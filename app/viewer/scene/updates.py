"""Scene-node updates the live scene makes every redraw, without viser's per-assignment checks.

viser's ``position`` and ``wxyz`` setters cast the value and compare it with the node's current
one by ``np.allclose``; its ``points`` setter casts through the props' type hints (comparing
``typing`` generics) and compares by ``np.array_equal``. On a few numbers those checks are most
of a setter's cost, and the live scene and its ghost make up to twenty such assignments a
redraw, 24 to 45 redraws a second in every world. These functions queue the same messages
through the same scene queue (so every tab and a recording see them), skipping an update that
changes nothing by comparing plain floats (a pose) or the float32 array as stored (points); one flying world's scene redraw costs about 0.4 of what
it did with viser's setters (``bench/scene_redraw.py``; ``docs/architecture.md``, *Worlds*).

They reach into viser's node handle (``_impl``) and its message types; ``viser`` is pinned to
one version in ``pyproject.toml``, and ``tests/app/viewer/test_updates.py`` checks them against
viser's own setters.
"""

from __future__ import annotations

import numpy as np
import viser
from viser import _messages


def set_position(handle: viser.SceneNodeHandle, position) -> None:
    """Move ``handle`` to ``position`` (x, y, z) [m] in its parent's frame; nothing is sent if it is there."""
    impl = handle._impl
    value = (float(position[0]), float(position[1]), float(position[2]))
    current = impl.position
    if value[0] == current[0] and value[1] == current[1] and value[2] == current[2]:
        return
    current[:] = value
    impl.api._queue_scene_message(_messages.SetPositionMessage(impl.name, value))


def set_wxyz(handle: viser.SceneNodeHandle, wxyz) -> None:
    """Turn ``handle`` to the unit quaternion ``wxyz`` in its parent's frame; nothing is sent if it is so turned."""
    impl = handle._impl
    value = (float(wxyz[0]), float(wxyz[1]), float(wxyz[2]), float(wxyz[3]))
    current = impl.wxyz
    if value[0] == current[0] and value[1] == current[1] and value[2] == current[2] and value[3] == current[3]:
        return
    current[:] = value
    impl.api._queue_scene_message(_messages.SetOrientationMessage(impl.name, value))


def set_points(handle: viser.ArrowsHandle | viser.LineSegmentsHandle, points: np.ndarray) -> None:
    """Give an arrows or line-segments node new ``points`` (K, 2, 3) [m] (sent as float32, as viser
    stores them); nothing is sent if they are the same."""
    impl = handle._impl
    current = impl.props.points
    value = np.asarray(points, dtype=np.float32)
    if value.shape == current.shape:
        if np.array_equal(value, current):
            return
        current[:] = value
    else:
        impl.props.points = value.copy()
    impl.api._queue_scene_message(_messages.SceneNodeUpdateMessage(impl.name, {"points": value.copy()}))
