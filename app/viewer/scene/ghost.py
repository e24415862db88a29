"""The ghost run in the scene: translucent copies of the chaser, its arm and the target drawn
from :class:`app.session.ghost.GhostFrame` under ``/ghost`` (its controls are the Episodes tab's,
:mod:`app.viewer.panel.ghost`).

The copies are the live scene's bodies (:class:`app.viewer.scene.bodies.Bodies`) at
:data:`GHOST_OPACITY`; they have no grab pads (a drag never reaches the ghost) and are hidden
while there is no ghost. A label over the ghost's chaser says that it is the ghost and what it flies.
"""

from __future__ import annotations

import viser

from app.session.ghost import RECORDED, GhostFrame
from app.viewer.scene.bodies import Bodies

GHOST_OPACITY = 0.35
"""Opacity of the ghost's bodies (0: invisible, 1: as the live ones)."""
GHOST_LIFT = 0.003
"""The ghost is drawn this much above the live bodies [m], so coinciding faces do not flicker."""
GUIDANCE_LABELS = {
    "d4pg": "learned (D4PG)",
    "classical": "classical",
    "zero": "no guidance",
    RECORDED: "its own commands",
}
"""How the viewer names each guidance a ghost can fly."""
LABEL_HEIGHT = 0.12
"""Height of the ghost's label above its chaser [m]."""


def ghost_label(guidance: str) -> str:
    """The scene's words for a ghost flying ``guidance`` (a name of :data:`app.session.ghost.GHOST_GUIDANCE`)."""
    return f"ghost: flies {GUIDANCE_LABELS.get(guidance, guidance)}"


class GhostScene:
    """The ghost's nodes on ``server.scene`` (built once, hidden until :meth:`update` gets a frame)."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.root = server.scene.add_frame("/ghost", show_axes=False, position=(0.0, 0.0, GHOST_LIFT), visible=False)
        self.bodies = Bodies(server.scene, "/ghost", GHOST_OPACITY)
        self.label = server.scene.add_label(
            "/ghost/chaser/label", "ghost", position=(0.0, 0.0, LABEL_HEIGHT), anchor="bottom-center"
        )

    def name(self, ghost: dict | None) -> None:
        """Label the ghost with what it flies (``ghost``: the snapshot's ``ghost`` entry)."""
        text = "ghost" if ghost is None else ghost_label(ghost["guidance"])
        if self.label.text != text:
            self.label.text = text

    def update(self, frame: GhostFrame | None) -> None:
        """Pose the ghost's bodies from ``frame``, or hide them (None)."""
        if frame is None:
            if self.root.visible:
                self.root.visible = False
            return
        with self.server.atomic():
            self.root.visible = True
            self.bodies.pose(frame.q, frame.target_pose)
