"""The "You fly" handle in the scene: a sphere at the end-effector while ``manual`` flies; a drag
(mouse or touch) puts it where the end-effector should go (its panel folder is
:mod:`app.viewer.panel.manual`). The goal passes the rules of :mod:`app.session.manual`.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from app.viewer.scene.bodies import MARKER_Z
from sim.kinematics import end_effector

HANDLE_NAME = "/manual/handle"
HANDLE_RADIUS = 0.04
"""Radius of the drawn handle [m] (big enough for a finger on a tablet)."""
HANDLE_COLOUR = (255, 200, 40)
HANDLE_Z = MARKER_Z + 0.05
"""Height of the handle above the table [m]: above every body, so a press on it picks it."""
HANDLE_MOVE = 1e-3
"""The drawn handle is moved once the point it marks moved this far [m]."""


class ManualHandle:
    """The draggable end-effector handle on ``scene`` for ``session``; drawn at the goal while
    one is set, else at the end-effector, and only while ``manual`` flies."""

    def __init__(self, scene: viser.SceneApi, session):
        self.session = session
        self.node = scene.add_icosphere(
            HANDLE_NAME, radius=HANDLE_RADIUS, color=HANDLE_COLOUR, position=(0.0, 0.0, HANDLE_Z), visible=False
        )
        self._drawn: tuple[bool, np.ndarray] | None = None
        self.node.on_drag("left")(self._on_drag)

    async def _on_drag(self, event: viser.SceneNodeDragEvent) -> None:
        try:
            self.session.manual.set_goal(np.array(event.end_position[:2]))
        except ValueError as exc:  # off the table or not flying by hand: the goal stays
            if event.phase == "start" and event.client is not None:
                event.client.add_notification("Not applied", str(exc), auto_close_seconds=5.0, color="red")

    def update(self, q: np.ndarray) -> None:
        """Draw the handle for the chaser at ``q`` (6,) [m, rad]: at the goal while one is set, else
        at the end-effector. While ``manual`` does not fly the hidden handle is left where it was
        (it is placed again when it shows), so a world flown by a policy pays nothing for it."""
        state = self.session.manual.state()
        visible = state["active"]
        if not visible and self._drawn is not None and not self._drawn[0]:
            return
        point = np.array(state["goal"]) if state["goal"] is not None else end_effector(q[None])[0]
        if (
            self._drawn is not None
            and self._drawn[0] == visible
            and math.hypot(*(point - self._drawn[1])) < HANDLE_MOVE
        ):
            return
        self._drawn = (visible, point)
        self.node.position = (float(point[0]), float(point[1]), HANDLE_Z)
        self.node.visible = visible
