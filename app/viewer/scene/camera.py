"""The top-down camera of the playground's scene and the table's bounds for a gesture: where the
camera sits so the table fills the free part of a tab's canvas, whether a tab's camera is still
there, and a point or a platform kept on the table."""

from __future__ import annotations

import math

import numpy as np
import viser

from sim import params as P

TABLE_CENTRE = (P.TABLE_X / 2, P.TABLE_Y / 2)
CAMERA_FOV = math.radians(30.0)
"""Vertical field of view of the top-down camera [rad] (viser has no orthographic camera)."""
VIEW_MARGIN = 0.15
"""Table margin kept visible around the table in the top view [m]."""
DEFAULT_ASPECT = 1.0
"""Canvas width / height assumed before a browser has reported its size."""


def top_view_pose(aspect: float, inset: float = 0.0) -> tuple[float, float, float]:
    """Where the top-down camera looks (x, y) and its height [m] so that the table plus
    VIEW_MARGIN fills, centred, the part of a canvas of ``aspect`` (width / height) right of the
    left ``inset`` (a share of the canvas's width, 0 <= inset < 1)."""
    half_tan = math.tan(CAMERA_FOV / 2)
    free_aspect = max(aspect, 0.2) * (1.0 - inset)
    vertical = (P.TABLE_Y / 2 + VIEW_MARGIN) / half_tan
    horizontal = (P.TABLE_X / 2 + VIEW_MARGIN) / (half_tan * max(free_aspect, 0.2))
    height = max(vertical, horizontal)
    canvas_width = 2.0 * height * half_tan * max(aspect, 0.2)  # the canvas's width on the table [m]
    cx, cy = TABLE_CENTRE
    return cx - inset / 2 * canvas_width, cy, height


def is_top_view(client: viser.ClientHandle, aspect: float, inset: float = 0.0, tolerance: float = 0.02) -> bool:
    """Whether ``client``'s camera is (nearly) where :meth:`app.viewer.scene.bodies.PlaygroundScene.set_top_view` puts it
    for a canvas of ``aspect`` and ``inset`` [m tolerance on position and look-at]."""
    x, y, height = top_view_pose(aspect, inset)
    expected = np.array([x, y - 0.001, height])
    try:
        position, look_at = np.asarray(client.camera.position), np.asarray(client.camera.look_at)
    except (AssertionError, ZeroDivisionError):
        return True
    return bool(
        np.linalg.norm(position - expected) < tolerance * expected[2]
        and np.linalg.norm(look_at[:2] - (x, y)) < tolerance
    )


def canvas_aspect(client: viser.ClientHandle) -> float:
    """Width / height of the client's scene canvas, or DEFAULT_ASPECT before it has reported one."""
    try:
        return client.camera.aspect
    except (AssertionError, ZeroDivisionError):
        return DEFAULT_ASPECT


def clamp_platform_to_table(x: float, y: float, angle: float) -> tuple[float, float]:
    """The nearest centre to (x, y) [m] that keeps a platform square at ``angle`` on the table."""
    extent = P.PLATFORM_HALF_SIDE * (abs(math.cos(angle)) + abs(math.sin(angle)))
    return (min(max(x, extent), P.TABLE_X - extent), min(max(y, extent), P.TABLE_Y - extent))


def clamp_to_table(point) -> np.ndarray:
    """A table-frame point (2,) [m] moved onto the table rectangle."""
    return np.clip(np.asarray(point, dtype=float)[:2], (0.0, 0.0), (P.TABLE_X, P.TABLE_Y))
